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
    "covariance_problem",
    "inverse",
    "pose2",
    "positive_definite",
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
        x, y, theta = pose.x(), pose.y(), pose.theta()
    else:
        values = np.asarray(pose, dtype=np.float64)
        if values.shape != (3,):
            raise ValueError(f"a pose must be three finite numbers (x, y, theta), got {pose!r}")
        x, y, theta = values.tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
        raise ValueError(f"a pose must be three finite numbers (x, y, theta), got {pose!r}")
    return gtsam.Pose2(x, y, theta)


def covariance_problem(cov: ArrayLike) -> str | None:
    """What keeps ``cov`` from being a covariance of a planar pose, or ``None``: it must be a
    finite 3x3 matrix, symmetric (to 1e-9 relative) and positive definite (every pivot of its
    Cholesky factorisation positive). Plain floats, not LAPACK: checking a fit costs about
    3 us instead of 40 (a noise model 11 us instead of 48)."""
    matrix = np.asarray(cov, dtype=np.float64)
    if matrix.shape != (3, 3):
        return f"a covariance must be a finite 3x3 matrix, got shape {matrix.shape}"
    (a, b, d), (b2, c, e), (d2, e2, f) = matrix.tolist()
    if not all(map(math.isfinite, (a, b, d, b2, c, e, d2, e2, f))):
        return "a covariance must be a finite 3x3 matrix, got non-finite entries"
    pairs = ((b, b2), (d, d2), (e, e2))
    if any(abs(u - v) > 1e-15 + 1e-9 * max(abs(u), abs(v)) for u, v in pairs):
        return "a covariance must be symmetric"
    # The pivots of the lower triangle's LDL^T: a, c - b^2/a, f - d^2/a - (e - d b/a)^2/p1.
    p1 = c - b2 * b2 / a if a > 0.0 else -1.0
    g = e2 - d2 * b2 / a if p1 > 0.0 else 0.0
    if not (p1 > 0.0 and f - d2 * d2 / a - g * g / p1 > 0.0):
        return "a covariance must be positive definite"
    return None


def positive_definite(cov: ArrayLike) -> bool:
    """Whether ``cov`` is a covariance of a planar pose (:func:`covariance_problem`)."""
    return covariance_problem(cov) is None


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
