"""Ground projection, footprints and convex overlap against NumPy, GTSAM, shapely and OpenCV."""

from __future__ import annotations

import cv2
import gtsam
import numpy as np
import pytest
import reference
import shapely
from gtslam import _core, footprint, ground_points, overlap_area, overlap_areas
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

Array = NDArray[np.float64]

K_GTS = np.array([[50.0, 0.0, 400.0], [0.0, 50.0, 300.0], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 1266, 711


def rotation(yaw: float, pitch: float, roll: float) -> Array:
    """``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cz, sz, cy, sy, cx, sx = (f(a) for a in (yaw, pitch, roll) for f in (np.cos, np.sin))
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def camera_pose(
    yaw: float = 0.0,
    pitch: float = np.pi / 2,
    roll: float = 0.0,
    t: tuple[float, ...] = (0, 0, 0.25),
) -> Array:
    """``T_RC`` of a camera at ``t`` with body-frame rotation ``Rz Ry Rx``; the nominal one
    (``R_RC = Ry(π/2)``) by default."""
    T_RC = np.eye(4)
    T_RC[:3, :3] = rotation(yaw, pitch, roll)
    T_RC[:3, 3] = t
    return T_RC


def random_camera(rng: np.random.Generator, tilt: float = 0.5) -> tuple[Array, Array]:
    """Random intrinsics (with skew) and a camera tilted up to ``tilt`` rad from nadir."""
    fx, fy = rng.uniform(700.0, 1400.0, 2)
    K = np.array(
        [[fx, rng.uniform(-3, 3), rng.uniform(600, 660)], [0, fy, rng.uniform(330, 380)], [0, 0, 1]]
    )
    pose = camera_pose(
        yaw=rng.uniform(-np.pi, np.pi),
        pitch=np.pi / 2 + rng.uniform(-tilt, tilt),
        roll=rng.uniform(-tilt, tilt),
        t=(*rng.uniform(-1.0, 1.0, 2), rng.uniform(0.2, 1.5)),
    )
    return K, pose


def image_pixels(rng: np.random.Generator, n: int) -> Array:
    return rng.uniform([0.0, 0.0], [WIDTH, HEIGHT], size=(n, 2))


# --- ground_points ---------------------------------------------------------------------------


def test_gts_unit_test_point() -> None:
    """The foundational C++ unit test: a 0.25 m nadir camera, f = 50 px (docs/method.md §2)."""
    for mode in ("paper", "exact"):
        got = ground_points(np.array([[400.8, 40.8]]), K_GTS, camera_pose(), mode)
        np.testing.assert_allclose(got, [[1.296, -0.004]], rtol=0, atol=1e-12)


def test_nominal_camera_sign_conventions() -> None:
    centre, above, right = ground_points(
        np.array([[400.0, 300.0], [400.0, 100.0], [700.0, 300.0]]), K_GTS, camera_pose()
    )
    np.testing.assert_allclose(centre, [0.0, 0.0], atol=1e-15)
    assert above[0] > 0.1  # image up: robot +x
    assert abs(above[1]) < 1e-15
    assert right[1] < -0.1  # image right: robot -y
    assert abs(right[0]) < 1e-15


def test_exact_matches_homography_on_tilted_cameras(rng: np.random.Generator) -> None:
    for _ in range(50):
        K, T_RC = random_camera(rng)
        pixels = image_pixels(rng, 200)
        np.testing.assert_allclose(
            ground_points(pixels, K, T_RC),
            reference.ground_points_homography(pixels, K, T_RC),
            rtol=1e-10,
            atol=1e-10,
        )


def test_paper_mode_matches_gtsam_backproject(rng: np.random.Generator) -> None:
    """The authors' model is GTSAM's PinholeCameraCal3_S2 back-projection at depth = height."""
    T_CO = np.eye(4)
    T_CO[:3, :3] = reference.R_CO
    for _ in range(10):
        K, T_RC = random_camera(rng)
        calibration = gtsam.Cal3_S2(K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2])
        camera = gtsam.PinholeCameraCal3_S2(gtsam.Pose3(T_RC @ T_CO), calibration)
        pixels = image_pixels(rng, 20)
        expected = [camera.backproject(p, T_RC[2, 3])[:2] for p in pixels]
        np.testing.assert_allclose(ground_points(pixels, K, T_RC, "paper"), expected, atol=1e-12)


def test_paper_mode_matches_closed_form_for_nominal_camera(rng: np.random.Generator) -> None:
    K = np.array([[900.0, 0, 633], [0, 880, 355], [0, 0, 1]])
    T_RC = camera_pose(t=(0.3, -0.1, 0.72))
    pixels = image_pixels(rng, 100)
    np.testing.assert_allclose(
        ground_points(pixels, K, T_RC, "paper"),
        reference.ground_points_paper_nominal(pixels, K, T_RC),
        atol=1e-12,
    )


def test_exact_equals_paper_only_for_nadir_camera(rng: np.random.Generator) -> None:
    K, _ = random_camera(rng)
    pixels = image_pixels(rng, 100)
    nadir = camera_pose(yaw=rng.uniform(-np.pi, np.pi), t=(0.2, 0.1, 0.7))
    np.testing.assert_allclose(
        ground_points(pixels, K, nadir, "exact"),
        ground_points(pixels, K, nadir, "paper"),
        atol=1e-12,
    )
    tilted = camera_pose(pitch=np.pi / 2 - 0.3, t=(0.2, 0.1, 0.7))
    difference = ground_points(pixels, K, tilted, "exact") - ground_points(
        pixels, K, tilted, "paper"
    )
    assert np.abs(difference).max() > 0.05


def test_round_trip_through_pinhole_projection(rng: np.random.Generator) -> None:
    for _ in range(30):
        K, T_RC = random_camera(rng)
        # Floor points seen by the camera: project image pixels, perturb, keep those in view.
        floor = reference.ground_points_homography(image_pixels(rng, 300), K, T_RC)
        floor += rng.normal(scale=0.01, size=floor.shape)
        pixels, depth = reference.project_floor_points(floor, K, T_RC)
        assert (depth > 0).all()
        np.testing.assert_allclose(ground_points(pixels, K, T_RC), floor, rtol=0, atol=1e-9)


def test_empty_pixels() -> None:
    got = ground_points(np.zeros((0, 2)), K_GTS, camera_pose())
    assert got.shape == (0, 2)
    assert got.dtype == np.float64


def test_integer_inputs_are_converted() -> None:
    got = ground_points(np.array([[400, 300]]), K_GTS.astype(int), camera_pose())
    np.testing.assert_allclose(got, [[0.0, 0.0]], atol=1e-15)


def test_nan_pixel_is_refused() -> None:
    with pytest.raises(ValueError, match=r"pixels must be finite.*row 1"):
        ground_points(np.array([[1.0, 2.0], [np.nan, 3.0]]), K_GTS, camera_pose())


def test_wrong_dtype_is_refused() -> None:
    with pytest.raises(TypeError, match="pixels"):
        ground_points(np.array([[1 + 2j, 3]]), K_GTS, camera_pose())
    with pytest.raises(TypeError, match="K"):
        ground_points(np.zeros((1, 2)), K_GTS.astype(bool), camera_pose())
    with pytest.raises(TypeError, match=r"float64.*\(N, 2\)"):
        _core.ground_points(np.zeros((1, 2), np.float32), K_GTS, camera_pose())


@pytest.mark.parametrize(
    ("pixels", "K", "T_RC", "message"),
    [
        (np.zeros((3, 3)), K_GTS, camera_pose(), r"pixels must have shape \(N, 2\)"),
        (np.zeros((3, 2)), np.eye(4), camera_pose(), r"K must have shape \(3, 3\)"),
        (np.zeros((3, 2)), K_GTS, np.eye(4)[:3], r"T_RC must have shape \(4, 4\)"),
    ],
)
def test_wrong_shapes_are_refused(pixels: Array, K: Array, T_RC: Array, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ground_points(pixels, K, T_RC)


def test_wrong_dimensionality_names_the_shape() -> None:
    with pytest.raises(ValueError, match=r"pixels must have shape \(N, 2\), got \[2\]"):
        ground_points(np.zeros(2), K_GTS, camera_pose())


@pytest.mark.parametrize(
    ("K", "message"),
    [
        (np.array([[0.0, 0, 400], [0, 50, 300], [0, 0, 1]]), "focal lengths"),
        (np.array([[50.0, 0, 400], [0, 50, 300], [0, 0, 2]]), "last row"),
        (np.array([[50.0, 0, 400], [1, 50, 300], [0, 0, 1]]), r"K\[1, 0\]"),
        (np.array([[50.0, 0, np.inf], [0, 50, 300], [0, 0, 1]]), "finite"),
    ],
)
def test_invalid_intrinsics_are_refused(K: Array, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ground_points(np.zeros((1, 2)), K, camera_pose())


def test_non_rigid_pose_is_refused() -> None:
    scaled = camera_pose()
    scaled[:3, :3] *= 1.01
    sheared = camera_pose()
    sheared[0, 1] = 0.01
    mirrored = camera_pose()
    mirrored[:3, 1] *= -1
    bottom = camera_pose()
    bottom[3] = [0, 0, 0.1, 1]
    for T_RC, message in [
        (scaled, "orthonormal"),
        (sheared, "orthonormal"),
        (mirrored, "determinant"),
        (bottom, "last row"),
    ]:
        with pytest.raises(ValueError, match=rf"T_RC must be .*1\]\): .*{message}"):
            ground_points(np.zeros((1, 2)), K_GTS, T_RC)


def test_six_decimal_pose_is_accepted() -> None:
    """Dataset files print T_RC with six decimals; that rounding must not count as non-rigid."""
    T_RC = np.round(camera_pose(yaw=0.3, pitch=1.5708, roll=0.05), 6)
    assert ground_points(np.array([[400.0, 300.0]]), K_GTS, T_RC).shape == (1, 2)


@pytest.mark.parametrize("height", [0.0, -0.25])
def test_camera_below_floor_is_refused(height: float) -> None:
    with pytest.raises(ValueError, match="above the floor"):
        ground_points(np.zeros((1, 2)), K_GTS, camera_pose(t=(0, 0, height)))


def test_ray_above_horizon_is_refused() -> None:
    """Pitched 30° below the horizon with a 100° field of view: the top row sees the sky."""
    T_RC = camera_pose(pitch=np.radians(30), t=(0, 0, 0.5))
    pixels = np.array([[400.0, 300.0], [400.0, 280.0], [400.0, 0.0]])
    with pytest.raises(ValueError, match=r"pixel 2 \(u = 400, v = 0\) does not see the floor"):
        ground_points(pixels, K_GTS, T_RC)
    assert ground_points(pixels, K_GTS, T_RC, "paper").shape == (3, 2)  # the authors' model


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(ValueError, match='unknown projection mode "Exact"'):
        ground_points(np.zeros((1, 2)), K_GTS, camera_pose(), "Exact")  # type: ignore[arg-type]


# --- footprint -------------------------------------------------------------------------------


def test_footprint_of_nominal_camera() -> None:
    K = np.array([[800.0, 0, 633], [0, 800, 355.5], [0, 0, 1]])
    T_RC = camera_pose(t=(0.1, -0.2, 0.72))
    fp = footprint(K, T_RC, WIDTH, HEIGHT)
    assert fp.shape == (4, 2)
    assert fp.dtype == np.float64
    assert shapely.LinearRing(fp).is_ccw
    corners = np.array([[0, 0], [WIDTH, 0], [WIDTH, HEIGHT], [0, HEIGHT]], dtype=float)
    np.testing.assert_array_equal(fp, ground_points(corners, K, T_RC)[[0, 3, 2, 1]])
    expected = (0.72 * WIDTH / 800) * (0.72 * HEIGHT / 800)
    assert shapely.Polygon(fp).area == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(footprint(K, T_RC, WIDTH, HEIGHT, "paper"), fp, atol=1e-12)


def test_footprint_of_tilted_cameras(rng: np.random.Generator) -> None:
    corners = np.array([[0, 0], [WIDTH, 0], [WIDTH, HEIGHT], [0, HEIGHT]], dtype=float)
    for _ in range(30):
        K, T_RC = random_camera(rng)
        for mode in ("exact", "paper"):
            fp = footprint(K, T_RC, WIDTH, HEIGHT, mode)
            projected = ground_points(corners, K, T_RC, mode)
            assert shapely.LinearRing(fp).is_ccw
            np.testing.assert_array_equal(fp[0], projected[0])
            assert {tuple(p) for p in fp} == {tuple(p) for p in projected}
            polygon = shapely.Polygon(fp)
            assert polygon.is_valid
            assert polygon.convex_hull.area == pytest.approx(polygon.area)
            assert overlap_area(fp, fp) == pytest.approx(polygon.area, rel=1e-12)


def test_footprint_refuses_bad_sizes_and_horizon() -> None:
    for width, height in [(0, 10), (10, -1)]:
        with pytest.raises(ValueError, match="positive number of pixels"):
            footprint(K_GTS, camera_pose(), width, height)
    with pytest.raises(TypeError):
        footprint(K_GTS, camera_pose(), 800.0, 600)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="does not see the floor"):
        footprint(K_GTS, camera_pose(pitch=np.radians(30)), 800, 600)


# --- overlap_area ----------------------------------------------------------------------------


def rectangle(centre: Array, theta: float, size: tuple[float, float] = (0.99, 0.55)) -> Array:
    half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(size) / 2
    c, s = np.cos(theta), np.sin(theta)
    return np.asarray(half @ np.array([[c, s], [-s, c]]) + centre, dtype=np.float64)


def random_hull(rng: np.random.Generator, grid: float | None = None) -> Array:
    """Convex hull (counter-clockwise) of 3-12 random points, optionally snapped to a grid."""
    while True:
        points = rng.uniform(-1.0, 1.0, size=(rng.integers(3, 13), 2))
        if grid is not None:
            points = np.unique(np.round(points / grid) * grid, axis=0)
        try:
            hull = ConvexHull(points)
        except (QhullError, ValueError):  # fewer than 3 or collinear points
            continue
        if hull.volume > 1e-6:
            return np.asarray(points[hull.vertices], dtype=np.float64)


def random_polygon(rng: np.random.Generator) -> Array:
    if rng.random() < 0.5:
        return rectangle(rng.uniform(-0.7, 0.7, 2), rng.uniform(-np.pi, np.pi))
    return random_hull(rng)


def shapely_overlap(a: Array, b: Array) -> float:
    return float(shapely.Polygon(a).intersection(shapely.Polygon(b)).area)


def test_overlap_matches_shapely_and_opencv(rng: np.random.Generator) -> None:
    overlapping = 0
    for _ in range(500):
        a, b = random_polygon(rng), random_polygon(rng)
        got = overlap_area(a, b)
        assert got == pytest.approx(shapely_overlap(a, b), rel=1e-9, abs=1e-12)
        cv_area, _ = cv2.intersectConvexConvex(a.astype(np.float32), b.astype(np.float32))
        assert got == pytest.approx(cv_area, rel=1e-4, abs=1e-5)
        overlapping += got > 0
    assert 100 < overlapping < 500  # both outcomes are exercised


@pytest.mark.parametrize("grid", [0.5, 1 / 3, 0.25])
def test_overlap_matches_shapely_on_snapped_polygons(rng: np.random.Generator, grid: float) -> None:
    """Grid vertices make shared vertices, vertices on edges and collinear edges common: the
    degenerate configurations where parry 0.25's clippers fail (on about 3 % of such pairs)."""
    for _ in range(400):
        a, b = random_hull(rng, grid), random_hull(rng, grid)
        for a_, b_ in [(a, b), (b, a[::-1])]:
            assert overlap_area(a_, b_) == pytest.approx(shapely_overlap(a, b), abs=1e-12)


UNIT = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize(
    ("other", "expected"),
    [
        (UNIT + 3.0, 0.0),  # disjoint
        (UNIT + np.array([1.0, 0.0]), 0.0),  # touching along an edge
        (UNIT + np.array([1.0, 0.5]), 0.0),  # touching along part of an edge
        (UNIT + np.array([1.0, 1.0]), 0.0),  # touching at a vertex
        (np.array([[1.0, 0.5], [2.0, 0.0], [2.0, 1.0]]), 0.0),  # vertex touching an edge
        (0.5 * UNIT + 0.25, 0.25),  # nested
        (0.5 * UNIT, 0.25),  # nested in a corner
        (UNIT, 1.0),  # identical
        (UNIT + np.array([0.5, 0.0]), 0.5),  # collinear edges
        (np.array([[0.5, -0.5], [1.5, 0.5], [0.5, 1.5], [-0.5, 0.5]]), 1.0),  # inscribed
    ],
)
def test_special_configurations(other: Array, expected: float) -> None:
    for a, b in [(UNIT, other), (other, UNIT)]:
        for a_, b_ in [(a, b), (a[::-1], b), (a, b[::-1]), (a[::-1], b[::-1])]:
            assert overlap_area(a_, b_) == expected
    assert shapely_overlap(UNIT, other) == pytest.approx(expected)


def test_collinear_and_repeated_vertices() -> None:
    a = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0], [0.0, 1.0]])
    b = UNIT + 0.5
    assert overlap_area(a, b) == pytest.approx(0.25, abs=1e-15)
    assert overlap_area(b, a[::-1]) == pytest.approx(0.25, abs=1e-15)


