"""Geometry kernels against the best Python alternatives (shapely 2, OpenCV, NumPy).

Footprints are 0.99 x 0.55 m rectangles, rotated, scattered over a 5 x 5 m floor; the camera is
the paper's (1266 x 711 pixels, 0.72 m above the floor, here tilted 3°).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import pytest
import shapely
from gtslam import Distortion, ground_points, overlap_area, overlap_areas
from numpy.typing import NDArray

Array = NDArray[np.float64]
Benchmark = Callable[..., Any]

WIDTH, HEIGHT = 1266, 711
R_CO = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rectangle(x: float, y: float, theta: float) -> Array:
    half = np.array([[-0.495, -0.275], [0.495, -0.275], [0.495, 0.275], [-0.495, 0.275]])
    c, s = np.cos(theta), np.sin(theta)
    return np.asarray(half @ np.array([[c, s], [-s, c]]) + [x, y], dtype=np.float64)


@pytest.fixture(scope="module")
def footprints() -> tuple[Array, Array]:
    """One footprint in the middle of the floor and 10 000 scattered ones."""
    rng = np.random.default_rng(11)
    xy, theta = rng.uniform(0.0, 5.0, (10_000, 2)), rng.uniform(-np.pi, np.pi, 10_000)
    polys = np.stack([rectangle(x, y, t) for (x, y), t in zip(xy, theta, strict=True)])
    return rectangle(2.5, 2.5, 0.3), polys


@pytest.fixture(scope="module")
def camera() -> tuple[Array, Array, Array]:
    """K, T_RC and 1000 random pixels."""
    K = np.array([[1140.0, 0.0, 633.0], [0.0, 1140.0, 355.5], [0.0, 0.0, 1.0]])
    pitch = np.pi / 2 - np.radians(3.0)
    T_RC = np.eye(4)
    T_RC[:3, :3] = [
        [np.cos(pitch), 0, np.sin(pitch)],
        [0, 1, 0],
        [-np.sin(pitch), 0, np.cos(pitch)],
    ]
    T_RC[:3, 3] = [0.05, 0.0, 0.72]
    pixels = np.random.default_rng(7).uniform([0, 0], [WIDTH, HEIGHT], (1000, 2))
    return K, T_RC, pixels


def numpy_ground_points(pixels: Array, K: Array, T_RC: Array) -> Array:
    """Vectorised exact ray–floor intersection."""
    rays = np.column_stack([pixels, np.ones(len(pixels))]) @ np.linalg.inv(K).T
    rays = rays @ (T_RC[:3, :3] @ R_CO).T
    scale = -T_RC[2, 3] / rays[:, 2]
    return np.asarray(T_RC[:2, 3] + scale[:, None] * rays[:, :2], dtype=np.float64)


# --- overlap_many ----------------------------------------------------------------------------


@pytest.mark.benchmark(group="overlap_many")
def test_overlap_areas_gtslam(benchmark: Benchmark, footprints: tuple[Array, Array]) -> None:
    poly, polys = footprints
    got = benchmark(overlap_areas, poly, polys)
    expected = shapely.area(shapely.intersection(shapely.Polygon(poly), shapely.polygons(polys)))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert np.count_nonzero(got) > 50


@pytest.mark.benchmark(group="overlap_many")
def test_overlap_areas_shapely(benchmark: Benchmark, footprints: tuple[Array, Array]) -> None:
    poly, polys = footprints
    a, bs = shapely.Polygon(poly), shapely.polygons(polys)
    got = benchmark(lambda: shapely.area(shapely.intersection(a, bs)))
    assert np.count_nonzero(got) > 50


# --- overlap_one -----------------------------------------------------------------------------

PAIR = (rectangle(2.5, 2.5, 0.3), rectangle(2.9, 2.7, 1.1))
PAIR_AREA = float(shapely.Polygon(PAIR[0]).intersection(shapely.Polygon(PAIR[1])).area)


@pytest.mark.benchmark(group="overlap_one")
def test_overlap_area_gtslam(benchmark: Benchmark) -> None:
    assert benchmark(overlap_area, *PAIR) == pytest.approx(PAIR_AREA, rel=1e-12)


@pytest.mark.benchmark(group="overlap_one")
def test_overlap_area_opencv(benchmark: Benchmark) -> None:
    a, b = (p.astype(np.float32) for p in PAIR)
    area, _ = benchmark(cv2.intersectConvexConvex, a, b)
    assert area == pytest.approx(PAIR_AREA, rel=1e-5)


@pytest.mark.benchmark(group="overlap_one")
def test_overlap_area_shapely(benchmark: Benchmark) -> None:
    a, b = (shapely.Polygon(p) for p in PAIR)
    assert benchmark(lambda: a.intersection(b).area) == pytest.approx(PAIR_AREA, rel=1e-12)


# --- ground_points ---------------------------------------------------------------------------


@pytest.mark.benchmark(group="ground_points")
def test_ground_points_gtslam(benchmark: Benchmark, camera: tuple[Array, Array, Array]) -> None:
    K, T_RC, pixels = camera
    got = benchmark(ground_points, pixels, K, T_RC)
    np.testing.assert_allclose(got, numpy_ground_points(pixels, K, T_RC), atol=1e-12)


@pytest.mark.benchmark(group="ground_points")
def test_ground_points_numpy(benchmark: Benchmark, camera: tuple[Array, Array, Array]) -> None:
    K, T_RC, pixels = camera
    got = benchmark(numpy_ground_points, pixels, K, T_RC)
    assert got.shape == (1000, 2)
    assert np.isfinite(got).all()


# --- undistort -------------------------------------------------------------------------------

LENS_K = np.array([[918.6, 0.0, 633.8], [0.0, 919.9, 353.1], [0.0, 0.0, 1.0]])
WIDE_LENS = Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003))
KEYPOINTS = np.random.default_rng(5).uniform([0, 0], [WIDTH, HEIGHT], (1000, 2))
#: OpenCV's inverse iterated to convergence (its default 5 iterations leave 0.14 px here).
TIGHT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)


def opencv_undistort(pixels: Array) -> Array:
    points = pixels.reshape(-1, 1, 2)
    out = cv2.undistortPoints(points, LENS_K, WIDE_LENS.as_array(), None, None, LENS_K, TIGHT)
    return np.asarray(out, np.float64).reshape(-1, 2)


@pytest.mark.benchmark(group="undistort")
def test_undistort_gtslam(benchmark: Benchmark) -> None:
    got = benchmark(WIDE_LENS.undistort, KEYPOINTS, LENS_K)
    np.testing.assert_allclose(got, opencv_undistort(KEYPOINTS), atol=1e-6)


@pytest.mark.benchmark(group="undistort")
def test_undistort_opencv(benchmark: Benchmark) -> None:
    got = benchmark(opencv_undistort, KEYPOINTS)
    np.testing.assert_allclose(WIDE_LENS.distort(got, LENS_K), KEYPOINTS, atol=1e-6)
