"""The robust SE(2) estimator against a NumPy IRLS, GTSAM's robust LM and known motions."""

from __future__ import annotations

import math
from collections.abc import Callable

import gtsam
import numpy as np
import pytest
import reference
from gtslam import EstimationError, GtslamError, RobustEstimate, estimate_transform
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

Array = NDArray[np.float64]

# A camera footprint on the floor (metres), as between successive frames of the paper's robot.
LOW, HIGH = np.array([-0.3, -0.175]), np.array([0.3, 0.175])
TIGHT_SIGMA = 0.005  # the default profile's point noise: a false match a few mm off is rejected


def rotation(theta: float) -> Array:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def apply(pose: Array, points: Array) -> Array:
    """``R(theta) @ p + (x, y)`` for every row ``p``."""
    return np.asarray(points @ rotation(pose[2]).T + pose[:2], dtype=np.float64)


def random_pose(rng: np.random.Generator) -> Array:
    return np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(-math.pi, math.pi)])


def matches(
    rng: np.random.Generator,
    n: int,
    outlier_fraction: float = 0.0,
    noise_m: float = 0.0,
    pose: Array | None = None,
) -> tuple[Array, Array, Array]:
    """``(points_a, points_b, pose)``: ``points_a ≈ pose · points_b`` with Gaussian noise, and
    the first ``outlier_fraction`` of the matches false (uniform over the footprint)."""
    pose = random_pose(rng) if pose is None else pose
    points_b = rng.uniform(LOW, HIGH, (n, 2))
    points_a = apply(pose, points_b) + rng.normal(0.0, noise_m, (n, 2))
    k = round(outlier_fraction * n)
    points_a[:k] = apply(pose, rng.uniform(LOW, HIGH, (k, 2)))
    return points_a, points_b, pose


def pose_error(pose: tuple[float, float, float] | Array, truth: Array) -> tuple[float, float]:
    """Translation error (m) and absolute wrapped rotation error (rad)."""
    d = np.asarray(pose) - truth
    return float(np.hypot(d[0], d[1])), abs(reference.wrap_angle(float(d[2])))


def relative_frobenius(a: Array, b: Array) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# --- exact recovery ---------------------------------------------------------------------------


@pytest.mark.parametrize("init", ["ransac", "kabsch", "identity"])
@pytest.mark.parametrize("loss", ["huber", "cauchy", "geman_mcclure", "none"])
def test_noiseless_points_give_the_exact_pose(
    rng: np.random.Generator, init: str, loss: str
) -> None:
    for theta in [math.pi - 1e-9, -math.pi + 1e-9, rng.uniform(-math.pi, math.pi)]:
        pose = np.array([*rng.uniform(-0.5, 0.5, 2), theta])
        a, b, _ = matches(rng, 50, pose=pose)
        est = estimate_transform(a, b, loss=loss, init=init)
        dt, dtheta = pose_error(est.pose, pose)
        assert dt < 1e-9
        assert dtheta < 1e-9
        assert -math.pi < est.pose[2] <= math.pi
        assert est.converged
        assert est.inliers == 50
        np.testing.assert_allclose(est.weights, 1.0, rtol=0, atol=1e-12)


def test_theta_of_a_half_turn_is_wrapped_to_plus_pi(rng: np.random.Generator) -> None:
    a, b, _ = matches(rng, 20, pose=np.array([0.1, 0.2, math.pi]))
    est = estimate_transform(a, b, init="kabsch")
    assert est.pose[2] == pytest.approx(math.pi, abs=1e-12)
    assert -math.pi < est.pose[2] <= math.pi


def test_frame_convention_matches_the_documentation() -> None:
    # Frame b is frame a moved 1 m along x and turned 90°: a point 1 m ahead of b's origin
    # lies at (1, 1) in frame a.
    b = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.5]])
    a = np.array([[1.0, 0.0], [1.0, 1.0], [0.5, 0.0]])
    est = estimate_transform(a, b, sigma_m=0.01)
    np.testing.assert_allclose(est.pose, [1.0, 0.0, math.pi / 2], atol=1e-12)
    gtsam_pose = gtsam.Pose2(*est.pose)
    for pa, pb in zip(a, b, strict=True):
        np.testing.assert_allclose(gtsam_pose.transformFrom(pb), pa, atol=1e-12)


