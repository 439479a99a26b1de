"""Elementary rotations about the x, y and z axes (3x3, angles in radians), and unit
quaternions as rotation matrices and planar headings."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["matrix_quaternion", "quaternion_matrix", "quaternion_yaw", "rot_x", "rot_y", "rot_z"]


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


def quaternion_matrix(w: float, x: float, y: float, z: float) -> NDArray[np.float64]:
    """The rotation of the quaternion ``w + xi + yj + zk`` (normalised first)."""
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0.0 or not math.isfinite(norm):
        raise ValueError(f"not a rotation quaternion: ({w}, {x}, {y}, {z})")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_yaw(w: float, x: float, y: float, z: float) -> float:
    """The heading [rad] of the quaternion's rotation: the angle of its x axis in the xy plane
    (the quaternion need not be normalised)."""
    return math.atan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)


def matrix_quaternion(R: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """The unit quaternion ``(w, x, y, z)`` of the rotation ``R`` (Shepperd's method; the
    inverse of :func:`quaternion_matrix` up to sign)."""
    trace = float(np.trace(R))
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        return (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = [0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    return ((R[k, j] - R[j, k]) / s, q[0], q[1], q[2])