def test_degenerate_polygon_has_no_overlap() -> None:
    segment = np.array([[0.0, 0.5], [0.5, 0.5], [1.0, 0.5]])
    assert overlap_area(UNIT, segment) == 0.0
    assert overlap_area(segment, UNIT) == 0.0
    assert shapely_overlap(UNIT, segment) == 0.0


@pytest.mark.parametrize(
    "poly",
    [
        np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]),  # bow tie
        np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [2.0, 2.0], [0.0, 2.0]]),  # reflex vertex
        np.array([[np.cos(t), np.sin(t)] for t in np.arange(5) * 4 * np.pi / 5]),  # pentagram
    ],
)
def test_non_convex_is_refused(poly: Array) -> None:
    with pytest.raises(ValueError, match="poly_b: the polygon is not convex"):
        overlap_area(UNIT, poly)


def test_invalid_polygons_are_refused() -> None:
    with pytest.raises(ValueError, match="poly_a: a polygon needs at least 3 vertices, got 2"):
        overlap_area(UNIT[:2], UNIT)
    with pytest.raises(ValueError, match="poly_b must be finite"):
        overlap_area(UNIT, np.array([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"poly_a must have shape \(N, 2\)"):
        overlap_area(np.zeros((4, 3)), UNIT)
    with pytest.raises(TypeError, match="poly_b"):
        overlap_area(UNIT, UNIT.astype(complex))


# --- overlap_areas ---------------------------------------------------------------------------


def scattered_footprints(rng: np.random.Generator, count: int) -> Array:
    """0.99 x 0.55 m footprints, rotated, scattered over a 5 x 5 m floor."""
    centres = rng.uniform(0.0, 5.0, size=(count, 2))
    angles = rng.uniform(-np.pi, np.pi, count)
    return np.stack([rectangle(c, t) for c, t in zip(centres, angles, strict=True)])


def test_overlap_areas_match_pairwise_and_shapely(rng: np.random.Generator) -> None:
    polys = scattered_footprints(rng, 2000)
    poly = rectangle(np.array([2.5, 2.5]), 0.3)
    got = overlap_areas(poly, polys)
    assert got.shape == (2000,)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [overlap_area(poly, p) for p in polys])
    expected = shapely.area(shapely.intersection(shapely.Polygon(poly), shapely.polygons(polys)))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert 10 < np.count_nonzero(got) < 500


def test_overlap_areas_of_hulls_and_strided_input(rng: np.random.Generator) -> None:
    poly = random_hull(rng)
    polys = np.stack([rectangle(rng.uniform(-1, 1, 2), rng.uniform(0, 3)) for _ in range(50)])
    strided = np.stack([polys, polys], axis=-1)[..., 0]  # non-contiguous view
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(
        overlap_areas(poly, strided), [overlap_area(poly, p) for p in polys]
    )
    np.testing.assert_array_equal(
        overlap_areas(poly, polys[:, ::-1]), [overlap_area(poly, p[::-1]) for p in polys]
    )


def test_overlap_areas_edge_inputs() -> None:
    empty = overlap_areas(UNIT, np.zeros((0, 4, 2)))
    assert empty.shape == (0,)
    assert empty.dtype == np.float64
    batch = np.stack([UNIT, UNIT + 0.5, np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])])
    with pytest.raises(ValueError, match="polys\\[2\\]: the polygon is not convex"):
        overlap_areas(UNIT, batch)
    with pytest.raises(ValueError, match="polys\\[0\\]: a polygon needs at least 3 vertices"):
        overlap_areas(UNIT, np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="polys\\[1\\]: vertex 1 is not finite"):
        overlap_areas(UNIT, np.stack([UNIT, np.where(UNIT == 1.0, np.inf, UNIT)]))
    with pytest.raises(ValueError, match=r"polys must have shape \(K, M, 2\)"):
        overlap_areas(UNIT, np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match=r"polys must have shape \(K, M, 2\), got \[4, 2\]"):
        overlap_areas(UNIT, UNIT)
    with pytest.raises(
        TypeError, match=r"polys must be a numpy float64 array of shape \(K, M, 2\)"
    ):
        _core.overlap_areas(UNIT, UNIT[None].astype(np.float32))
    with pytest.raises(ValueError, match="poly: the polygon is not convex"):
        overlap_areas(batch[2], batch[:2])