# --- outliers --------------------------------------------------------------------------------


@pytest.mark.parametrize(("loss", "c"), [("geman_mcclure", 0.354), ("cauchy", 1.0)])
def test_ransac_start_recovers_the_motion_under_sixty_percent_outliers(
    rng: np.random.Generator, loss: str, c: float
) -> None:
    for _ in range(5):
        a, b, truth = matches(rng, 200, outlier_fraction=0.6, noise_m=1e-4)
        est = estimate_transform(a, b, loss=loss, c=c, sigma_m=TIGHT_SIGMA)
        dt, dtheta = pose_error(est.pose, truth)
        assert dt < 1e-3
        assert math.degrees(dtheta) < 0.05
        assert est.inliers >= 80  # the 80 true matches, plus false ones that land within 5 mm
        assert np.all(est.weights[120:] > 0.9)
        assert np.median(est.weights[:120]) < 0.01


def test_kabsch_start_with_the_papers_sigma_is_biased_by_outliers(
    rng: np.random.Generator,
) -> None:
    # σ = 1 m makes Geman–McClure almost quadratic at footprint scale (docs/method.md §8.1 item 4):
    # the false matches pull the fit. RANSAC with a tight σ is not pulled.
    for _ in range(5):
        a, b, truth = matches(rng, 200, outlier_fraction=0.6, noise_m=1e-4)
        paper = pose_error(estimate_transform(a, b, init="kabsch").pose, truth)
        robust = pose_error(estimate_transform(a, b, sigma_m=TIGHT_SIGMA).pose, truth)
        assert paper[0] > 1e-3 or math.degrees(paper[1]) > 0.05  # fails the 1 mm / 0.05° bar
        assert paper[0] > 10 * robust[0]
        assert paper[1] > 10 * robust[1]


# --- parity with the NumPy reference ---------------------------------------------------------


@pytest.mark.parametrize("init", ["kabsch", "identity"])
@pytest.mark.parametrize(
    ("loss", "c", "sigma"),
    [
        ("huber", 1.345, 0.01),
        ("cauchy", 1.0, 0.01),
        ("geman_mcclure", 1.0, 0.01),
        ("geman_mcclure", 0.354, 1.0),
        ("none", 1.0, 1.0),
    ],
)
def test_matches_the_numpy_irls(
    rng: np.random.Generator, init: str, loss: str, c: float, sigma: float
) -> None:
    for _ in range(3):
        a, b, _ = matches(rng, 80, outlier_fraction=0.2, noise_m=1e-3)
        est = estimate_transform(
            a, b, loss=loss, c=c, sigma_m=sigma, init=init, max_iterations=500, tolerance=1e-13
        )
        ones = np.ones(len(a))
        start = reference.weighted_kabsch(a, b, ones) if init == "kabsch" else np.zeros(3)
        pose, weights, iterations, converged = reference.irls_rigid(
            a, b, start, loss, c, sigma, 500, 1e-13
        )
        assert est.converged
        assert converged
        assert abs(est.iterations - iterations) <= 1
        np.testing.assert_allclose(est.pose[:2], pose[:2], rtol=0, atol=1e-10)
        assert abs(reference.wrap_angle(est.pose[2] - pose[2])) < 1e-10
        np.testing.assert_allclose(est.weights, weights, rtol=0, atol=1e-8)
        cov = reference.pose_covariance(pose, a, weights, sigma)
        assert relative_frobenius(est.cov, cov) < 1e-8
        e = np.linalg.norm(reference.rigid_residuals(np.array(est.pose), a, b), axis=1)
        assert est.inliers == int(np.sum(e < 0.005))


# --- parity with GTSAM -----------------------------------------------------------------------

M_ESTIMATORS: dict[str, Callable[[float], gtsam.noiseModel.mEstimator.Base]] = {
    "huber": gtsam.noiseModel.mEstimator.Huber.Create,
    "cauchy": gtsam.noiseModel.mEstimator.Cauchy.Create,
    "geman_mcclure": gtsam.noiseModel.mEstimator.GemanMcClure.Create,
}


