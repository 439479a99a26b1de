"""Descriptor matching against OpenCV's BFMatcher + ratio test and a NumPy brute force."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import pytest
from gtslam.features import extract_features
from gtslam.matching import Matches, match_features
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.typing import NDArray
from test_features import CAMERA, textured


def opencv_ratio_test(
    query: NDArray[np.uint8], train: NDArray[np.uint8], ratio: float
) -> tuple[list[int], list[int], list[float]]:
    """The textbook recipe: BFMatcher(NORM_HAMMING).knnMatch(k=2), keep d1 < ratio * d2."""
    q_idx, t_idx, dist = [], [], []
    for pair in cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(query, train, k=2):
        if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance:
            q_idx.append(pair[0].queryIdx)
            t_idx.append(pair[0].trainIdx)
            dist.append(pair[0].distance)
    return q_idx, t_idx, dist


def numpy_ratio_test(
    query: NDArray[np.uint8], train: NDArray[np.uint8], ratio: float
) -> tuple[list[int], list[int]]:
    """Brute force with np.unpackbits; a stable sort keeps the lower index first on ties."""
    bits = np.unpackbits(query[:, None, :] ^ train[None, :, :], axis=2).sum(axis=2)
    order = np.argsort(bits, axis=1, kind="stable")
    rows = np.arange(len(query))
    d1, d2 = bits[rows, order[:, 0]], bits[rows, order[:, 1]]
    keep = d1 < ratio * d2
    return np.flatnonzero(keep).tolist(), order[keep, 0].tolist()


def planted(
    rng: np.random.Generator, n_query: int, n_train: int, shared: int, flips: float = 0.05
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Random descriptor sets where ``shared`` query rows are noisy copies of train rows."""
    train = rng.integers(0, 256, (n_train, 32), dtype=np.uint8)
    query = rng.integers(0, 256, (n_query, 32), dtype=np.uint8)
    source = rng.choice(n_train, shared, replace=False)
    noise = np.packbits(rng.random((shared, 256)) < flips, axis=1)
    query[:shared] = train[source] ^ noise
    return query, train


def assert_equal_to_opencv(matches: Matches, query: Any, train: Any, ratio: float) -> None:
    q_idx, t_idx, dist = opencv_ratio_test(query, train, ratio)
    assert matches.query_idx.tolist() == q_idx
    assert matches.train_idx.tolist() == t_idx
    assert matches.distances.tolist() == dist


@pytest.mark.parametrize("ratio", [0.5, 0.8, 1.0])
def test_bruteforce_agrees_with_opencv_on_random_descriptors(
    rng: np.random.Generator, ratio: float
) -> None:
    query, train = planted(rng, 800, 1000, 300)
    matches = match_features(query, train, ratio)
    assert_equal_to_opencv(matches, query, train, ratio)
    assert matches.query_idx.dtype == np.intp
    assert matches.distances.dtype == np.float64
    if ratio == 0.5:
        assert 280 <= len(matches) <= 310  # the planted pairs, a few bits apart


def test_bruteforce_agrees_with_opencv_and_numpy_on_orb_features() -> None:
    # Two views of one floor: the second image is the first shifted by (40, 25) pixels.
    big = textured(5, 711 + 25, 1266 + 40)
    a = extract_features(big[25:, 40:], CAMERA)
    b = extract_features(big[:-25, :-40], CAMERA)
    matches = match_features(b, a)
    assert_equal_to_opencv(matches, b.descriptors, a.descriptors, 0.5)
    q_idx, t_idx = numpy_ratio_test(b.descriptors, a.descriptors, 0.5)
    assert (matches.query_idx.tolist(), matches.train_idx.tolist()) == (q_idx, t_idx)
    # The matched keypoints are the same floor texture: 40, 25 pixels apart.
    shift = b.keypoints_px[matches.query_idx] - a.keypoints_px[matches.train_idx]
    assert np.median(np.abs(shift - (40, 25)), axis=0).max() < 1.0
    points_b, points_a = matches.points(b, a)
    assert np.array_equal(points_b, b.points_m[matches.query_idx])
    assert np.array_equal(points_a, a.points_m[matches.train_idx])


def test_matching_is_deterministic(rng: np.random.Generator) -> None:
    query, train = planted(rng, 500, 600, 200, flips=0.15)
    first = match_features(query, train, 0.8)
    for _ in range(3):
        again = match_features(query.copy(), train.copy(), 0.8)
        assert np.array_equal(first.query_idx, again.query_idx)
        assert np.array_equal(first.train_idx, again.train_idx)
        assert np.array_equal(first.distances, again.distances)


