"""A large, non-repeating floor texture that knows where it lies in the world.

The procedural carpet is a sum of octaves of Gaussian-filtered white noise from the floor's
scale down to single texels, so it is unique at every scale ORB sees: coarse dye-lot shading,
mottling, tufts of pile and texel-level grain. Tufts take their colour from a few yarns (a
tweed), which gives the colour statistics of a real carpet. Alternatively the structure comes
from a quilted texture photo, with the same unique grain and shading on top. Everything is
vectorised NumPy and OpenCV on seeded noise.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.synthetic.aliased import make_aliased_floor
from gtslam.synthetic.quilt import PHOTOS, load_photo, quilt
from gtslam.synthetic.surface import RELIEF_SCALE, Floor, smooth_noise

#: Yarn colours of the tweed (BGR): charcoal, mid grey and warm light grey in equal shares, and
#: beige flecks on the texels where a fourth field exceeds :data:`FLECK_THRESHOLD` (about 4 %).
YARNS_BGR = np.array([[74, 70, 68], [100, 100, 98], [118, 122, 126], [150, 176, 196]], np.float32)
FLECK_THRESHOLD = 1.75
#: Fleck size: standard deviation of their noise filter [m].
FLECK_M = 0.0008

#: Floor styles of :func:`make_floor`: the procedural carpet, a quilted photo, or the aliased
#: floor of quilted stone stamps and printed tiles (:mod:`gtslam.synthetic.aliased`).
FLOOR_STYLES = ("carpet", *PHOTOS, "aliased")
#: Quilted photos: the floor size of one photo pixel [m], the log-brightness contrast of the
#: photo and the floor's base colour (BGR, a grey-brown stone).
PHOTO_PIXEL_M, PHOTO_GAIN = 0.0012, 0.3
PHOTO_BGR = np.array([[96, 104, 112]], np.float32)
#: Tufts of pile: standard deviation of their noise filter [m], sharpness of their sides and
#: log-brightness contrast.
TUFT_M, TUFT_SHARPNESS, TUFT_GAIN = 0.0011, 1.6, 0.34
#: Further fine octaves of the relief: (standard deviation of the Gaussian filter [m],
#: log-brightness amplitude): texel-level grain and fibre clumps.
RELIEF_OCTAVES_M = ((0.0004, 0.10), (0.0025, 0.12))
#: Shading octaves from mottling to dye-lot and soiling variation over metres.
SHADING_OCTAVES_M = ((0.005, 0.10), (0.02, 0.07), (0.08, 0.05), (0.35, 0.06))
#: Yarn colour regions: standard deviation of their noise filter [m].
YARN_M = 0.0016
#: Per-channel amplitude of the slow colour drift over the floor.
TINT_M, TINT_GAIN = 0.25, 0.035


def floor_bounds(
    width_m: float, height_m: float, texel_m: float
) -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of the floor :func:`make_floor` makes [m, world]."""
    rows, cols = _shape(width_m, height_m, texel_m)
    return -cols * texel_m / 2, -rows * texel_m / 2, cols * texel_m / 2, rows * texel_m / 2


