"""``RobustEstimate.runner_up_inliers``: the support of the best RANSAC hypothesis distinct from
the winner, through the Python binding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gtslam import estimate_transform
from gtslam.estimate import DISTINCT_THRESHOLDS
from numpy.typing import NDArray


def rotate(points: NDArray[np.float64], theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return points @ np.array([[c, s], [-s, c]])


def footprint_points(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    return rng.uniform((-0.3, -0.5), (0.3, 0.5), (n, 2))


def test_two_overlaid_motions_give_the_smaller_ones_support(rng: np.random.Generator) -> None:
    # 80 matches of the true step and 50 of an alias a quarter turn away (a tile's print), plus
    # 40 false matches anywhere: the winner is the step, the runner-up the alias.
    step = np.array([0.33, -0.01, 0.02])
    b = footprint_points(rng, 170)
    a = rotate(b, step[2]) + step[:2]
    a[80:130] = rotate(b[80:130], step[2] + math.pi / 2) + step[:2] + (0.05, 0.02)
    a[130:] = footprint_points(rng, 40)
    estimate = estimate_transform(
        a, b, loss="cauchy", c=1.0, sigma_m=0.005, ransac_runner_up_ratio=0.3
    )
    np.testing.assert_allclose(estimate.pose, step, atol=1e-3)
    assert 80 <= estimate.inliers <= 82
    assert 50 <= estimate.runner_up_inliers <= 52
    assert "runner_up_inliers=" in repr(estimate)
    # Swap the roles: the alias now has the larger support and wins.
    a[:40] = footprint_points(rng, 40)
    swapped = estimate_transform(
        a, b, loss="cauchy", c=1.0, sigma_m=0.005, ransac_runner_up_ratio=0.3
    )
    assert abs(math.remainder(swapped.pose[2] - step[2] - math.pi / 2, math.tau)) < 1e-3
    assert 50 <= swapped.inliers <= 52
    assert 40 <= swapped.runner_up_inliers <= 42
    with pytest.raises(AttributeError):
        estimate.runner_up_inliers = 0  # type: ignore[misc]


def test_a_clean_motion_has_next_to_no_runner_up(rng: np.random.Generator) -> None:
    step = np.array([0.3, 0.05, -0.2])
    b = footprint_points(rng, 200)
    a = rotate(b, step[2]) + step[:2] + rng.normal(0, 2e-4, (200, 2))
    a[:30] = footprint_points(rng, 30)
    for seed in range(5):
        estimate = estimate_transform(
            a, b, loss="cauchy", c=1.0, sigma_m=0.005, seed=seed, ransac_runner_up_ratio=0.2
        )
        assert estimate.inliers >= 168
        assert estimate.runner_up_inliers <= 3
    assert DISTINCT_THRESHOLDS == 3.0


def test_runner_up_needs_ransac_and_a_valid_ratio(rng: np.random.Generator) -> None:
    b = footprint_points(rng, 50)
    a = b + np.array([0.1, 0.0])
    assert estimate_transform(a, b, init="kabsch").runner_up_inliers == 0
    assert estimate_transform(a, b, sigma_m=0.005).runner_up_inliers == 0
    first = estimate_transform(a, b, sigma_m=0.005, ransac_runner_up_ratio=0.5)
    assert first.pose == estimate_transform(a, b, sigma_m=0.005, ransac_runner_up_ratio=0.5).pose
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="ransac_runner_up_ratio"):
            estimate_transform(a, b, ransac_runner_up_ratio=bad)
