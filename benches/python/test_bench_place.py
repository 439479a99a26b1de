"""Front end and place recognition against bare OpenCV on 1266x711 floor images.

Run ``pytest benches/python/test_bench_place.py --benchmark-enable --benchmark-only`` to time;
by default each benchmark runs once as a correctness test. The image is a carpet-like texture
(colour noise summed over five scales), the paper's ORB parameters give 1 000 keypoints, and
the second view is the same floor shifted by (40, 25) pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import pytest
from gtslam.camera import Camera
from gtslam.features import PAPER_ORB, Features, extract_features
from gtslam.matching import match_features
from gtslam.place import PlaceDatabase, Vocabulary
from numpy.typing import NDArray

HEIGHT, WIDTH = 711, 1266
Benchmark = Callable[..., Any]


def textured(seed: int, height: int, width: int) -> NDArray[np.uint8]:
    rng = np.random.default_rng(seed)
    total = np.zeros((height, width, 3))
    for scale, weight in [(1, 0.35), (2, 0.3), (4, 0.2), (8, 0.1), (32, 0.05)]:
        small = rng.random((height // scale + 1, width // scale + 1, 3)).astype(np.float32)
        total += weight * cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    total = (total - total.min()) / (total.max() - total.min())
    return (255 * total).astype(np.uint8)


CAMERA = Camera(
    np.array([[918.6, 0.0, 634.3], [0.0, 919.9, 353.6], [0.0, 0.0, 1.0]]),
    np.array(
        [[0.0, 0.0, 1.0, 0.095], [0.0, 1.0, 0.0, -0.012], [-1.0, 0.0, 0.0, 0.72], [0, 0, 0, 1]]
    ),
    WIDTH,
    HEIGHT,
)


@pytest.fixture(scope="module")
def views() -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    big = textured(3, HEIGHT + 25, WIDTH + 40)
    return np.ascontiguousarray(big[25:, 40:]), np.ascontiguousarray(big[:-25, :-40])


@pytest.fixture(scope="module")
def features(views: tuple[NDArray[np.uint8], NDArray[np.uint8]]) -> tuple[Features, Features]:
    return extract_features(views[0], CAMERA), extract_features(views[1], CAMERA)


@pytest.mark.benchmark(group="features")
def test_extract_features(benchmark: Benchmark, views: Any) -> None:
    result = benchmark(extract_features, views[0], CAMERA)
    assert len(result) == 1000
    assert result.points_m.shape == (1000, 2)


@pytest.mark.benchmark(group="features")
def test_bare_gray_and_orb(benchmark: Benchmark, views: Any) -> None:
    orb = PAPER_ORB.create()

    def bare() -> tuple[Any, Any]:
        gray = cv2.cvtColor(views[0], cv2.COLOR_BGR2GRAY)
        return orb.detectAndCompute(gray, None)  # type: ignore[no-any-return]

    keypoints, descriptors = benchmark(bare)
    assert descriptors.shape == (len(keypoints), 32) == (1000, 32)


@pytest.mark.benchmark(group="matching")
def test_match_features(benchmark: Benchmark, features: tuple[Features, Features]) -> None:
    a, b = features
    matches = benchmark(match_features, b, a)
    shift = b.keypoints_px[matches.query_idx] - a.keypoints_px[matches.train_idx]
    assert len(matches) > 300
    assert np.median(np.abs(shift - (40, 25))) < 1.0


@pytest.mark.benchmark(group="matching")
def test_bfmatcher_knn_and_ratio_test(
    benchmark: Benchmark, features: tuple[Features, Features]
) -> None:
    a, b = features
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def bare() -> list[tuple[int, int]]:
        pairs = matcher.knnMatch(b.descriptors, a.descriptors, k=2)
        return [
            (p[0].queryIdx, p[0].trainIdx)
            for p in pairs
            if len(p) == 2 and p[0].distance < 0.5 * p[1].distance
        ]

    kept = benchmark(bare)
    matches = match_features(b, a)
    assert kept == list(zip(matches.query_idx.tolist(), matches.train_idx.tolist(), strict=True))


@pytest.fixture(scope="module")
def database() -> tuple[PlaceDatabase, NDArray[np.uint8]]:
    """1 000 frames of 1 000 clustered descriptors over a k=9, L=5 vocabulary."""
    rng = np.random.default_rng(0)
    prototypes = rng.integers(0, 256, (8192, 32), dtype=np.uint8)

    def frame() -> NDArray[np.uint8]:
        rows = prototypes[rng.integers(0, 8192, 1000)]
        return rows ^ np.packbits(rng.random((1000, 256)) < 24 / 256, axis=1)

    vocabulary = Vocabulary.train([frame() for _ in range(50)])
    db = PlaceDatabase(vocabulary)
    for _ in range(1000):
        db.add(frame())
    return db, frame()


@pytest.mark.benchmark(group="place")
def test_query_1000_frames(benchmark: Benchmark, database: Any) -> None:
    db, query = database
    hits = benchmark(db.query, query)
    assert len(hits) == 10
    assert hits == sorted(hits, key=lambda hit: (-hit[1], hit[0]))


@pytest.mark.benchmark(group="place")
def test_transform_1000(benchmark: Benchmark, database: Any) -> None:
    db, query = database
    vector = benchmark(db.vocabulary.transform, query)
    assert vector.weights.sum() == pytest.approx(1.0)
