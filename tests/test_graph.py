"""The pose graph: factor directions, priors, iSAM2 against batch LM, covariance checks."""

from __future__ import annotations

import math
from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtslam import Dataset, estimate_transform
from gtslam.config import BackendConfig
from gtslam.features import extract_features
from gtslam.graph import PoseGraph, anchor, covariance_model, pose2
from gtslam.matching import match_features
from gtslam.se2 import covariance_problem, positive_definite
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

BATCH = BackendConfig(solver="batch")
ISAM2 = BackendConfig(solver="isam2")
PIN = (1e-4, 1e-4, 1e-4)


def test_between_factor_from_rendered_frames_moves_the_second_frame_to_ground_truth(
    tiny_dataset: Dataset,
) -> None:
    """estimate_transform's pose of frame b in frame a, as BetweenFactorPose2(a, b), puts b
    where the ground truth says, given a pinned a (the convention loops and odometry use)."""
    session = tiny_dataset.sessions[0]
    a, b = session[2], session[3]
    fa, fb = (extract_features(f.image(), tiny_dataset.camera) for f in (a, b))
    matches = match_features(fa, fb)
    estimate = estimate_transform(*matches.points(fa, fb), sigma_m=0.005, loss="cauchy", c=1.0)
    for backend in (BATCH, ISAM2):
        graph = PoseGraph(backend)
        graph.add_prior(0, a.pose, PIN)
        graph.add_between(0, 1, estimate.pose, estimate.cov)
        graph.insert(0, a.pose)
        graph.insert(1, a.pose)  # a poor guess: the factor must move it
        graph.optimize()
        x, y, theta = graph.poses([1])[0]
        assert math.hypot(x - b.pose[0], y - b.pose[1]) < 0.005
        assert abs(math.remainder(theta - b.pose[2], 2 * math.pi)) < math.radians(0.5)


def _loop_graph(backend: BackendConfig, rng: np.random.Generator) -> tuple[PoseGraph, list]:
    """A square of 12 poses with noisy odometry and one loop closure back to the start."""
    truth = [gtsam.Pose2(math.cos(t), math.sin(t), t + math.pi / 2) for t in np.arange(12) * 0.5]
    graph = PoseGraph(backend)
    graph.add_prior(0, truth[0], PIN)
    graph.insert(0, truth[0])
    cov = np.diag([1e-4, 1e-4, 1e-5])
    guess = truth[0]
    for k in range(1, 12):
        step = truth[k - 1].between(truth[k])
        noisy = step.compose(gtsam.Pose2(*rng.normal(0.0, [0.01, 0.01, 0.003])))
        graph.add_between(k - 1, k, noisy, cov)
        guess = guess.compose(noisy)
        graph.insert(k, guess)
        graph.optimize()
    graph.add_between(11, 0, truth[11].between(truth[0]), cov, "cauchy", 1.0, loop=True)
    graph.optimize()
    return graph, truth


def test_isam2_and_batch_agree(rng: np.random.Generator) -> None:
    seed = int(rng.integers(1 << 30))
    batch, truth = _loop_graph(BATCH, np.random.default_rng(seed))
    # relinearising every variable, iSAM2 reaches batch LM's optimum
    tight = replace(
        ISAM2,
        isam2_relinearize_threshold=1e-9,
        isam2_relinearize_skip=1,
        isam2_partial_relinearization_check=False,
        isam2_extra_updates=5,
    )
    isam2, _ = _loop_graph(tight, np.random.default_rng(seed))
    keys = list(range(12))
    # (to batch LM's own convergence: relative error tolerance 1e-5)
    np.testing.assert_allclose(isam2.poses(keys), batch.poses(keys), atol=2e-5)
    cov_isam2, cov_batch = isam2.marginal_covariance(6), batch.marginal_covariance(6)
    assert np.linalg.norm(cov_isam2 - cov_batch) < 1e-3 * np.linalg.norm(cov_batch)
    # the loop pulls the end towards the truth relative to dead reckoning
    end = batch.pose(11)
    assert math.hypot(end.x() - truth[11].x(), end.y() - truth[11].y()) < 0.05


def test_prior_pins_and_marginal_is_the_prior_variance() -> None:
    for backend in (BATCH, ISAM2):
        graph = PoseGraph(backend)
        graph.add_prior(7, (1.0, 2.0, 0.5), (0.1, 0.2, 0.05))
        graph.insert(7, (1.0, 2.0, 0.5))
        graph.optimize()
        np.testing.assert_allclose(graph.poses([7])[0], [1.0, 2.0, 0.5], atol=1e-9)
        np.testing.assert_allclose(
            graph.marginal_covariance(7), np.diag([0.01, 0.04, 0.0025]), rtol=1e-6, atol=1e-12
        )


