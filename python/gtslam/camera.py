"""The downward-facing camera: intrinsics ``K``, lens distortion, mounting ``T_RC`` and image
size."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam._arrays import as_float64
from gtslam.geometry import footprint, ground_points, signed_area
from gtslam.lens import Distortion
from gtslam.se2 import to_matrix4

#: Rotation taking optical-frame vectors (x right, y down, z along the axis) to the camera body
#: frame (x along the optical axis, y left, z up); docs/method.md §1.3.
R_CO = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

#: Points sampled along each image edge for the floor outline of a distorted image (its edges
#: are curves on the floor).
OUTLINE_SAMPLES_PER_EDGE = 16


@dataclass(frozen=True, slots=True, eq=False)
class Camera:
    """A calibrated camera looking at the floor.

    ``K`` is the 3x3 intrinsic matrix in pixels; ``T_RC`` the 4x4 pose of the camera body frame
    (x along the optical axis, y left, z up) in the robot frame, whose origin lies on the floor;
    ``width`` and ``height`` the image size in pixels; ``distortion`` the lens's
    (:class:`~gtslam.lens.Distortion`, ``None``: a rectified pinhole image). Keypoints are
    undistorted before they are projected to the floor. Arrays are copied and made read-only.
    A distortion that cannot be inverted somewhere on the image border is refused.
    """

    K: NDArray[np.float64]
    T_RC: NDArray[np.float64]
    width: int
    height: int
    distortion: Distortion | None = None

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
        if self.distortion is not None:
            if not isinstance(self.distortion, Distortion):
                raise TypeError(
                    f"distortion must be a gtslam.Distortion or None, got {self.distortion!r}"
                )
            if K[0, 1] != 0.0:
                raise ValueError(
                    f"a camera with lens distortion must have no skew (K[0, 1] = {K[0, 1]:g}): "
                    "OpenCV's distortion models have none"
                )
            try:
                self.undistort(image_border(self.width, self.height, OUTLINE_SAMPLES_PER_EDGE))
            except ValueError as error:
                raise ValueError(
                    f"the lens distortion {self.distortion} cannot be inverted across the "
                    f"{self.width}x{self.height} image: {error}"
                ) from error

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            self.width == other.width
            and self.height == other.height
            and bool(np.array_equal(self.K, other.K))
            and bool(np.array_equal(self.T_RC, other.T_RC))
            and self.distortion == other.distortion
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def height_m(self) -> float:
        """Height of the camera above the floor in metres (``T_RC[2, 3]``)."""
        return float(self.T_RC[2, 3])

    def undistort(self, pixels_px: ArrayLike) -> NDArray[np.float64]:
        """The ideal pinhole pixels (same ``K``) of ``(N, 2)`` observed pixels; the pixels
        themselves (as float64) without distortion."""
        if self.distortion is None:
            return as_float64(pixels_px, "pixels")
        return self.distortion.undistort(pixels_px, self.K)

    def ground_points(
        self, pixels_px: ArrayLike, mode: Literal["exact", "paper"] = "exact"
    ) -> NDArray[np.float64]:
        """Project ``(N, 2)`` observed pixel coordinates to floor points in the robot frame [m]
        (undistorted first)."""
        return ground_points(self.undistort(pixels_px), self.K, self.T_RC, mode)

    def pixel_from_floor(self) -> NDArray[np.float64]:
        """The 3x3 homography taking floor points ``(x, y, 1)`` of the robot frame (the plane
        z = 0) [m] to pixels ``(u, v, 1)`` of the ideal image: the exact inverse of
        :meth:`ground_points` without distortion (with it, :meth:`Distortion.distort
        <gtslam.lens.Distortion.distort>` takes ideal pixels to observed ones)."""
        return self.pixel_from_plane()

    def pixel_from_plane(
        self, world_from_robot: ArrayLike = (0.0, 0.0, 0.0), plane_z_m: float = 0.0
    ) -> NDArray[np.float64]:
        """The 3x3 homography taking points ``(X, Y, 1)`` of the horizontal plane
        z = ``plane_z_m`` [m, world] to ideal pixels ``(u, v, 1)``, the robot at the planar pose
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
        """The image's field of view on the floor as a convex ``(M, 2)`` CCW polygon, robot
        frame [m]: the four projected corners of a rectified image (``M = 4``), else the convex
        hull of :meth:`outline` (a distorted image's edges are curves on the floor; the hull
        over-estimates its area by :meth:`footprint_excess`). It starts at the vertex nearest
        the floor point of pixel ``(0, 0)``."""
        if self.distortion is None:
            return footprint(self.K, self.T_RC, self.width, self.height, mode)
        outline = self.outline(mode)
        hull = convex_hull(outline)
        start = int(np.argmin(np.linalg.norm(hull - outline[0], axis=1)))
        return np.roll(hull, -start, axis=0)

    def outline(self, mode: Literal["exact", "paper"] = "exact") -> NDArray[np.float64]:
        """The exact floor outline of the image, a simple CCW polygon [m, robot frame]: the
        image border (corners ``(0, 0), (W, 0), (W, H), (0, H)`` as the authors' overlap method
        uses them) sampled at :data:`OUTLINE_SAMPLES_PER_EDGE` points per edge, undistorted and
        projected; the four corners alone without distortion. It may be non-convex: compare
        outlines with :func:`gtslam.geometry.simple_overlap_area`."""
        if self.distortion is None:
            return self.footprint(mode)
        border = image_border(self.width, self.height, OUTLINE_SAMPLES_PER_EDGE)
        floor = self.ground_points(border, mode)
        return floor if signed_area(floor) > 0 else np.vstack([floor[:1], floor[:0:-1]])

    def footprint_excess(self, mode: Literal["exact", "paper"] = "exact") -> float:
        """How much :meth:`footprint`'s area exceeds :meth:`outline`'s, as a fraction (0 for a
        rectified image)."""
        return signed_area(self.footprint(mode)) / signed_area(self.outline(mode)) - 1.0


def image_border(width: int, height: int, per_edge: int) -> NDArray[np.float64]:
    """``4 * per_edge`` points along the border of a ``width`` x ``height`` image, from corner
    ``(0, 0)`` through ``(W, 0)``, ``(W, H)`` and ``(0, H)``, evenly spaced on each edge."""
    steps = np.arange(per_edge) / per_edge
    corners = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    return np.vstack(
        [
            a + steps[:, None] * (b - a)
            for a, b in zip(corners, np.roll(corners, -1, 0), strict=True)
        ]
    )


def convex_hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The convex hull of ``(N, 2)`` points, counter-clockwise, without collinear vertices
    (Andrew's monotone chain)."""
    ordered = sorted({(float(x), float(y)) for x, y in points})

    def chain(sequence: list[tuple[float, float]]) -> list[tuple[float, float]]:
        kept: list[tuple[float, float]] = []
        for p in sequence:
            while len(kept) >= 2:
                (ax, ay), (bx, by) = kept[-2], kept[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                kept.pop()
            kept.append(p)
        return kept[:-1]

    return np.array(chain(ordered) + chain(ordered[::-1]), np.float64)