# --- properties ------------------------------------------------------------------------------

# Rounded to 1e-9 m: shapely's hull of points 1e-277 and 1e-151 off a line kept them, visiting
# one after the far end of the edge it lies on (not a boundary order: a spike); vertices 1e-9
# apart remain possible.
coordinate = st.floats(-2.0, 2.0).map(lambda v: round(v, 9))
rectangles = st.builds(
    lambda x, y, t, w, h: rectangle(np.array([x, y]), t, (w, h)),
    coordinate,
    coordinate,
    st.floats(-np.pi, np.pi),
    st.floats(0.05, 2.0),
    st.floats(0.05, 2.0),
)
hulls = (
    st.lists(st.tuples(coordinate, coordinate), min_size=3, max_size=10)
    .map(lambda p: shapely.MultiPoint(p).convex_hull)
    .filter(lambda g: g.geom_type == "Polygon" and g.area > 1e-3)
    .map(lambda g: np.array(g.exterior.coords)[:-1])
)
polygons = st.one_of(rectangles, hulls)


def area(poly: Array) -> float:
    return float(shapely.Polygon(poly).area)


@settings(max_examples=300, deadline=None)
@given(polygons, polygons)
def test_property_symmetric_and_bounded(a: Array, b: Array) -> None:
    ab, ba = overlap_area(a, b), overlap_area(b, a)
    assert ab == pytest.approx(ba, rel=1e-12, abs=1e-14)
    assert 0.0 <= ab <= min(area(a), area(b)) + 1e-12