def test_keys_are_plain_integers_beyond_a_few_sessions() -> None:
    graph = PoseGraph(ISAM2)
    graph.add_prior(10**9, (0.0, 0.0, 0.0), PIN)
    graph.insert(10**9, (0.0, 0.0, 0.0))
    graph.optimize()
    assert 10**9 in graph
    assert -1 not in graph
    with pytest.raises(ValueError, match="already"):
        graph.insert(10**9, (1.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("cov", "message"),
    [
        (np.diag([1.0, 1.0, -1.0]), "positive definite"),
        (np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "symmetric"),
        (np.eye(2), "3x3"),
        (np.diag([1.0, np.nan, 1.0]), "finite"),
    ],
)
def test_bad_covariance_is_refused(cov: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        covariance_model(cov)


@settings(max_examples=400, deadline=None)
@given(
    hnp.arrays(np.float64, (3, 3), elements=st.floats(-3.0, 3.0, allow_subnormal=False)),
    st.floats(-1.0, 1.0),
    st.integers(-12, 2),
)
def test_covariance_check_agrees_with_lapack(
    factor: np.ndarray, shift: float, magnitude: int
) -> None:
    """A symmetric matrix passes exactly when LAPACK's Cholesky (NumPy) factorises it, away
    from the boundary where rounding decides (the smallest eigenvalue within 1e-9 of 0); any
    asymmetry beyond the tolerance fails."""
    matrix = (factor @ factor.T + shift * np.eye(3)) * 10.0**magnitude
    smallest = np.linalg.eigvalsh(matrix)[0] / max(np.abs(matrix).max(), 1e-300)
    if abs(smallest) > 1e-9:
        try:
            np.linalg.cholesky(matrix)
            expected = True
        except np.linalg.LinAlgError:
            expected = False
        assert positive_definite(matrix) is expected
    skewed = matrix.copy()
    skewed[2, 0] += 1e-6 * max(np.abs(matrix).max(), 1e-6)
    assert covariance_problem(skewed) == "a covariance must be symmetric"


def test_robust_kernel_wraps_the_gaussian() -> None:
    model = covariance_model(np.eye(3) * 4.0, "huber", 1.345)
    assert isinstance(model, gtsam.noiseModel.Robust)
    assert isinstance(covariance_model(np.eye(3)), gtsam.noiseModel.Gaussian)
    with pytest.raises(ValueError, match="kernel"):
        covariance_model(np.eye(3), "tukey")  # type: ignore[arg-type]


def test_pose2_validates() -> None:
    assert pose2(gtsam.Pose2(1, 2, 3)).equals(gtsam.Pose2(1, 2, 3), 1e-12)
    with pytest.raises(ValueError, match="finite"):
        pose2((0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="three"):
        pose2((0.0, 1.0))


@pytest.mark.parametrize("kernel", ["none", "cauchy"])
def test_anchor_equals_a_between_factor_to_a_fixed_pose(
    kernel: str, rng: np.random.Generator
) -> None:
    """For every pose a, the anchor prior has the between factor's error when b is fixed."""
    for _ in range(20):
        b = gtsam.Pose2(*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi))
        transform = gtsam.Pose2(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi))
        root = rng.normal(size=(3, 3)) * 0.01
        cov = root @ root.T + 1e-6 * np.eye(3)
        noise = covariance_model(cov, kernel, 1.0)  # type: ignore[arg-type]
        between = gtsam.BetweenFactorPose2(1, 2, transform, noise)
        mean, anchor_cov = anchor(b, transform, cov)
        prior = gtsam.PriorFactorPose2(1, mean, covariance_model(anchor_cov, kernel, 1.0))  # type: ignore[arg-type]
        np.testing.assert_allclose(anchor_cov, anchor_cov.T)
        for scale in (0.0, 0.01, 0.5):
            a = mean.compose(gtsam.Pose2(*(scale * rng.normal(size=3))))
            values = gtsam.Values()
            values.insert(1, a)
            values.insert(2, b)
            assert prior.error(values) == pytest.approx(between.error(values), rel=1e-9, abs=1e-12)


def test_anchored_graph_matches_the_graph_with_the_pose_held_fixed() -> None:
    """A chain anchored to a frozen pose equals the same chain with that pose as a variable
    held by a (near) hard prior."""
    backend = BackendConfig(solver="batch")
    frozen = gtsam.Pose2(1.0, 2.0, 0.3)
    cov = np.diag([1e-4, 2e-4, 1e-3])
    transform = gtsam.Pose2(0.2, -0.1, 0.4)
    anchored, linked = PoseGraph(backend), PoseGraph(backend)
    mean, anchor_cov = anchor(frozen, transform, cov)
    anchored.add_anchor(0, mean, anchor_cov)
    linked.add_prior(9, frozen, (1e-9, 1e-9, 1e-9))
    linked.insert(9, frozen)
    linked.add_between(0, 9, transform, cov, loop=True)
    for graph in (anchored, linked):
        graph.add_prior(0, (0.5, 1.5, 0.0), (0.1, 0.1, 0.1))
        graph.insert(0, (0.0, 0.0, 0.0))
        graph.insert(1, (0.0, 0.0, 0.0))
        graph.add_between(0, 1, (0.1, 0.0, 0.05), np.diag([1e-4, 1e-4, 1e-4]))
        graph.optimize()
    np.testing.assert_allclose(anchored.poses([0, 1]), linked.poses([0, 1]), atol=1e-7)
