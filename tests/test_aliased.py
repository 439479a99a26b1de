"""The aliased presets: a floor that repeats (printed tiles, quilted stone stamps), steps of
little overlap, and the wrong but confident odometry fit they provoke in the default profile."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from gtslam import Config, overlap_area, overlap_areas
from gtslam.features import extract_features
from gtslam.matching import match_features
from gtslam.registration import robust_fit
from gtslam.se2 import between, transform_polygons
from gtslam.synthetic import PRESETS, Scene
from gtslam.synthetic.aliased import GROUT_M, TILE_M
from gtslam.synthetic.floor import make_floor
from numpy.typing import NDArray


@pytest.mark.parametrize("name", ["tiny-aliased", "small-aliased"])
def test_paths_have_low_overlap_steps(name: str) -> None:
    preset = PRESETS[name]
    scene = Scene(preset, 0)  # plans only
    footprint = scene.camera.footprint()
    area = overlap_area(footprint, footprint)
    overlaps = []
    for path in scene.paths:
        polygons = transform_polygons(footprint, path)
        overlaps += [
            float(overlap_areas(p, q[None])[0]) / area for p, q in itertools.pairwise(polygons)
        ]
    fractions = np.array(overlaps)
    low = (fractions >= 0.15) & (fractions <= 0.24)
    assert low.sum() >= 1  # a few steps leave about 20 %
    assert np.mean(low) < 0.15
    assert fractions.min() >= 0.15
    assert np.mean((fractions >= 0.27) & (fractions <= 0.46)) > 0.8  # the rest 30-45 %


def test_aliased_floor_is_seeded_and_its_tiles_repeat() -> None:
    def floor() -> NDArray[np.uint8]:
        return make_floor(3.0, 1.2, 0.002, np.random.default_rng(3), "aliased").texels

    texels = floor()
    np.testing.assert_array_equal(texels, floor())
    gray = texels.mean(axis=2)
    # Right of the threshold (within 5 % of the width of the middle) the floor is tiled:
    # columns of grout every tile period are darker than the tiles.
    right = gray[:, gray.shape[1] * 3 // 5 :]
    profile = right.mean(axis=0)
    period = TILE_M / 0.002
    centred = profile - profile.mean()
    lags = np.arange(60, 240)
    autocorrelation = [np.mean(centred[:-lag] * centred[lag:]) for lag in lags]
    assert lags[int(np.argmax(autocorrelation))] == pytest.approx(period, abs=2)
    assert max(autocorrelation) > 0.5 * np.mean(centred**2)
    # Tile prints recur: some pair of distinct tiles has the same print up to quarter turns.
    first_column = int(np.argmin(profile[: round(period)]))
    first_row = int(np.argmin(right.mean(axis=1)[: round(period)]))
    side = round((TILE_M - 2 * GROUT_M) / 0.002) - 20  # inside a tile, clear of the bevel
    patches = []
    for c0 in range(first_column + 12, right.shape[1] - side, round(period)):
        for r0 in range(first_row + 12, right.shape[0] - side, round(period)):
            patch = right[r0 : r0 + side, c0 : c0 + side]
            patches.append((patch - patch.mean()) / patch.std())
    assert len(patches) >= 6
    best = 0.0
    for i, p in enumerate(patches):
        for q in patches[i + 1 :]:
            for k in range(4):
                best = max(best, float(np.mean(p * np.rot90(q, k))))
    assert best > 0.8


def test_tiny_aliased_provokes_a_wrong_but_confident_odometry_fit() -> None:
    """Successive frames of the tiny aliased preset, matched and fitted as the default
    profile's odometry does (unchanged since commit 1480633): at least one accepted fit is off
    by more than 1 cm or 1 deg although it has as many inliers as the median right fit and a
    covariance as tight as a right fit's, so neither tells it apart."""
    config = Config.default("kld")
    scene = Scene(PRESETS["tiny-aliased"], 0)
    fits = []  # (wrong, inliers, sigma_m)
    for session in range(len(scene.preset.frames)):
        previous = None
        for image, pose in scene.frames(session):
            features = extract_features(image, scene.camera, config.orb)
            if previous is not None:
                features_a, pose_a = previous
                matches = match_features(features_a, features, config.matcher.ratio)
                if len(matches) >= config.loop.min_matches:
                    points_a, points_b = matches.points(features_a, features)
                    estimate = robust_fit(points_a, points_b, config.estimator)
                    truth = between(np.array(pose_a), np.array(pose))
                    error = between(truth, np.array(estimate.pose))
                    wrong = math.hypot(*error[:2]) > 0.01 or abs(math.degrees(error[2])) > 1
                    sigma_m = math.sqrt(float(np.linalg.eigvalsh(estimate.cov[:2, :2]).max()))
                    fits.append((wrong, estimate.inliers, sigma_m))
            previous = (features, pose)
    right = [(inliers, sigma) for wrong, inliers, sigma in fits if not wrong]
    median_inliers = float(np.median([inliers for inliers, _ in right]))
    loosest_sigma = max(sigma for _, sigma in right)
    confident_wrong = [
        (inliers, sigma)
        for wrong, inliers, sigma in fits
        if wrong and inliers >= median_inliers and sigma <= loosest_sigma
    ]
    assert len(right) >= len(fits) // 2
    assert confident_wrong, fits
