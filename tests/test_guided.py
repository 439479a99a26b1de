"""Guided matching (docs/method.md §15): the kernel against a NumPy reference and against the
exhaustive matcher, and registration that guides its matches and falls back when that fails."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from gtslam import Config, Vocabulary
from gtslam.config import ConfigError
from gtslam.dataset import Dataset
from gtslam.features import Features
from gtslam.matching import Matches, match_features, match_guided
from gtslam.records import StageTimes
from gtslam.registration import MotionPrior, Registrar, View
from gtslam.runner import RunResult, dataset_vocabulary, run_dataset
from gtslam.se2 import transform_points
from gtslam.synthetic import PRESETS, Scene
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from test_matching import planted


def _features(points: NDArray[np.float64], descriptors: NDArray[np.uint8]) -> Features:
    points = np.ascontiguousarray(points, dtype=np.float64)
    return Features(points, descriptors, np.zeros_like(points))


def numpy_guided(
    query: Features,
    train: Features,
    pose: NDArray[np.float64],
    radius: float,
    ratio: float,
    max_distance: int,
) -> tuple[list[int], list[int], list[float]]:
    """Every pair's Hamming distance (np.unpackbits) and floor distance; per query row the
    candidates within ``radius`` sorted stably by Hamming distance (the lowest index first)."""
    predicted = transform_points(pose, train.points_m)
    bits = np.unpackbits(query.descriptors[:, None, :] ^ train.descriptors[None], axis=2)
    hamming = bits.sum(axis=2)
    near = np.linalg.norm(query.points_m[:, None, :] - predicted[None], axis=2) <= radius
    q_idx, t_idx, dist = [], [], []
    for i in range(len(query)):
        candidates = np.flatnonzero(near[i])
        if candidates.size == 0:
            continue
        order = candidates[np.argsort(hamming[i, candidates], kind="stable")]
        best = int(hamming[i, order[0]])
        if best > max_distance:
            continue
        if order.size > 1 and not best < ratio * hamming[i, order[1]]:
            continue
        q_idx.append(i)
        t_idx.append(int(order[0]))
        dist.append(float(best))
    return q_idx, t_idx, dist


def assert_matches(found: Matches, expected: tuple[list[int], list[int], list[float]]) -> None:
    assert found.query_idx.tolist() == expected[0]
    assert found.train_idx.tolist() == expected[1]
    assert found.distances.tolist() == expected[2]


def _planted_pair(
    rng: np.random.Generator, pose: NDArray[np.float64], shared: int = 300, n: int = 400
) -> tuple[Features, Features]:
    """``n`` features a side, ``shared`` of the query's noisy copies of train features seen
    through ``pose`` (query_from_train), the rest anywhere."""
    query_descriptors, train_descriptors = planted(rng, n, n, shared)
    train_points = rng.uniform(-0.15, 0.15, (n, 2))
    query_points = rng.uniform(-0.15, 0.15, (n, 2))
    # planted() copies train rows in a random order: find which train row each copy came from
    bits = np.unpackbits(query_descriptors[:shared, None] ^ train_descriptors[None], axis=2)
    source = bits.sum(axis=2).argmin(axis=1)
    query_points[:shared] = transform_points(pose, train_points[source])
    query_points[:shared] += rng.normal(0.0, 3e-4, (shared, 2))
    return _features(query_points, query_descriptors), _features(train_points, train_descriptors)


POSE = np.array([0.04, -0.03, 0.2])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_query=st.integers(0, 60),
    n_train=st.integers(0, 60),
    radius=st.sampled_from([0.005, 0.02, 0.05, 0.3]),
    ratio=st.sampled_from([0.0, 0.5, 0.8, 1.0]),
    max_distance=st.sampled_from([0, 40, 64, 128, 256]),
    values=st.sampled_from([2, 4, 256]),
)
def test_guided_matches_equal_the_numpy_reference(
    seed: int,
    n_query: int,
    n_train: int,
    radius: float,
    ratio: float,
    max_distance: int,
    values: int,
) -> None:
    rng = np.random.default_rng(seed)
    # Few byte values make equal distances (ties) common; points on a 5 mm lattice put
    # candidates exactly on the radius and on the grid's cell borders.
    query = _features(
        rng.integers(-20, 20, (n_query, 2)) * 0.005,
        rng.integers(0, values, (n_query, 32), dtype=np.uint8),
    )
    train = _features(
        rng.integers(-20, 20, (n_train, 2)) * 0.005,
        rng.integers(0, values, (n_train, 32), dtype=np.uint8),
    )
    pose = np.zeros(3) if seed % 2 else POSE
    found = match_guided(query, train, pose, radius, ratio, max_distance)
    assert_matches(found, numpy_guided(query, train, pose, radius, ratio, max_distance))


def test_a_radius_over_everything_is_the_exhaustive_matcher(rng: np.random.Generator) -> None:
    query, train = _planted_pair(rng, POSE)
    everything = match_guided(query, train, POSE, radius_m=10.0, ratio=0.5, max_distance=256)
    exhaustive = match_features(query, train, 0.5)
    assert len(exhaustive) > 250
    for name in ("query_idx", "train_idx", "distances"):
        assert getattr(everything, name).tolist() == getattr(exhaustive, name).tolist()


def test_the_right_prediction_finds_the_shared_features_and_a_wrong_one_none(
    rng: np.random.Generator,
) -> None:
    query, train = _planted_pair(rng, POSE)
    right = match_guided(query, train, POSE, 0.005, 0.5, 64)
    truth = transform_points(POSE, train.points_m[right.train_idx])
    assert len(right) >= 290
    assert np.linalg.norm(query.points_m[right.query_idx] - truth, axis=1).max() < 0.003
    wrong = match_guided(query, train, POSE + np.array([0.05, 0.0, 0.0]), 0.005, 0.5, 64)
    shared = (wrong.query_idx < 300) & (wrong.distances < 64)
    predicted = transform_points(POSE, train.points_m[wrong.train_idx])
    correct = np.linalg.norm(query.points_m[wrong.query_idx] - predicted, axis=1) < 0.003
    assert not (shared & correct).any()


def test_edge_cases(rng: np.random.Generator) -> None:
    some = _features(rng.uniform(-0.1, 0.1, (5, 2)), rng.integers(0, 256, (5, 32), np.uint8))
    empty = _features(np.empty((0, 2)), np.empty((0, 32), np.uint8))
    for query, train in [(empty, some), (some, empty), (empty, empty)]:
        assert len(match_guided(query, train, POSE, 0.01)) == 0
    # a lone candidate is judged by max_distance alone
    one = _features(np.zeros((1, 2)), some.descriptors[:1])
    assert match_guided(one, one, np.zeros(3), 0.01, ratio=0.0).train_idx.tolist() == [0]
    flipped = _features(np.zeros((1, 2)), some.descriptors[:1] ^ np.uint8(0x0F))  # 128 bits
    assert len(match_guided(flipped, one, np.zeros(3), 0.01, max_distance=127)) == 0
    assert len(match_guided(flipped, one, np.zeros(3), 0.01, max_distance=128)) == 1


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"query_from_train": [0.0, 0.0]}, ValueError, "query_from_train"),
        ({"query_from_train": [0.0, np.nan, 0.0]}, ValueError, "query_from_train"),
        ({"radius_m": 0.0}, ValueError, "radius"),
        ({"radius_m": float("inf")}, ValueError, "radius"),
        ({"radius_m": float("nan")}, ValueError, "radius"),
        ({"ratio": 1.5}, ValueError, "ratio"),
        ({"max_distance": 257}, ValueError, "max_distance"),
        ({"max_distance": -1}, ValueError, "max_distance"),
        ({"max_distance": True}, ValueError, "max_distance"),
    ],
)
def test_bad_arguments_are_named(
    rng: np.random.Generator, kwargs: dict[str, Any], error: type[Exception], match: str
) -> None:
    query, train = _planted_pair(rng, POSE, shared=5, n=10)
    arguments: dict[str, Any] = {"query_from_train": POSE, "radius_m": 0.01} | kwargs
    with pytest.raises(error, match=match):
        match_guided(query, train, **arguments)


# --- registration -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene(PRESETS["tiny"], 0)


def _register(
    config: Config, scene: Scene, pair: tuple[Features, Features], motion: MotionPrior | None
) -> tuple[str, NDArray[np.float64] | None, StageTimes]:
    times = StageTimes()
    fit = Registrar(config, scene.camera).register(View(pair[0]), View(pair[1]), times, motion)
    return fit.reason, None if fit.estimate is None else fit.estimate.pose, times


def test_registration_guides_by_a_sample_and_by_a_tight_prior(
    rng: np.random.Generator, scene: Scene
) -> None:
    config = Config.default("kld")
    pair = _planted_pair(rng, POSE)
    reason, pose, times = _register(config, scene, pair, None)
    assert (reason, times.guided, times.guided_fallbacks) == ("accepted", 1, 0)
    np.testing.assert_allclose(pose, POSE, atol=1e-3)
    tight = MotionPrior((0.041, -0.03, 0.2), (0.002, 0.002, 0.005))
    reason, pose, times = _register(config, scene, pair, tight)
    assert (reason, times.guided, times.guided_fallbacks) == ("accepted", 1, 0)
    np.testing.assert_allclose(pose, POSE, atol=1e-3)


def test_a_failed_guided_fit_falls_back_to_exhaustive_matching(
    rng: np.random.Generator, scene: Scene
) -> None:
    """A tight prior 4 cm off (a wheel slip): the guided matches fit nothing, the exhaustive
    ones find the motion, which the motion gate then judges against that prior."""
    config = Config.default("kld")
    pair = _planted_pair(rng, POSE)
    slipped = MotionPrior((0.0, -0.03, 0.2), (0.002, 0.002, 0.005), fallback=None)
    reason, _, times = _register(config, scene, pair, slipped)
    assert (times.guided, times.guided_fallbacks) == (1, 1)
    assert reason == "motion"  # the exhaustive fit, judged by the gate
    loose = MotionPrior(
        (0.0, -0.03, 0.2), (0.002, 0.002, 0.005), MotionPrior(tuple(POSE), (0.2,) * 3)
    )
    reason, pose, times = _register(config, scene, pair, loose)
    assert (reason, times.guided, times.guided_fallbacks) == ("slip", 1, 1)
    np.testing.assert_allclose(pose, POSE, atol=1e-3)


def test_a_sample_that_sees_two_motions_does_not_guide(
    rng: np.random.Generator, scene: Scene
) -> None:
    """Two motions of nearly equal support: no prediction, the exhaustive matches are judged
    ambiguous as without guiding."""
    config = replace(Config.default("kld"), checks=replace(Config.default().checks, hypotheses=1))
    other = np.array([-0.05, 0.06, -1.0])
    query_a, train_a = _planted_pair(rng, POSE, shared=150, n=200)
    query_b, train_b = _planted_pair(rng, other, shared=150, n=200)
    pair = (
        _features(
            np.vstack([query_a.points_m, query_b.points_m]),
            np.vstack([query_a.descriptors, query_b.descriptors]),
        ),
        _features(
            np.vstack([train_a.points_m, train_b.points_m]),
            np.vstack([train_a.descriptors, train_b.descriptors]),
        ),
    )
    reason, _, times = _register(config, scene, pair, None)
    assert times.guided == 0
    assert reason in ("ambiguous", "photometric")  # no thumbnails: the pixels cannot agree


def test_the_paper_profile_and_an_unguided_configuration_match_exhaustively(
    rng: np.random.Generator, scene: Scene
) -> None:
    pair = _planted_pair(rng, POSE)
    default = Config.default("kld")
    unguided = replace(default, matcher=replace(default.matcher, guided=False))
    for config in (Config.paper("kld"), unguided):
        assert _register(config, scene, pair, None)[2].guided == 0


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("guided", "yes", "matcher.guided must be true or false"),
        ("guided_radius_m", 0.0, "matcher.guided_radius_m must be > 0"),
        ("guided_prior_radius_m", -1.0, "matcher.guided_prior_radius_m must be >= 0"),
        ("guided_sample", 1, "matcher.guided_sample must be >= 2"),
        ("guided_max_distance", 300, "matcher.guided_max_distance must be <= 256"),
    ],
)
def test_bad_guided_settings_are_refused(key: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Config.from_dict({"matcher": {key: value}})


def _run(dataset: Dataset, vocabulary: Vocabulary, **matcher: Any) -> tuple[RunResult, float]:
    """A KLD run of ``dataset`` with ``matcher`` settings, and its worst located frame's
    position error against the ground truth [m]."""
    base = Config.default("kld")
    config = replace(base, matcher=replace(base.matcher, **matcher))
    result = run_dataset(dataset, config, vocabulary, progress=False)
    worst = 0.0
    for number, estimates in result.final.items():
        truth = dataset.sessions[number].poses()
        located = np.isfinite(estimates).all(axis=1)
        errors = np.linalg.norm(estimates[located, :2] - truth[located, :2], axis=1)
        worst = max(worst, float(errors.max(initial=0.0)))
    return result, worst


def test_loops_next_to_the_previous_frames_loop_are_guided_by_the_graph(
    small_dataset: Dataset,
) -> None:
    """With the sample stage out of reach, only the graph's guesses guide: most loops of the
    later sessions follow the previous frame's, and the map is as accurate as unguided."""
    never_sampled = {"guided_sample": 1_000_000}
    vocabulary = dataset_vocabulary(small_dataset, Config.default("kld"), progress=False)
    assert vocabulary is not None
    guessed, guessed_worst = _run(small_dataset, vocabulary, **never_sampled)
    alone, alone_worst = _run(small_dataset, vocabulary, guided_neighbours=0, **never_sampled)
    unguided, unguided_worst = _run(small_dataset, vocabulary, guided=False)
    accepted = sum(loop.accepted for loop in guessed.loops)
    guided = sum(frame.times.guided for frame in guessed.frames)
    fallbacks = sum(frame.times.guided_fallbacks for frame in guessed.frames)
    assert sum(frame.times.guided for frame in alone.frames) == 0
    assert sum(frame.times.guided for frame in unguided.frames) == 0
    assert accepted >= 10
    assert guided >= accepted // 2
    assert fallbacks <= guided // 4
    assert all(guessed.located())
    assert guessed_worst <= max(1.5 * unguided_worst, unguided_worst + 0.001)
    assert alone_worst == pytest.approx(unguided_worst, abs=1e-9)  # nothing guided: identical
