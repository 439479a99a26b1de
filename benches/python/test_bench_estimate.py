"""The robust SE(2) estimator against a NumPy IRLS and OpenCV's RANSAC on 1 000 matches.

The matches are those of two successive floor frames: the true motion with 0.2 mm noise, and
40 % false matches spread uniformly over the 0.6 m x 0.35 m footprint. Group ``estimate``:
IRLS (Geman–McClure, σ = 5 mm) from a Kabsch start, gtslam against the plain-NumPy reference
IRLS (vectorised weighted Kabsch per step) for the same number of steps, both with the
covariance. Group ``estimate_ransac``: gtslam's two-point RANSAC start plus IRLS against
``cv2.estimateAffinePartial2D`` (RANSAC and LM refinement of a similarity, not a rigid
transform, so only a speed baseline) at the same 5 mm threshold and confidence.

Run ``pytest benches/python/test_bench_estimate.py --benchmark-enable --benchmark-only`` to
time; by default each benchmark runs once as a correctness test.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from gtslam import estimate_transform
from numpy.typing import NDArray

# The NumPy baseline is the tests' reference implementation.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
import reference

Array = NDArray[np.float64]
Benchmark = Callable[..., Any]

MATCHES = 1000
OUTLIER_FRACTION = 0.4
SIGMA = 0.005
THRESHOLD = 0.005
TRUTH = np.array([0.12, -0.05, 0.4])


@pytest.fixture(scope="module")
def matches() -> tuple[Array, Array]:
    rng = np.random.default_rng(7)
    low, high = np.array([-0.3, -0.175]), np.array([0.3, 0.175])
    c, s = math.cos(TRUTH[2]), math.sin(TRUTH[2])
    rot = np.array([[c, -s], [s, c]])
    points_b = rng.uniform(low, high, (MATCHES, 2))
    points_a = points_b @ rot.T + TRUTH[:2] + rng.normal(0.0, 2e-4, (MATCHES, 2))
    k = int(OUTLIER_FRACTION * MATCHES)
    points_a[:k] = rng.uniform(low, high, (k, 2)) @ rot.T + TRUTH[:2]
    return points_a, points_b


def assert_recovered(pose: Array | tuple[float, float, float], tol_m: float = 1e-4) -> None:
    d = np.asarray(pose) - TRUTH
    assert math.hypot(d[0], d[1]) < tol_m
    assert abs(reference.wrap_angle(float(d[2]))) < tol_m / 0.3  # over a 0.3 m lever


def numpy_estimate(a: Array, b: Array, iterations: int) -> tuple[Array, Array]:
    """The reference: Kabsch start, ``iterations`` IRLS steps, covariance."""
    start = reference.weighted_kabsch(a, b, np.ones(len(a)))
    pose, weights, _, _ = reference.irls_rigid(
        a, b, start, "geman_mcclure", 0.354, SIGMA, iterations, tolerance=0.0
    )
    return pose, reference.pose_covariance(pose, a, weights, SIGMA)


@pytest.mark.benchmark(group="estimate")
def test_gtslam_irls(benchmark: Benchmark, matches: tuple[Array, Array]) -> None:
    a, b = matches
    est = benchmark(estimate_transform, a, b, sigma_m=SIGMA, init="kabsch")
    assert est.converged
    assert_recovered(est.pose)


@pytest.mark.benchmark(group="estimate")
def test_numpy_irls(benchmark: Benchmark, matches: tuple[Array, Array]) -> None:
    a, b = matches
    est = estimate_transform(a, b, sigma_m=SIGMA, init="kabsch")
    pose, cov = benchmark(numpy_estimate, a, b, est.iterations)
    assert_recovered(pose)
    np.testing.assert_allclose(pose, est.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cov, est.cov, rtol=1e-6)


@pytest.mark.benchmark(group="estimate_ransac")
def test_gtslam_ransac(benchmark: Benchmark, matches: tuple[Array, Array]) -> None:
    a, b = matches
    est = benchmark(
        estimate_transform, a, b, sigma_m=SIGMA, init="ransac", ransac_threshold_m=THRESHOLD
    )
    assert_recovered(est.pose)
    assert est.inliers >= MATCHES - int(OUTLIER_FRACTION * MATCHES)


@pytest.mark.benchmark(group="estimate_ransac")
def test_opencv_ransac(benchmark: Benchmark, matches: tuple[Array, Array]) -> None:
    a, b = matches
    matrix, inliers = benchmark(
        cv2.estimateAffinePartial2D,
        b,
        a,
        method=cv2.RANSAC,
        ransacReprojThreshold=THRESHOLD,
        maxIters=1000,
        confidence=0.999,
    )
    scale = math.hypot(matrix[0, 0], matrix[1, 0])
    assert scale == pytest.approx(1.0, abs=1e-3)
    theta = math.atan2(matrix[1, 0], matrix[0, 0])
    assert_recovered(np.array([matrix[0, 2], matrix[1, 2], theta]), tol_m=1e-3)
    assert int(inliers.sum()) >= MATCHES - int(OUTLIER_FRACTION * MATCHES)