def gtsam_robust_fit(
    a: Array, b: Array, loss: str, c: float, sigma: float, start: tuple[float, float, float]
) -> tuple[Array, Array]:
    """GTSAM's version of the authors' estimator (docs/method.md §4): one Pose2, per match a factor
    ``T.transformTo(p_a) − p_b`` under a robust isotropic noise model, robust LM from ``start``,
    and the marginal covariance."""
    noise = gtsam.noiseModel.Robust.Create(
        M_ESTIMATORS[loss](c), gtsam.noiseModel.Isotropic.Sigma(2, sigma)
    )
    key = 0

    def factor(pa: Array, pb: Array) -> gtsam.CustomFactor:
        def error(
            this: gtsam.CustomFactor, values: gtsam.Values, jacobians: list[Array] | None
        ) -> Array:
            q = values.atPose2(this.keys()[0]).transformTo(pa)
            if jacobians is not None:
                jacobians[0] = np.array([[-1.0, 0.0, q[1]], [0.0, -1.0, -q[0]]])
            return np.asarray(q - pb)

        return gtsam.CustomFactor(noise, [key], error)

    graph = gtsam.NonlinearFactorGraph()
    for pa, pb in zip(a, b, strict=True):
        graph.add(factor(pa, pb))
    initial = gtsam.Values()
    initial.insert(key, gtsam.Pose2(*start))
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(1e-12)
    params.setAbsoluteErrorTol(1e-12)
    params.setMaxIterations(1000)
    result = gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize()
    pose = result.atPose2(key)
    cov = gtsam.Marginals(graph, result).marginalCovariance(key)
    return np.array([pose.x(), pose.y(), pose.theta()]), np.asarray(cov)


@pytest.mark.parametrize(
    ("loss", "c", "sigma"),
    [
        ("huber", 1.345, 0.005),
        ("cauchy", 1.0, 0.005),
        ("geman_mcclure", 1.0, 0.005),
        ("geman_mcclure", 0.354, 1.0),  # the paper's settings
    ],
)
def test_matches_gtsam_robust_levenberg_marquardt(
    rng: np.random.Generator, loss: str, c: float, sigma: float
) -> None:
    for _ in range(2):
        a, b, _ = matches(rng, 100, outlier_fraction=0.2, noise_m=2e-3)
        kabsch = estimate_transform(a, b, loss="none", init="kabsch").pose
        est = estimate_transform(
            a, b, loss=loss, c=c, sigma_m=sigma, init="kabsch", max_iterations=500, tolerance=1e-13
        )
        pose, cov = gtsam_robust_fit(a, b, loss, c, sigma, kabsch)
        assert est.converged
        np.testing.assert_allclose(est.pose[:2], pose[:2], rtol=0, atol=1e-6)
        assert abs(reference.wrap_angle(est.pose[2] - pose[2])) < 1e-6
        assert relative_frobenius(est.cov, cov) < 1e-4


def test_robust_kernels_reject_outliers_the_way_gtsam_weighs_them(
    rng: np.random.Generator,
) -> None:
    a, b, _ = matches(rng, 60, outlier_fraction=0.3, noise_m=1e-3)
    for loss, c in [("huber", 1.345), ("cauchy", 1.0), ("geman_mcclure", 1.0)]:
        est = estimate_transform(a, b, loss=loss, c=c, sigma_m=0.01)
        e = np.linalg.norm(reference.rigid_residuals(np.array(est.pose), a, b), axis=1) / 0.01
        kernel = M_ESTIMATORS[loss](c)
        np.testing.assert_allclose(est.weights, [kernel.weight(x) for x in e], rtol=1e-9)


# --- degenerate and collinear geometry -------------------------------------------------------


@pytest.mark.parametrize("n", [0, 1])
def test_fewer_than_two_points_are_degenerate(n: int) -> None:
    points = np.zeros((n, 2))
    with pytest.raises(EstimationError, match="at least 2"):
        estimate_transform(points, points)


@pytest.mark.parametrize("init", ["ransac", "kabsch", "identity"])
def test_two_distinct_points_give_the_exact_pose(rng: np.random.Generator, init: str) -> None:
    a, b, truth = matches(rng, 2)
    est = estimate_transform(a, b, init=init)
    dt, dtheta = pose_error(est.pose, truth)
    assert dt < 1e-12
    assert dtheta < 1e-12
    assert np.all(np.isfinite(est.cov))