@settings(max_examples=300, deadline=None)
@given(polygons, polygons, st.floats(-np.pi, np.pi), coordinate, coordinate)
# Found by hypothesis: a hull with vertex (0, 0) twice, 1e-109 apart; once moved, the tiny edge
# between the copies pointed down and clipped the overlap (0.125 m²) to nothing.
@example(
    a=np.array([[0.0, -1.0], [-2.989597421947381e-109, 3.9476674279339816e-227], [0, 0], [1, -1]]),
    b=np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]),
    theta=0.0,
    x=1.0,
    y=0.0,
)
# And a vertex doubled 1e-7 apart: rotated and moved, the rounding turned the short edge by 1e-9,
# which the convexity check read as a left turn in a right-turning polygon (refused as not
# convex until the check allowed for the coordinates' rounding).
@example(
    a=np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]),
    b=np.array([[1.0559497443981639e-07, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]),
    theta=2.8303468781729233,
    x=-1.423361549121465,
    y=1.7945977885489754,
)
def test_property_invariant_under_rigid_motion(
    a: Array, b: Array, theta: float, x: float, y: float
) -> None:
    c, s = np.cos(theta), np.sin(theta)

    def move(p: Array) -> Array:
        return np.asarray(p @ np.array([[c, s], [-s, c]]) + [x, y], dtype=np.float64)

    # Rounding of the rotated vertices moves near-collinear hull vertices and the clip points
    # by ~1e-16 m, which changes the area by up to a few 1e-8 relative (hypothesis found
    # 0.2499999938 against 0.25 m²); a real clipping error is of order one.
    assert overlap_area(move(a), move(b)) == pytest.approx(overlap_area(a, b), rel=1e-6, abs=1e-10)