def make_floor(
    width_m: float,
    height_m: float,
    texel_m: float,
    rng: np.random.Generator,
    style: str = "carpet",
) -> Floor:
    """Generate a floor of about ``width_m`` x ``height_m`` metres in ``style``.

    ``"carpet"`` (the default) is the procedural tweed carpet. ``"gravel"`` and ``"grass"``
    quilt scikit-image's CC0 photo of that name (:func:`~gtslam.synthetic.quilt.quilt`; it repeats,
    which is the point: a hard case for place recognition) and add the carpet's unique
    texel-level grain and shading on top. ``"aliased"`` repeats on purpose, without that unique
    detail (:func:`~gtslam.synthetic.aliased.make_aliased_floor`). The size is rounded to whole
    texels and the floor is centred on the world origin (:func:`floor_bounds`). Deterministic
    for the state of ``rng``.
    """
    if style not in FLOOR_STYLES:
        raise ValueError(f"unknown floor style {style!r}; choose one of {', '.join(FLOOR_STYLES)}")
    shape = _shape(width_m, height_m, texel_m)
    x_min, y_min, _, _ = floor_bounds(width_m, height_m, texel_m)
    if style == "aliased":
        return make_aliased_floor(shape, texel_m, (x_min, y_min), rng)

    def octave(sigma_m: float) -> NDArray[np.float32]:
        return smooth_noise(rng, shape, max(sigma_m / texel_m, 0.35))

    if style == "carpet":
        # The pile's relief: tufts with crisp sides (a soft sign of their noise).
        relief = octave(TUFT_M)
        cv2.multiply(relief, TUFT_SHARPNESS, dst=relief)
        norm = cv2.sqrt(cv2.add(cv2.multiply(relief, relief), 1.0))
        cv2.divide(relief, norm, dst=relief, scale=TUFT_GAIN)
        del norm
        palette = YARNS_BGR
    else:
        relief = quilt(load_photo(style), shape, PHOTO_PIXEL_M / texel_m, texel_m, rng)
        cv2.multiply(relief, PHOTO_GAIN, dst=relief)
        palette = PHOTO_BGR
    # Unique fibre clumps and grain on top; the relief is what tape laid on the floor shows.
    for sigma_m, amplitude in RELIEF_OCTAVES_M:
        cv2.scaleAdd(octave(sigma_m), amplitude, relief, dst=relief)
    relief_i8 = cv2.multiply(relief, RELIEF_SCALE, dtype=cv2.CV_8S)

    # Brightness gain: the relief plus shading from millimetres to metres.
    gain = relief
    for sigma_m, amplitude in SHADING_OCTAVES_M:
        cv2.scaleAdd(octave(sigma_m), amplitude, gain, dst=gain)
    np.exp(gain, out=gain)

    colours = _yarn_classes(octave) if style == "carpet" else np.zeros(shape, np.uint8)
    texels = np.empty((*shape, 3), np.uint8)
    for channel in range(3):
        tint = octave(TINT_M)
        cv2.multiply(tint, TINT_GAIN, dst=tint)
        cv2.add(tint, 1.0, dst=tint)
        cv2.multiply(tint, gain, dst=tint)
        lut = _lut(palette[:, channel])
        colour = cv2.multiply(cv2.LUT(colours, lut), tint, dtype=cv2.CV_32F)
        del tint
        texels[..., channel] = cv2.convertScaleAbs(colour)
        del colour
    return Floor(
        texels=texels,
        relief=np.asarray(relief_i8, np.int8),
        gloss=np.zeros(shape, np.uint8),
        texel_m=texel_m,
        origin_m=(x_min, y_min),
    )


def _shape(width_m: float, height_m: float, texel_m: float) -> tuple[int, int]:
    """``(rows, cols)`` of a floor of ``width_m`` x ``height_m`` in texels of ``texel_m``."""
    if texel_m <= 0 or min(round(height_m / texel_m), round(width_m / texel_m)) < 1:
        raise ValueError(
            f"floor size and texel must be positive, got {width_m} x {height_m} m, {texel_m} m"
        )
    return round(height_m / texel_m), round(width_m / texel_m)


def _lut(values: NDArray[np.float32]) -> NDArray[np.uint8]:
    """A 256-entry lookup table mapping index i to ``values[i]`` (0 beyond)."""
    table = np.zeros(256, np.uint8)
    table[: len(values)] = np.clip(np.round(values), 0, 255)
    return table


def _yarn_classes(octave: Callable[[float], NDArray[np.float32]]) -> NDArray[np.uint8]:
    """Pick a yarn per texel: the largest of three tuft-scale fields, or a rare fleck."""
    best = octave(YARN_M)
    classes = np.zeros(best.shape, np.uint8)
    for index in (1, 2):
        field = octave(YARN_M)
        np.copyto(classes, np.uint8(index), where=field > best)
        np.maximum(best, field, out=best)
        del field
    classes[octave(FLECK_M) > FLECK_THRESHOLD] = 3
    return classes
