"""The checks every fit must pass (docs/method.md §10.1): each rejects a wrong fit and keeps a
true one, with its reason recorded; the paper profile runs none of them.

Matches are built by hand (identical descriptors for matched points, random ones elsewhere),
so that each check meets exactly the geometry it judges; the photometric check meets real
images of the tiny preset.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from gtslam import Config
from gtslam.camera import Camera
from gtslam.config import ConfigError
from gtslam.features import Features
from gtslam.photometric import thumbnail
from gtslam.records import StageTimes
from gtslam.registration import MotionPrior, Registrar, View
from gtslam.se2 import between, transform_points
from gtslam.synthetic import PRESETS, Scene


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene(PRESETS["tiny"], 0)


def _features(points: np.ndarray, descriptors: np.ndarray) -> Features:
    points = np.ascontiguousarray(points, dtype=np.float64)
    return Features(points, descriptors, np.zeros_like(points))


def _pair(
    rng: np.random.Generator, motions: list[tuple[np.ndarray, int]], noise: int = 0
) -> tuple[Features, Features]:
    """Features of a query and a train frame whose matches follow ``motions``: for each
    ``(query_from_train, count)``, ``count`` train points in a 0.3 m square and their images
    in the query; ``noise`` matches at random places."""
    train_points, query_points = [], []
    for query_from_train, count in motions:
        points = rng.uniform(-0.15, 0.15, (count, 2))
        train_points.append(points)
        query_points.append(transform_points(query_from_train, points))
    train_points.append(rng.uniform(-0.15, 0.15, (noise, 2)))
    query_points.append(rng.uniform(-0.15, 0.15, (noise, 2)))
    total = sum(count for _, count in motions) + noise
    descriptors = rng.integers(0, 256, (total, 32), dtype=np.uint8)
    return (
        _features(np.vstack(query_points), descriptors),
        _features(np.vstack(train_points), descriptors.copy()),
    )


def _config(**checks: object) -> Config:
    config = Config.default("kld")
    return replace(config, checks=replace(config.checks, **checks))


def _register(
    config: Config,
    camera: Camera,
    pair: tuple[Features, Features],
    motion: MotionPrior | None = None,
) -> tuple[str, tuple[float, float, float] | None]:
    registrar = Registrar(config, camera)
    fit = registrar.register(View(pair[0]), View(pair[1]), StageTimes(), motion)
    return fit.reason, None if fit.estimate is None else fit.estimate.pose


TRUE = np.array([0.05, -0.02, 0.3])
WRONG = np.array([-0.14, 0.16, -2.2])


def test_support_rejects_a_fit_of_few_inliers_and_keeps_a_well_supported_one(
    rng: np.random.Generator, scene: Scene
) -> None:
    config = _config(min_inliers=8, min_inlier_fraction=0.3)
    assert _register(config, scene.camera, _pair(rng, [(TRUE, 6)]))[0] == "support"
    # enough inliers, but a small share of the matches: the rest fit nothing
    assert _register(config, scene.camera, _pair(rng, [(TRUE, 10)], noise=40))[0] == "support"
    reason, pose = _register(config, scene.camera, _pair(rng, [(TRUE, 30)], noise=10))
    assert reason == "accepted"
    np.testing.assert_allclose(pose, TRUE, atol=1e-3)


def test_ambiguous_rejects_two_motions_of_equal_support_and_keeps_a_clear_winner(
    rng: np.random.Generator, scene: Scene
) -> None:
    config = _config(max_runner_up_ratio=0.7, hypotheses=1)
    reason, _ = _register(config, scene.camera, _pair(rng, [(WRONG, 30), (TRUE, 28)]))
    assert reason == "ambiguous"
    reason, pose = _register(config, scene.camera, _pair(rng, [(WRONG, 8), (TRUE, 40)]))
    assert reason == "accepted"
    np.testing.assert_allclose(pose, TRUE, atol=1e-3)


def test_motion_rejects_a_step_far_from_the_prediction_and_keeps_a_near_one(
    rng: np.random.Generator, scene: Scene
) -> None:
    config = _config(hypotheses=1)
    predicted = MotionPrior((0.05, -0.02, 0.28), config.checks.motion_sigmas)
    pair = _pair(rng, [(WRONG, 40)])
    assert predicted.distance(WRONG) > config.checks.max_motion_mahalanobis
    assert _register(config, scene.camera, pair, predicted)[0] == "motion"
    assert _register(config, scene.camera, pair)[0] == "accepted"  # no prediction, no gate
    reason, pose = _register(config, scene.camera, _pair(rng, [(TRUE, 40)]), predicted)
    assert reason == "accepted"
    np.testing.assert_allclose(pose, TRUE, atol=1e-3)


def test_motion_distance_is_the_mahalanobis_distance_in_the_predicted_frame() -> None:
    prior = MotionPrior((1.0, 0.0, math.pi / 2), (0.1, 0.2, 0.5))
    # 0.1 m ahead of the predicted pose along its own x axis (world +y), 0.25 rad turned
    pose = (1.0, 0.1, math.pi / 2 + 0.25)
    np.testing.assert_allclose(
        between(np.array(prior.pose), np.array(pose)), [0.1, 0, 0.25], atol=1e-12
    )
    assert prior.distance(pose) == pytest.approx(math.hypot(1.0, 0.5))
    wrapped = MotionPrior((0.0, 0.0, math.pi - 0.05), (1.0, 1.0, 0.1))
    assert wrapped.distance((0.0, 0.0, -math.pi + 0.05)) == pytest.approx(1.0)


def test_photometric_rejects_images_that_disagree_and_keeps_a_true_pair(
    rng: np.random.Generator, scene: Scene
) -> None:
    """The same clean geometry with the thumbnails of the true pair (they agree under the
    true motion) and with a thumbnail of a frame elsewhere on the floor."""
    frames = list(scene.frames(0))
    (image_a, pose_a), (image_b, pose_b) = frames[3], frames[4]
    elsewhere = frames[9][0]
    truth = between(np.array(pose_a), np.array(pose_b))
    query, train = _pair(rng, [(truth, 40)])
    # a fit explaining every match with no rival is clear and needs no pixels: judge it anyway
    registrar = Registrar(_config(hypotheses=1, clear_inlier_fraction=1.1), scene.camera)
    a, b, c = thumbnail(image_a), thumbnail(image_b), thumbnail(elsewhere)
    kept = registrar.register(View(query, a), View(train, b), StageTimes())
    assert kept.reason == "accepted"
    assert kept.ncc > 0.75
    rejected = registrar.register(View(query, a), View(train, c), StageTimes())
    assert rejected.reason == "photometric"
    assert rejected.ncc < 0.55
    assert rejected.estimate is None
    assert rejected.inliers == 40


def test_a_clear_fit_needs_no_pixels_and_an_unclear_one_does(
    rng: np.random.Generator, scene: Scene
) -> None:
    """No distinct runner-up and (nearly) every match explained: the fit is kept without the
    photometric check even where the thumbnails disagree; with a share of matches that fit
    nothing it is judged, and rejected."""
    frames = list(scene.frames(0))
    truth = between(np.array(frames[3][1]), np.array(frames[4][1]))
    here, elsewhere = thumbnail(frames[3][0]), thumbnail(frames[9][0])
    registrar = Registrar(_config(hypotheses=1), scene.camera)
    query, train = _pair(rng, [(truth, 40)])
    clear = registrar.register(View(query, here), View(train, elsewhere), StageTimes())
    assert clear.reason == "accepted"
    assert math.isnan(clear.ncc)
    query, train = _pair(rng, [(truth, 40)], noise=20)
    judged = registrar.register(View(query, here), View(train, elsewhere), StageTimes())
    assert judged.reason == "photometric"


def test_a_rejected_motion_gives_way_to_the_next_one(
    rng: np.random.Generator, scene: Scene
) -> None:
    """On a floor that repeats the true motion is often the runner-up: when the best fit fails
    a check, the next is fitted to the matches it leaves and judged in turn."""
    pair = _pair(rng, [(WRONG, 40), (TRUE, 25)])
    predicted = MotionPrior(tuple(TRUE), (0.05, 0.05, 0.1))
    config = _config(max_runner_up_ratio=1.0)
    reason, pose = _register(config, scene.camera, pair, predicted)
    assert reason == "accepted"
    np.testing.assert_allclose(pose, TRUE, atol=1e-3)
    one = _register(
        replace(config, checks=replace(config.checks, hypotheses=1)), scene.camera, pair, predicted
    )
    assert one == ("motion", None)


def test_the_paper_profile_checks_nothing(rng: np.random.Generator, scene: Scene) -> None:
    config = Config.paper("kld")
    assert not config.checks.enabled
    pair = _pair(rng, [(WRONG, 30), (TRUE, 29)])
    far = MotionPrior((5.0, 5.0, 0.0), (0.01, 0.01, 0.01))
    assert _register(config, scene.camera, pair, far)[0] == "accepted"


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("min_inliers", 1, "checks.min_inliers must be >= 2"),
        ("min_ncc", -2.0, "checks.min_ncc must be >= -1"),
        ("motion_sigmas", (0.1, 0.1), "checks.motion_sigmas must be three numbers"),
        ("loose_ratio", 1.5, "checks.loose_ratio must be <= 1"),
        ("attach_loops", 0, "checks.attach_loops must be >= 1"),
        ("enabled", "yes", "checks.enabled must be true or false"),
    ],
)
def test_bad_check_settings_are_refused(key: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        Config.from_dict({"checks": {key: value}})