def test_coincident_points_are_degenerate() -> None:
    same = np.full((5, 2), 0.25)
    spread = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [0.2, 0.3], [0.1, 0.1]])
    for a, b in [(same, spread), (spread, same), (same, same)]:
        with pytest.raises(EstimationError, match="coincide"):
            estimate_transform(a, b)
    assert issubclass(EstimationError, GtslamError)


@pytest.mark.parametrize("init", ["ransac", "kabsch", "identity"])
def test_collinear_points_are_well_posed(rng: np.random.Generator, init: str) -> None:
    # Two distinct correspondences already fix an SE(2) transform, so points on one line
    # (a tape edge, say) are no degeneracy: exact pose and a finite covariance.
    t = rng.uniform(-0.3, 0.3, 12)
    b = np.column_stack([0.1 + t, -0.05 + 0.5 * t])
    truth = np.array([0.2, -0.1, 2.5])
    a = apply(truth, b)
    est = estimate_transform(a, b, init=init)
    dt, dtheta = pose_error(est.pose, truth)
    assert dt < 1e-12
    assert dtheta < 1e-12
    np.linalg.cholesky(est.cov)  # positive definite
    cov = reference.pose_covariance(np.array(est.pose), a, est.weights, 1.0)
    assert relative_frobenius(est.cov, cov) < 1e-9


def test_one_surviving_weight_is_degenerate() -> None:
    # With a tiny σ, only the first match fits any rigid motion (the others' lengths disagree),
    # so every weight but one is ~1e-36: the information matrix is singular.
    b = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    a = np.array([[0.0, 0.0], [5.0, 3.0], [-4.0, 7.0]])
    with pytest.raises(EstimationError, match="singular"):
        estimate_transform(a, b, sigma_m=1e-9, c=1.0, init="identity")


# --- argument checking -----------------------------------------------------------------------


def test_unequal_lengths_are_rejected() -> None:
    with pytest.raises(ValueError, match="same length"):
        estimate_transform(np.zeros((3, 2)), np.zeros((4, 2)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_points_are_rejected(bad: float) -> None:
    a = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    b = a.copy()
    b[2, 1] = bad
    with pytest.raises(ValueError, match="finite"):
        estimate_transform(a, b)


def test_dtypes_and_shapes_are_checked() -> None:
    good = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(TypeError, match="float64"):
        estimate_transform(good.astype(np.complex128), good)
    with pytest.raises(TypeError):
        estimate_transform(np.array([["a", "b"]]), good)
    for shape in [(3, 3), (2, 3), (3, 1)]:
        with pytest.raises(ValueError, match=r"\(N, 2\)"):
            estimate_transform(np.zeros(shape), good)
    for shape in [(3,), (3, 2, 1)]:  # not 2-D: a shape mistake, as for every kernel
        with pytest.raises(ValueError, match=r"\(N, 2\)"):
            estimate_transform(good, np.zeros(shape))
    # Integer arrays, float32 arrays, lists and non-contiguous views are converted or read.
    ints = np.array([[0, 0], [2, 0], [0, 2]])
    est = estimate_transform(ints, ints.astype(np.float32))
    np.testing.assert_allclose(est.pose, 0.0, atol=1e-12)
    wide = np.zeros((3, 4))
    wide[:, ::2] = good
    est = estimate_transform(wide[:, ::2], good.tolist())
    np.testing.assert_allclose(est.pose, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"c": 0.0}, "c must be"),
        ({"c": -1.0}, "c must be"),
        ({"c": math.nan}, "c must be"),
        ({"sigma_m": 0.0}, "sigma must be"),
        ({"sigma_m": math.inf}, "sigma must be"),
        ({"loss": "tukey"}, "unknown loss"),
        ({"init": "lm"}, "unknown init"),
        ({"ransac_threshold_m": 0.0}, "ransac_threshold"),
        ({"ransac_confidence": 0.0}, "ransac_confidence"),
        ({"ransac_confidence": 1.0}, "ransac_confidence"),
        ({"ransac_max_iterations": 0}, "ransac_max_iterations"),
        ({"ransac_max_iterations": -5}, "ransac_max_iterations"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"seed": -1}, "seed"),
        ({"loss": "none", "c": -1.0}, "c must be"),
    ],
)
def test_invalid_parameters_raise_value_error(kwargs: dict[str, object], message: str) -> None:
    a = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=message):
        estimate_transform(a, a, **kwargs)


