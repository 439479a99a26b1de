"""Randomised patch quilting of a texture photo: a floor from a real photo, never a tile.

Overlapping square patches are cut from the photo at random places, rotations, scales and
mirrorings and blended with Hann windows. A 512x512 photo is still reused many times over a
large floor (recognisable stones in many places, which makes false loop closures likely), so
the floor adds location-unique procedural detail on top (:func:`gtslam.synthetic.floor.make_floor`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

#: The CC0 texture photos scikit-image ships (no download needed).
PHOTOS = ("gravel", "grass")
#: Patch side [m] and the range of random scales applied to the photo.
PATCH_M, SCALES = 0.3, (0.85, 1.2)


def load_photo(name: str) -> NDArray[np.float32]:
    """Photo ``name`` of :data:`PHOTOS` as float32 log-luminance, zero mean, unit variance."""
    if name not in PHOTOS:
        raise ValueError(f"unknown photo {name!r}; choose one of {', '.join(PHOTOS)}")
    from skimage import data

    gray = np.asarray(getattr(data, name)(), np.float64)
    if gray.ndim == 3:
        gray = gray.mean(axis=2)
    log = np.log1p(gray)
    return np.asarray((log - log.mean()) / log.std(), np.float32)


def quilt(
    photo: NDArray[np.float32],
    shape: tuple[int, int],
    texels_per_pixel: float,
    texel_m: float,
    rng: np.random.Generator,
    patch_m: float = PATCH_M,
    scales: tuple[float, float] = SCALES,
    mirror: bool = True,
    sources: int = 0,
) -> NDArray[np.float32]:
    """A ``shape`` field quilted from ``photo`` shown at ``texels_per_pixel`` (before the
    random scale in ``scales``), in square patches of ``patch_m`` overlapping by a quarter,
    with about the photo's (unit) variance everywhere.

    Each patch is cut at a random place of the photo, or (``sources > 0``) at one of that many
    places drawn once (stamps: every one recurs in many places), turned by a random angle and
    (``mirror``) mirrored half of the time.
    """
    rows, cols = shape
    size = max(8, round(patch_m / texel_m))
    step = 3 * size // 4
    window = np.outer(np.hanning(size + 2)[1:-1], np.hanning(size + 2)[1:-1]).astype(np.float32)
    total = np.zeros(shape, np.float32)
    energy = np.full(shape, 1e-12, np.float32)
    height, width = photo.shape
    stamps = [(rng.uniform(0, width), rng.uniform(0, height)) for _ in range(sources)]
    for r0 in range(-size // 4, rows, step):
        for c0 in range(-size // 4, cols, step):
            angle = rng.uniform(0, 2 * math.pi)
            scale = texels_per_pixel * rng.uniform(*scales)
            flip = -1.0 if mirror and rng.random() >= 0.5 else 1.0
            if stamps:
                source = stamps[int(rng.integers(len(stamps)))]
            else:
                source = (rng.uniform(0, width), rng.uniform(0, height))
            c, s = math.cos(angle) / scale, math.sin(angle) / scale
            # photo point of patch pixel (i, j): rotate and scale about the patch centre
            photo_from_patch = np.array([[c * flip, -s, 0.0], [s * flip, c, 0.0]], np.float64)
            centre = (size - 1) / 2
            photo_from_patch[:, 2] = np.array(source) - photo_from_patch[:, :2] @ [centre, centre]
            patch = cv2.warpAffine(
                photo,
                photo_from_patch,
                (size, size),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REFLECT_101,
            )
            rs, cs = (
                slice(max(r0, 0), min(r0 + size, rows)),
                slice(max(c0, 0), min(c0 + size, cols)),
            )
            local = (slice(rs.start - r0, rs.stop - r0), slice(cs.start - c0, cs.stop - c0))
            total[rs, cs] += np.asarray(patch, np.float32)[local] * window[local]
            energy[rs, cs] += window[local] ** 2
    # Dividing by the root of the summed squared weights (not their sum) keeps the variance
    # where patches overlap, so the seams leave no trace in the statistics.
    total /= np.sqrt(energy)
    return total
