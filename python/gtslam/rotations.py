"""Elementary rotations about the x, y and z axes (3x3, angles in radians)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["rot_x", "rot_y", "rot_z"]


def rot_x(angle: float) -> NDArray[np.float64]:
    """Rotation by ``angle`` about the x axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> NDArray[np.float64]:
    """Rotation by ``angle`` about the y axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> NDArray[np.float64]:
    """Rotation by ``angle`` about the z axis."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
