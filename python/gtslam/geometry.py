"""Floor geometry: pixels on the floor, the camera's footprint, and footprint overlap.

Frames (docs/method.md §1.3): the robot frame has its origin on the floor, x forward, y left and
z up. ``K`` is the 3x3 pinhole intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in
pixels. ``T_RC`` is the 4x4 pose of the camera in the robot frame (it maps camera points to
robot points, metres), with the camera frame the dataset's *body* frame: x along the optical
axis, y left, z up. The optical frame (x right, y down, z along the optical axis) relates to it
by ``R_CO = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]``. For the nominal down-looking camera
(``R_RC = Ry(π/2)``) image "up" (-v) is robot +x and image "right" (+u) is robot -y.

The kernels run in Rust (crate ``gtslam_geometry``).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from gtslam import _core
from gtslam._arrays import as_float64

__all__ = [
    "footprint",
    "ground_points",
    "overlap_area",
    "overlap_areas",
    "signed_area",
    "simple_overlap_area",
]

Mode = Literal["exact", "paper"]


def ground_points(pixels: Any, K: Any, T_RC: Any, mode: Mode = "exact") -> NDArray[np.float64]:
    """Project pixels onto the floor plane.

    With ``n = K⁻¹ [u, v, 1]`` the pixel's ray in the optical frame, ``d = R_RC R_CO n`` the
    ray in the robot frame and ``t`` the camera position (``T_RC[:3, 3]``, height ``t_z``):

    - ``mode="exact"`` intersects the ray with the floor: ``p = t + λ d`` with
      ``λ = −t_z / d_z``, which must be positive (the pixel sees the floor in front of the
      camera).
    - ``mode="paper"`` is the authors' approximation (docs/method.md §2): depth along the optical
      axis equals the camera height, ``p = t + t_z d``. It is exact only for a camera looking
      straight down and maps every pixel, even one that sees above the horizon.

    Parameters
    ----------
    pixels
        ``(N, 2)`` float64 pixel coordinates ``(u, v)`` (column, row), finite; ``N`` may be 0.
    K
        ``(3, 3)`` intrinsic matrix: finite, ``fx, fy > 0``, last row ``(0, 0, 1)``.
    T_RC
        ``(4, 4)`` rigid transform, camera body frame to robot frame, metres: finite,
        orthonormal rotation with determinant +1 (within 1e-5), last row ``(0, 0, 0, 1)``,
        camera above the floor (``T_RC[2, 3] > 0``).
    mode
        ``"exact"`` or ``"paper"``.

    Returns
    -------
    ndarray
        ``(N, 2)`` float64 floor points ``(x, y)`` in the robot frame, metres.

    Raises
    ------
    TypeError
        If an argument is not a real-valued array.
    ValueError
        For wrong shapes, non-finite values, an invalid ``K`` or ``T_RC``, an unknown
        ``mode``, or (``"exact"``) a pixel whose ray misses the floor; the message names the
        first offending pixel row.

    Examples
    --------
    >>> import numpy as np
    >>> K = np.array([[50.0, 0, 400], [0, 50, 300], [0, 0, 1]])
    >>> T_RC = np.array([[0.0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0.25], [0, 0, 0, 1]])
    >>> ground_points(np.array([[400.8, 40.8]]), K, T_RC).round(6)
    array([[ 1.296, -0.004]])
    """
    return _core.ground_points(
        as_float64(pixels, "pixels"), as_float64(K, "K"), as_float64(T_RC, "T_RC"), mode
    )


def footprint(
    K: Any, T_RC: Any, width: int, height: int, mode: Mode = "exact"
) -> NDArray[np.float64]:
    """The floor polygon seen by the camera: the image's corners projected to the floor.

    The corners ``(0, 0), (W, 0), (W, H), (0, H)`` (pixel coordinates, as the authors' overlap
    method uses them) are projected with :func:`ground_points`. The polygon starts at the
    corner ``(0, 0)`` and runs counter-clockwise; a down-looking camera mirrors the image, so
    its order is ``(0, 0), (0, H), (W, H), (W, 0)``.

    Parameters
    ----------
    K, T_RC, mode
        As for :func:`ground_points`.
    width, height
        Image size in pixels, positive ints.

    Returns
    -------
    ndarray
        ``(4, 2)`` float64 vertices in the robot frame, metres, counter-clockwise.

    Raises
    ------
    ValueError
        As for :func:`ground_points`, or for a non-positive ``width`` or ``height``.
    """
    return _core.footprint(as_float64(K, "K"), as_float64(T_RC, "T_RC"), width, height, mode)


def overlap_area(poly_a: Any, poly_b: Any) -> float:
    """Area of the intersection of two convex polygons.

    Parameters
    ----------
    poly_a, poly_b
        ``(M, 2)`` float64 vertices in boundary order, either orientation,
        ``3 <= M <= 1024`` (the clipping takes time in proportion to the product of the two
        vertex counts; a footprint has 4), finite, convex. Repeated vertices and collinear
        vertices on an edge are allowed. A degenerate polygon (all vertices on one line,
        within 1e-9 of its size) has zero area.

    Returns
    -------
    float
        The area in the square of the input unit (m² for footprints); 0.0 when the polygons
        are disjoint, only touch at an edge or a vertex, or one is degenerate.

    Raises
    ------
    TypeError
        If a polygon is not a real-valued array.
    ValueError
        For a wrong shape, fewer than 3 or more than 1024 vertices, non-finite coordinates or
        a non-convex polygon (including vertices out of boundary order).
    """
    return _core.overlap_area(as_float64(poly_a, "poly_a"), as_float64(poly_b, "poly_b"))


def overlap_areas(poly: Any, polys: Any) -> NDArray[np.float64]:
    """:func:`overlap_area` of one convex polygon with each of many.

    Polygons whose bounding box misses that of ``poly`` are rejected before clipping, so one
    footprint against a whole map costs little more than reading the array. The batch runs
    in chunks without the GIL, and Ctrl-C interrupts it between chunks.

    Parameters
    ----------
    poly
        ``(M, 2)`` float64 convex polygon, as for :func:`overlap_area`.
    polys
        ``(K, M2, 2)`` float64 array of ``K`` convex polygons of ``M2`` vertices each
        (``K`` may be 0).

    Returns
    -------
    ndarray
        ``(K,)`` float64 overlap areas.

    Raises
    ------
    TypeError, ValueError
        As for :func:`overlap_area`; the message names the first invalid polygon
        (``polys[k]``).
    """
    return _core.overlap_areas(as_float64(poly, "poly"), as_float64(polys, "polys"))


def simple_overlap_area(poly_a: Any, poly_b: Any) -> float:
    """Area of the intersection of two simple polygons, convex or not (e.g. the floor outlines
    of distorted images, :meth:`gtslam.camera.Camera.outline`).

    Exact: each polygon's indicator is the signed sum of its fan triangles, and the triangles
    are clipped pairwise, so the cost grows with the product of the vertex counts (use
    :func:`overlap_area` for convex polygons).

    Parameters
    ----------
    poly_a, poly_b
        ``(M, 2)`` float64 vertices in boundary order, either orientation,
        ``3 <= M <= 1024``, finite; the boundary must not cross or touch itself.

    Returns
    -------
    float
        The area in the square of the input unit; 0.0 for disjoint or touching polygons.

    Raises
    ------
    TypeError
        If a polygon is not a real-valued array.
    ValueError
        For a wrong shape, fewer than 3 or more than 1024 vertices, non-finite coordinates or
        a self-intersecting boundary (naming the two edges that meet).
    """
    return _core.simple_overlap_area(as_float64(poly_a, "poly_a"), as_float64(poly_b, "poly_b"))


def signed_area(polygon: NDArray[np.float64]) -> float:
    """Signed area of a polygon's ``(M, 2)`` vertices (shoelace), positive counter-clockwise."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