def test_the_ratio_test_is_strict() -> None:
    query = np.zeros((1, 32), np.uint8)
    train = np.zeros((2, 32), np.uint8)
    train[0, :2] = 0x1F  # 10 bits from the query
    train[1, :4] = 0x1F  # 20 bits
    assert len(match_features(query, train, 0.5)) == 0  # 10 < 0.5 * 20 is false
    hit = match_features(query, train, 0.51)
    assert (hit.query_idx.tolist(), hit.train_idx.tolist(), hit.distances.tolist()) == (
        [0],
        [0],
        [10.0],
    )


def test_edge_cases_do_not_crash(rng: np.random.Generator) -> None:
    some = rng.integers(0, 256, (5, 32), dtype=np.uint8)
    empty = np.empty((0, 32), np.uint8)
    for method in ("bruteforce", "flann"):
        for query, train in [(empty, some), (some, empty), (empty, empty), (some, some[:1])]:
            matches = match_features(query, train, method=method)  # type: ignore[arg-type]
            assert len(matches) == 0
            assert matches.query_idx.shape == matches.train_idx.shape == (0,)
        two = match_features(some[:1], some[:2], method=method)  # type: ignore[arg-type]
        assert (two.query_idx.tolist(), two.train_idx.tolist()) == ([0], [0])


@pytest.mark.parametrize(
    ("query", "kwargs", "error", "match"),
    [
        (np.zeros((3, 32), np.float32), {}, TypeError, "uint8"),
        ([[0] * 32], {}, TypeError, "uint8"),
        (np.zeros((3, 31), np.uint8), {}, ValueError, r"\(N, 32\)"),
        (np.zeros(32, np.uint8), {}, ValueError, r"\(N, 32\)"),
        (np.zeros((3, 32), np.uint8), {"ratio": 1.5}, ValueError, "ratio"),
        (np.zeros((3, 32), np.uint8), {"ratio": -0.1}, ValueError, "ratio"),
        (np.zeros((3, 32), np.uint8), {"method": "hnsw"}, ValueError, "method"),
    ],
)
def test_bad_arguments(
    query: Any, kwargs: dict[str, Any], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        match_features(query, np.zeros((4, 32), np.uint8), **kwargs)


def test_flann_mode_returns_valid_pairs(rng: np.random.Generator) -> None:
    query, train = planted(rng, 400, 500, 200, flips=0.0)
    matches = match_features(query, train, 0.5, method="flann")
    assert np.all(np.diff(matches.query_idx) > 0)
    assert np.all((matches.train_idx >= 0) & (matches.train_idx < len(train)))
    expected = np.linalg.norm(
        query[matches.query_idx].astype(np.float32) - train[matches.train_idx].astype(np.float32),
        axis=1,
    )
    np.testing.assert_allclose(matches.distances, expected, rtol=1e-5, atol=1e-3)
    # Exact copies (L2 distance 0) pass any ratio; the approximate search finds nearly all.
    found = set(matches.query_idx[matches.distances == 0].tolist())
    assert len(found & set(range(200))) >= 180


def test_flann_mode_on_orb_features_finds_shifted_keypoints() -> None:
    big = textured(6, 711 + 20, 1266 + 30)
    a = extract_features(big[20:, 30:], CAMERA)
    b = extract_features(big[:-20, :-30], CAMERA)
    matches = match_features(b, a, 0.5, method="flann")
    assert len(matches) > 100
    shift = b.keypoints_px[matches.query_idx] - a.keypoints_px[matches.train_idx]
    inliers = np.all(np.abs(shift - (30, 20)) < 1.5, axis=1)
    assert inliers.mean() > 0.5


@settings(max_examples=50, deadline=None)
@given(
    hnp.arrays(np.uint8, st.tuples(st.integers(0, 12), st.just(32))),
    hnp.arrays(np.uint8, st.tuples(st.integers(0, 12), st.just(32))),
    st.floats(0.0, 1.0),
)
def test_bruteforce_equals_opencv_on_any_small_sets(
    query: NDArray[np.uint8], train: NDArray[np.uint8], ratio: float
) -> None:
    matches = match_features(query, train, ratio)
    if len(query) and len(train) >= 2:
        assert_equal_to_opencv(matches, query, train, ratio)
    else:
        assert len(matches) == 0