# --- the result object -----------------------------------------------------------------------


def test_result_unpacks_and_is_frozen(rng: np.random.Generator) -> None:
    a, b, _ = matches(rng, 30, outlier_fraction=0.2, noise_m=1e-3)
    est = estimate_transform(a, b, sigma_m=TIGHT_SIGMA)
    pose, cov = est
    assert pose == est.pose
    assert isinstance(pose, tuple)
    assert len(pose) == 3
    assert cov.shape == (3, 3)
    assert cov.dtype == np.float64
    np.testing.assert_array_equal(cov, est.cov)
    np.testing.assert_allclose(cov, cov.T, rtol=0, atol=1e-15 * np.abs(cov).max())
    assert est.weights.shape == (30,)
    assert np.all((est.weights >= 0.0) & (est.weights <= 1.0))
    assert isinstance(est, RobustEstimate)
    assert repr(est).startswith("RobustEstimate(pose=(x=")
    assert f"inliers={est.inliers}/30" in repr(est)
    with pytest.raises(AttributeError):
        est.pose = (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="read-only"):
        est.weights[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        est.cov[0, 0] = 1.0


def test_iteration_cap_and_convergence_are_reported(rng: np.random.Generator) -> None:
    a, b, _ = matches(rng, 50, outlier_fraction=0.3, noise_m=1e-3)
    capped = estimate_transform(a, b, init="identity", max_iterations=1)
    assert capped.iterations == 1
    assert not capped.converged
    plain = estimate_transform(a, b, loss="none", init="identity")
    assert plain.converged
    assert plain.iterations == 2  # the closed form, then a zero step


def test_same_seed_same_result_and_other_seeds_agree(rng: np.random.Generator) -> None:
    a, b, truth = matches(rng, 300, outlier_fraction=0.5, noise_m=1e-4)
    first = estimate_transform(a, b, sigma_m=TIGHT_SIGMA, seed=7)
    again = estimate_transform(a, b, sigma_m=TIGHT_SIGMA, seed=7)
    assert first.pose == again.pose
    np.testing.assert_array_equal(first.cov, again.cov)
    np.testing.assert_array_equal(first.weights, again.weights)
    for seed in range(5):
        other = estimate_transform(a, b, sigma_m=TIGHT_SIGMA, seed=seed)
        dt, dtheta = pose_error(other.pose, truth)
        assert dt < 1e-3
        assert math.degrees(dtheta) < 0.05


# --- property --------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-1.0, 1.0),
    y=st.floats(-1.0, 1.0),
    theta=st.floats(-math.pi, math.pi),
    n=st.integers(10, 300),
    seed=st.integers(0, 2**32 - 1),
)
def test_known_motion_is_recovered_under_thirty_percent_outliers(
    x: float, y: float, theta: float, n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    truth = np.array([x, y, theta])
    a, b, _ = matches(rng, n, outlier_fraction=0.3, noise_m=1e-4, pose=truth)
    # A high confidence makes missing every all-inlier pair (RANSAC's only way to fail here)
    # a one-in-a-million event per example.
    est = estimate_transform(a, b, sigma_m=TIGHT_SIGMA, ransac_confidence=0.999999, seed=seed)
    dt, dtheta = pose_error(est.pose, truth)
    assert dt < 1e-3
    assert math.degrees(dtheta) < 0.05
    assert np.all((est.weights >= 0.0) & (est.weights <= 1.0))


def test_renamed_keywords_still_work_with_a_deprecation_warning(rng: np.random.Generator) -> None:
    b = rng.uniform(-0.3, 0.3, (40, 2))
    a = b + np.array([0.1, -0.05])
    new = estimate_transform(a, b, sigma_m=0.005, ransac_threshold_m=0.004)
    with pytest.warns(DeprecationWarning, match="use sigma_m="):
        old = estimate_transform(a, b, sigma=0.005, ransac_threshold_m=0.004)
    with pytest.warns(DeprecationWarning, match="use ransac_threshold_m="):
        older = estimate_transform(a, b, sigma_m=0.005, ransac_threshold=0.004)
    assert old.pose == new.pose == older.pose
    np.testing.assert_array_equal(old.cov, new.cov)
