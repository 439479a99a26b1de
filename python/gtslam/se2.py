"""Planar poses, in one home.

A pose is ``(x, y, theta)`` [m, m, rad] as a float64 array, or a ``gtsam.Pose2`` where the
graph needs one. Names say which frame maps to which: ``world_from_robot`` takes points in
the robot frame to the world, ``a_from_b`` is the pose of frame b in frame a (GTSAM's
``pose_a.between(pose_b)``), and ``compose(a_from_b, b_from_c)`` is ``a_from_c``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "as_array",
    "between",
    "compose",
    "inverse",
    "pose2",
    "to_matrix4",
    "transform_points",
    "transform_polygons",
    "wrap_angle",
]


def pose2(pose: ArrayLike | gtsam.Pose2) -> gtsam.Pose2:
    """A ``gtsam.Pose2`` from ``(x, y, theta)`` [m, m, rad] or a Pose2 (finite values).

    Raises ``ValueError`` unless the pose is three finite numbers.
    """
    import gtsam  # only the graph needs GTSAM: the array helpers stay light to import

    if isinstance(pose, gtsam.Pose2):
        values = np.array([pose.x(), pose.y(), pose.theta()])
    else:
        values = np.asarray(pose, dtype=np.float64)
    if values.shape != (3,) or not np.isfinite(values).all():
        raise ValueError(f"a pose must be three finite numbers (x, y, theta), got {pose!r}")
    return gtsam.Pose2(float(values[0]), float(values[1]), float(values[2]))


def as_array(pose: gtsam.Pose2) -> NDArray[np.float64]:
    """The ``(3,)`` array ``(x, y, theta)`` of a ``gtsam.Pose2``."""
    return np.array([pose.x(), pose.y(), pose.theta()], dtype=np.float64)


def wrap_angle(theta_rad: float) -> float:
    """``theta_rad`` wrapped to (-pi, pi]."""
    return math.atan2(math.sin(theta_rad), math.cos(theta_rad))


def compose(a_from_b: ArrayLike, b_from_c: ArrayLike) -> NDArray[np.float64]:
    """``a_from_c``: the pose of frame c in frame a, theta wrapped to (-pi, pi]."""
    b_c = np.asarray(b_from_c, dtype=np.float64)
    x, y = transform_points(a_from_b, b_c[None, :2])[0]
    return np.array([x, y, wrap_angle(float(np.asarray(a_from_b)[2] + b_c[2]))])


def between(world_from_a: ArrayLike, world_from_b: ArrayLike) -> NDArray[np.float64]:
    """``a_from_b``: the pose of frame b in frame a (``a⁻¹ ∘ b``), theta wrapped to (-pi, pi]."""
    a, b = np.asarray(world_from_a, np.float64), np.asarray(world_from_b, np.float64)
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    dtheta = wrap_angle(b[2] - a[2])
    return np.array([c * dx + s * dy, -s * dx + c * dy, dtheta])


def inverse(a_from_b: ArrayLike) -> NDArray[np.float64]:
    """``b_from_a``: the pose of frame a in frame b, theta wrapped to (-pi, pi]."""
    return between(a_from_b, np.zeros(3))


def transform_points(a_from_b: ArrayLike, points_in_b: ArrayLike) -> NDArray[np.float64]:
    """``(N, 2)`` points of frame b (e.g. a robot-frame footprint) expressed in frame a."""
    x, y, theta = np.asarray(a_from_b, dtype=np.float64)
    c, s = math.cos(theta), math.sin(theta)
    points = np.asarray(points_in_b, dtype=np.float64)
    return np.asarray(points @ np.array([[c, s], [-s, c]]) + [x, y], dtype=np.float64)


def transform_polygons(
    polygon_in_robot: ArrayLike, world_from_robot: ArrayLike
) -> NDArray[np.float64]:
    """``(N, M, 2)`` world polygons of one robot-frame ``(M, 2)`` polygon at each of ``(N, 3)``
    robot poses (vectorised :func:`transform_points`)."""
    polygon = np.asarray(polygon_in_robot, dtype=np.float64)
    poses = np.asarray(world_from_robot, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = c[:, None] * polygon[None, :, 0] - s[:, None] * polygon[None, :, 1] + poses[:, :1]
    y = s[:, None] * polygon[None, :, 0] + c[:, None] * polygon[None, :, 1] + poses[:, 1:2]
    return np.stack([x, y], axis=-1)


def to_matrix4(a_from_b: ArrayLike) -> NDArray[np.float64]:
    """The 4x4 homogeneous SE(3) matrix of a planar pose (rotation about z, z = 0)."""
    x, y, theta = np.asarray(a_from_b, dtype=np.float64)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
