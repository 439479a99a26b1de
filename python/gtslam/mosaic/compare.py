"""Where two sessions' mosaics of the floor differ: :func:`compare_mosaics` →
:class:`ChangeMap` (docs/method.md §16.3).

Both mosaics lie on one :class:`~gtslam.mosaic.grid.MosaicGrid`, so they are compared pixel by
pixel where both cover the floor (blend weight at least ``min_weight`` in each):

1. each is smoothed by a Gaussian of ``smooth_mm`` within that common area (normalised
   convolution: uncovered pixels do not darken the edge), which averages out sensor noise,
   the carpet's finest texture and millimetres of registration error;
2. the later mosaic is divided by per-channel gains (exposure and white balance): the median
   ratio of the two smoothed mosaics over the pixels that look unchanged (colour distance
   under half the threshold), twice, starting from gains of 1;
3. the score is the colour difference ``‖later / gain - earlier‖`` in 8-bit DN, changed where
   it exceeds ``threshold_dn``, cleaned by a morphological opening and closing of radius
   ``clean_mm`` (specks and pin-holes).

The work is done in tiles with a halo wide enough for the smoothing and the clean-up, so the
result does not depend on the tiling and memory stays bounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.mosaic.blend import TILE_PX, Mosaic

__all__ = [
    "CLEAN_MM",
    "MIN_WEIGHT",
    "SMOOTH_MM",
    "THRESHOLD_DN",
    "ChangeMap",
    "compare_mosaics",
    "tint_changes",
]

#: Standard deviation of the Gaussian both mosaics are smoothed by [mm].
SMOOTH_MM = 3.0
#: Colour difference [DN, Euclidean over B, G, R] above which a pixel changed.
THRESHOLD_DN = 30.0
#: Radius of the opening and closing that clean the mask [mm] (at least one pixel).
CLEAN_MM = 2.0
#: The least blend weight a pixel needs in both mosaics to be compared (the feathered borders
#: of single images are left out).
MIN_WEIGHT = 0.05
#: Rounds of the gain estimate, and the least share of the compared pixels that must look
#: unchanged for it (else the gains stay 1).
GAIN_ROUNDS = 2
MIN_UNCHANGED = 0.02
#: Log-ratio histogram of the gain estimate: range and bin width (ratios 0.37 to 2.7).
_LOG_RANGE, _LOG_BIN = 1.0, 0.004
#: Smoothed values darker than this [DN] do not vote on the gain (their ratio is noise).
_GAIN_FLOOR_DN = 12.0


@dataclass(frozen=True, slots=True, eq=False)
class ChangeMap:
    """Where the later mosaic differs from the earlier one on their common ``grid``.

    ``mask`` ``(rows, columns)`` bool: changed; ``common`` bool: where both mosaics cover
    the floor and were compared; ``gains`` the later mosaic's per-channel gain (B, G, R)
    against the earlier; ``sessions`` the earlier and later mosaics' sessions."""

    mask: NDArray[np.bool_]
    common: NDArray[np.bool_]
    gains: tuple[float, float, float]
    sessions: tuple[tuple[int, ...], tuple[int, ...]]

    @property
    def changed_fraction(self) -> float:
        """The share of the compared floor that changed (0 when nothing was compared)."""
        compared = int(self.common.sum())
        return float(self.mask.sum()) / compared if compared else 0.0

    def __repr__(self) -> str:
        before, after = (", ".join(map(str, s)) for s in self.sessions)
        return (
            f"ChangeMap(sessions {before} -> {after}, {self.changed_fraction:.1%} of "
            f"{int(self.common.sum())} compared pixels changed, gains "
            f"{', '.join(f'{g:.3f}' for g in self.gains)})"
        )


def _check(value: float, name: str, positive: bool = True) -> float:
    number = float(value)
    if not math.isfinite(number) or number < 0 or (positive and number == 0):
        kind = "positive" if positive else "non-negative"
        raise ValueError(f"{name} must be a {kind} number, got {value!r}")
    return number


def _smoothed(
    image: NDArray[np.uint8], common: NDArray[np.float32], sigma_px: float
) -> NDArray[np.float32]:
    """``image`` smoothed by a Gaussian of ``sigma_px`` over the pixels where ``common`` is 1
    (normalised convolution; 0 elsewhere)."""
    weighted = image.astype(np.float32) * common[..., None]
    numerator = np.asarray(cv2.GaussianBlur(weighted, (0, 0), sigma_px), np.float32)
    denominator = np.asarray(cv2.GaussianBlur(common, (0, 0), sigma_px), np.float32)
    numerator /= np.maximum(denominator, np.float32(1e-6))[..., None]
    numerator *= common[..., None]
    return numerator


class _Tiles:
    """The tiles of two mosaics with a halo of ``halo`` pixels: the smoothed pair and the
    common area, for the tile and its halo."""

    def __init__(
        self, before: Mosaic, after: Mosaic, min_weight: float, sigma_px: float, halo: int
    ) -> None:
        self.before, self.after = before, after
        self.min_weight, self.sigma_px, self.halo = min_weight, sigma_px, halo

    def read(
        self, rows: slice, columns: slice
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], tuple[slice, slice]]:
        total_rows, total_columns = self.before.grid.shape
        r0, r1 = max(0, rows.start - self.halo), min(total_rows, rows.stop + self.halo)
        c0, c1 = max(0, columns.start - self.halo), min(total_columns, columns.stop + self.halo)
        window = (slice(r0, r1), slice(c0, c1))
        common = (self.before.weight[window] >= self.min_weight) & (
            self.after.weight[window] >= self.min_weight
        )
        weights = common.astype(np.float32)
        a = _smoothed(self.before.image[window], weights, self.sigma_px)
        b = _smoothed(self.after.image[window], weights, self.sigma_px)
        inner = (
            slice(rows.start - r0, rows.stop - r0),
            slice(columns.start - c0, columns.stop - c0),
        )
        return a, b, common, inner


