"""The downward-facing camera: intrinsics ``K``, mounting ``T_RC`` and image size."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam._arrays import as_float64
from gtslam.geometry import footprint, ground_points
from gtslam.se2 import to_matrix4

#: Rotation taking optical-frame vectors (x right, y down, z along the axis) to the camera body
#: frame (x along the optical axis, y left, z up); docs/method.md §1.3.
R_CO = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True, slots=True, eq=False)
class Camera:
    """A calibrated camera looking at the floor.

    ``K`` is the 3x3 intrinsic matrix in pixels; ``T_RC`` the 4x4 pose of the camera body frame
    (x along the optical axis, y left, z up) in the robot frame, whose origin lies on the floor;
    ``width`` and ``height`` the image size in pixels. Arrays are copied and made read-only.
    """

    K: NDArray[np.float64]
    T_RC: NDArray[np.float64]
    width: int
    height: int

    def __post_init__(self) -> None:
        K = as_float64(self.K, "K").copy()
        T_RC = as_float64(self.T_RC, "T_RC").copy()
        if K.shape != (3, 3) or T_RC.shape != (4, 4):
            raise ValueError(f"K must be 3x3 and T_RC 4x4, got shapes {K.shape} and {T_RC.shape}")
        if not (np.isfinite(K).all() and np.isfinite(T_RC).all()):
            raise ValueError("K and T_RC must be finite")
        if int(self.width) != self.width or int(self.height) != self.height:
            raise ValueError(f"image size must be integral, got {self.width}x{self.height}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        K.setflags(write=False)
        T_RC.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "T_RC", T_RC)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            self.width == other.width
            and self.height == other.height
            and bool(np.array_equal(self.K, other.K))
            and bool(np.array_equal(self.T_RC, other.T_RC))
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def height_m(self) -> float:
        """Height of the camera above the floor in metres (``T_RC[2, 3]``)."""
        return float(self.T_RC[2, 3])

    def ground_points(
        self, pixels_px: NDArray[np.float64], mode: Literal["exact", "paper"] = "exact"
    ) -> NDArray[np.float64]:
        """Project ``(N, 2)`` pixel coordinates to floor points in the robot frame [m]."""
        return ground_points(pixels_px, self.K, self.T_RC, mode)

    def pixel_from_floor(self) -> NDArray[np.float64]:
        """The 3x3 homography taking floor points ``(x, y, 1)`` of the robot frame (the plane
        z = 0) [m] to pixels ``(u, v, 1)``: the exact inverse of :meth:`ground_points`."""
        return self.pixel_from_plane()

    def pixel_from_plane(
        self, world_from_robot: ArrayLike = (0.0, 0.0, 0.0), plane_z_m: float = 0.0
    ) -> NDArray[np.float64]:
        """The 3x3 homography taking points ``(X, Y, 1)`` of the horizontal plane
        z = ``plane_z_m`` [m, world] to pixels ``(u, v, 1)``, the robot at the planar pose
        ``world_from_robot`` (x, y, theta). Pixel coordinates follow OpenCV: integer values are
        pixel centres."""
        world_from_camera = to_matrix4(world_from_robot) @ self.T_RC
        rotation = world_from_camera[:3, :3] @ R_CO  # optical frame in the world
        optical_from_world = np.hstack([rotation.T, -rotation.T @ world_from_camera[:3, 3:]])
        projection = self.K @ optical_from_world
        return np.column_stack(
            [projection[:, 0], projection[:, 1], projection[:, 2] * plane_z_m + projection[:, 3]]
        )

    def footprint(self, mode: Literal["exact", "paper"] = "exact") -> NDArray[np.float64]:
        """The image's field of view on the floor: a ``(4, 2)`` CCW polygon, robot frame [m]."""
        return footprint(self.K, self.T_RC, self.width, self.height, mode)
