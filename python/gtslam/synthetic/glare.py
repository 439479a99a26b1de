"""Glare: ceiling lights mirrored by glossy tape.

Seen in a horizontal mirror, the ceiling (height L) looks like a plane at z = -L, so the light
a glossy floor point reflects into a pixel is the radiance of that mirrored ceiling along the
pixel's ray, again a plane-to-image homography. The reflections move across the floor as the
robot moves (unlike the texture), which gives the false matches that real glossy tape gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera


@dataclass(frozen=True, slots=True)
class Ceiling:
    """A grid of rectangular light panels on a ceiling ``height_m`` above the floor.

    Panels of ``panel_m`` (x, y) repeat every ``spacing_m``, shifted by ``offset_m``;
    ``softness_m`` blurs their reflections (the roughness of the tape).
    """

    height_m: float = 2.7
    panel_m: tuple[float, float] = (0.6, 1.2)
    spacing_m: tuple[float, float] = (2.4, 2.1)
    offset_m: tuple[float, float] = (0.35, -0.5)
    softness_m: float = 0.012


class CeilingMap:
    """The ceiling's radiance (0 dark, 1 a panel) rasterised over the region the camera can
    see mirrored from anywhere above ``floor_bounds_m``."""

    #: Raster resolution of the ceiling [m per pixel].
    RESOLUTION_M = 0.01

    def __init__(
        self, ceiling: Ceiling, camera: Camera, floor_bounds_m: tuple[float, float, float, float]
    ) -> None:
        self.ceiling = ceiling
        # The mirrored ceiling is seen (H + L) / H times farther out than the floor.
        reach = float(np.linalg.norm(camera.footprint(), axis=1).max())
        margin = reach * (camera.height_m + ceiling.height_m) / camera.height_m + 0.5
        x_min, y_min, x_max, y_max = floor_bounds_m
        self.origin_m = (x_min - margin, y_min - margin)
        r = self.RESOLUTION_M
        cols = math.ceil((x_max - x_min + 2 * margin) / r)
        rows = math.ceil((y_max - y_min + 2 * margin) / r)
        x = self.origin_m[0] + (np.arange(cols, dtype=np.float64) + 0.5) * r
        y = self.origin_m[1] + (np.arange(rows, dtype=np.float64) + 0.5) * r
        in_x = _in_panels(x, ceiling.panel_m[0], ceiling.spacing_m[0], ceiling.offset_m[0])
        in_y = _in_panels(y, ceiling.panel_m[1], ceiling.spacing_m[1], ceiling.offset_m[1])
        radiance = (in_y[:, None] & in_x[None, :]).astype(np.float32)
        self.radiance = np.asarray(
            cv2.GaussianBlur(radiance, (0, 0), ceiling.softness_m / r), np.float32
        )

    def map_from_world(self) -> NDArray[np.float64]:
        """3x3 matrix taking world ``(x, y, 1)`` [m] to raster coordinates ``(col, row, 1)``."""
        r = self.RESOLUTION_M
        x0, y0 = self.origin_m
        return np.array([[1 / r, 0.0, -x0 / r - 0.5], [0.0, 1 / r, -y0 / r - 0.5], [0, 0, 1.0]])


def _in_panels(
    coordinate: NDArray[np.float64], size: float, spacing: float, offset: float
) -> NDArray[np.bool_]:
    """Whether each coordinate lies on a panel of ``size`` repeating every ``spacing``."""
    return np.mod(coordinate - offset, spacing) < size