def _distance(
    a: NDArray[np.float32], b: NDArray[np.float32], scale: NDArray[np.float32]
) -> NDArray[np.float32]:
    """The colour distance [DN] between ``a`` and ``b`` divided by its gains (``* scale``)."""
    difference = b * scale - a
    return np.asarray(np.sqrt(np.einsum("ijk,ijk->ij", difference, difference)), np.float32)


def _gains(
    tiles: _Tiles, grid_tiles: list[tuple[slice, slice]], threshold_dn: float
) -> tuple[float, float, float]:
    """Per-channel gain of the later mosaic: starting from 1, the median log-ratio over the
    pixels that look unchanged (distance under half the threshold), :data:`GAIN_ROUNDS`
    times; 1 where fewer than :data:`MIN_UNCHANGED` of the compared pixels look unchanged."""
    bins = round(2 * _LOG_RANGE / _LOG_BIN)
    gains = np.ones(3)
    for _ in range(GAIN_ROUNDS):
        counts = np.zeros((3, bins), np.int64)
        compared = 0
        scale = (1 / gains).astype(np.float32)
        for rows, columns in grid_tiles:
            a, b, common, inner = tiles.read(rows, columns)
            a, b, common = a[inner], b[inner], common[inner]
            compared += int(common.sum())
            calm = common & (_distance(a, b, scale) < threshold_dn / 2)
            for channel in range(3):
                x, y = a[..., channel][calm], b[..., channel][calm]
                keep = (x > _GAIN_FLOOR_DN) & (y > _GAIN_FLOOR_DN)
                index = np.floor((np.log(y[keep] / x[keep]) + _LOG_RANGE) / _LOG_BIN)
                index = index[(index >= 0) & (index < bins)].astype(np.int64)
                counts[channel] += np.bincount(index, minlength=bins)
        if counts.sum(axis=1).min() < MIN_UNCHANGED * max(compared, 1) or compared == 0:
            return 1.0, 1.0, 1.0
        cumulative = np.cumsum(counts, axis=1)
        for channel in range(3):
            half = cumulative[channel, -1] / 2
            median = int(np.searchsorted(cumulative[channel], half))
            gains[channel] = math.exp((median + 0.5) * _LOG_BIN - _LOG_RANGE)
    return float(gains[0]), float(gains[1]), float(gains[2])


def compare_mosaics(
    before: Mosaic,
    after: Mosaic,
    threshold_dn: float = THRESHOLD_DN,
    smooth_mm: float = SMOOTH_MM,
    clean_mm: float = CLEAN_MM,
    min_weight: float = MIN_WEIGHT,
    tile_px: int = TILE_PX,
) -> ChangeMap:
    """Where ``after`` differs from ``before`` (the module's steps; parameters in their units).

    Raises
    ------
    ValueError
        The mosaics are not on the same grid, or a parameter is not a positive number.
    """
    if before.grid != after.grid:
        raise ValueError(
            f"the mosaics must share one grid to be compared pixel by pixel, got {before.grid} "
            f"and {after.grid} (build both with the same grid=)"
        )
    threshold_dn = _check(threshold_dn, "threshold_dn")
    smooth_mm = _check(smooth_mm, "smooth_mm")
    clean_mm = _check(clean_mm, "clean_mm", positive=False)
    min_weight = _check(min_weight, "min_weight")
    grid = before.grid
    sigma_px = smooth_mm / grid.mm_per_px
    radius = max(1, round(clean_mm / grid.mm_per_px)) if clean_mm > 0 else 0
    halo = math.ceil(4 * sigma_px) + 4 * radius + 2
    tiles = _Tiles(before, after, min_weight, sigma_px, halo)
    grid_tiles = list(grid.tiles(tile_px))
    gains = _gains(tiles, grid_tiles, threshold_dn)
    scale = np.array([1 / g for g in gains], np.float32)
    kernel = (
        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        if radius
        else None
    )
    mask = np.zeros(grid.shape, bool)
    common = np.zeros(grid.shape, bool)
    for rows, columns in grid_tiles:
        a, b, shared, inner = tiles.read(rows, columns)
        distance = _distance(a, b, scale)
        distance[~shared] = 0.0
        changed = (distance > threshold_dn).astype(np.uint8)
        if kernel is not None:
            changed = np.asarray(cv2.morphologyEx(changed, cv2.MORPH_OPEN, kernel), np.uint8)
            changed = np.asarray(cv2.morphologyEx(changed, cv2.MORPH_CLOSE, kernel), np.uint8)
        mask[rows, columns] = (changed[inner] > 0) & shared[inner]
        common[rows, columns] = shared[inner]
    return ChangeMap(mask, common, gains, (before.sessions, after.sessions))


def tint_changes(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    colour_bgr: tuple[int, int, int] = (255, 0, 255),
    opacity: float = 0.6,
) -> NDArray[np.uint8]:
    """A copy of the BGR ``image`` with the ``mask`` pixels tinted ``colour_bgr``."""
    tinted = image.copy()
    colour = np.array(colour_bgr, np.float32)
    selected = tinted[mask].astype(np.float32)
    tinted[mask] = np.clip(np.rint((1 - opacity) * selected + opacity * colour), 0, 255)
    return tinted
