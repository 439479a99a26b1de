"""A large, non-repeating floor texture that knows where it lies in the world.

The procedural carpet is a sum of octaves of Gaussian-filtered white noise from the floor's
scale down to single texels, so it is unique at every scale ORB sees: coarse dye-lot shading,
mottling, tufts of pile and texel-level grain. Tufts take their colour from a few yarns (a
tweed), which gives the colour statistics of a real carpet. Alternatively the structure comes
from a quilted texture photo, with the same unique grain and shading on top. Everything is
vectorised NumPy and OpenCV on seeded noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.synthetic.quilt import PHOTOS, load_photo, quilt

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
#: int8 units per unit of log-brightness in :attr:`Floor.relief`.
RELIEF_SCALE = 180.0
#: Shading octaves from mottling to dye-lot and soiling variation over metres.
SHADING_OCTAVES_M = ((0.005, 0.10), (0.02, 0.07), (0.08, 0.05), (0.35, 0.06))
#: Yarn colour regions: standard deviation of their noise filter [m].
YARN_M = 0.0016
#: Per-channel amplitude of the slow colour drift over the floor.
TINT_M, TINT_GAIN = 0.25, 0.035


@dataclass(frozen=True, eq=False)
class Floor:
    """A floor texture lying in the world plane z = 0.

    ``texels`` is ``(rows, cols, 3)`` BGR uint8. Texel ``(r, c)`` covers world x in
    ``[x0 + c·texel_m, x0 + (c + 1)·texel_m)`` and y in ``[y0 + r·texel_m, y0 + (r + 1)·texel_m)``
    with ``(x0, y0) = origin_m``, so rows grow with world y (an image viewer shows the floor
    mirrored top to bottom). ``relief`` is the ``(rows, cols)`` int8 fine-scale height of the
    pile, which tape laid on the floor follows, and ``gloss`` the ``(rows, cols)`` uint8
    specular reflectance (0 matte carpet, 255 a mirror). ``texels`` and ``gloss`` are writable:
    floor changes are painted into them in place.
    """

    texels: NDArray[np.uint8]
    relief: NDArray[np.int8]
    gloss: NDArray[np.uint8]
    texel_m: float
    origin_m: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` in texels."""
        rows, cols = self.relief.shape
        return rows, cols

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the floor in the world [m]."""
        rows, cols = self.shape
        x0, y0 = self.origin_m
        return x0, y0, x0 + cols * self.texel_m, y0 + rows * self.texel_m

    def world_from_texel(self) -> NDArray[np.float64]:
        """3x3 matrix taking texel-centre coordinates ``(c, r, 1)`` to world ``(x, y, 1)`` [m]."""
        s = self.texel_m
        x0, y0 = self.origin_m
        return np.array([[s, 0.0, x0 + 0.5 * s], [0.0, s, y0 + 0.5 * s], [0.0, 0.0, 1.0]])

    def texel_from_world(self) -> NDArray[np.float64]:
        """3x3 matrix taking world ``(x, y, 1)`` [m] to texel coordinates ``(c, r, 1)``."""
        s = self.texel_m
        x0, y0 = self.origin_m
        return np.array([[1 / s, 0.0, -x0 / s - 0.5], [0.0, 1 / s, -y0 / s - 0.5], [0.0, 0.0, 1.0]])


def smooth_noise(
    rng: np.random.Generator, shape: tuple[int, int], sigma_texels: float
) -> NDArray[np.float32]:
    """White noise filtered by a Gaussian of ``sigma_texels``, with zero mean and unit variance.

    Wide filters run on a coarse grid (spacing about sigma / 1.5) that is then upsampled
    bicubically, so an octave costs about one full-size resize. Full-resolution octaves start
    from uniform bytes, which the filter turns nearly Gaussian at a fraction of the cost.
    """
    rows, cols = shape
    step = max(1, int(sigma_texels / 1.5))
    grid_shape = (rows // step + 2, cols // step + 2)
    sigma = sigma_texels / step
    kernel = cv2.getGaussianKernel(2 * math.ceil(4 * sigma) + 1, sigma, cv2.CV_32F)
    white: NDArray[np.uint8] | NDArray[np.float32]
    if step == 1:
        white = rng.integers(0, 256, grid_shape, dtype=np.uint8)
    else:
        white = rng.standard_normal(grid_shape, dtype=np.float32)
    grid = cv2.sepFilter2D(white, cv2.CV_32F, kernel, kernel, borderType=cv2.BORDER_REFLECT)
    del white
    sample = grid[:: max(1, grid_shape[0] // 256), :: max(1, grid_shape[1] // 256)]
    mean, std = float(sample.mean()), max(float(sample.std()), 1e-12)
    if step == 1:
        field = np.asarray(grid, np.float32)[:rows, :cols]
    else:
        field = np.asarray(
            cv2.resize(grid, (cols, rows), interpolation=cv2.INTER_CUBIC), np.float32
        )
    field -= np.float32(mean)
    field *= np.float32(1.0 / std)
    return field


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
        from gtslam.synthetic.aliased import make_aliased_floor  # it builds on this module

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
