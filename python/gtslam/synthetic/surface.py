"""The floor surface every synthetic floor style builds: :class:`Floor` (texels, relief and
gloss lying in the world plane) and the seeded smooth noise the styles are made of."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["RELIEF_SCALE", "Floor", "smooth_noise"]

#: int8 units per unit of log-brightness in :attr:`Floor.relief`.
RELIEF_SCALE = 180.0


def world_from_texel(texel_m: float, origin_m: tuple[float, float]) -> NDArray[np.float64]:
    """3x3 matrix taking the centres ``(c, r, 1)`` of texels of side ``texel_m`` laid from
    ``origin_m`` (rows growing with world y) to world ``(x, y, 1)`` [m]."""
    s = texel_m
    x0, y0 = origin_m
    return np.array([[s, 0.0, x0 + 0.5 * s], [0.0, s, y0 + 0.5 * s], [0.0, 0.0, 1.0]])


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
        return world_from_texel(self.texel_m, self.origin_m)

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
