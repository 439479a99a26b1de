"""Lens distortion: the models against OpenCV, cameras that undistort, footprints of distorted
images against shapely, rectified images and a renderer that distorts."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam import Camera, Dataset, Distortion
from gtslam.features import extract_features
from gtslam.geometry import overlap_area, signed_area, simple_overlap_area
from gtslam.photometric import IdealThumbnails, thumbnail
from gtslam.rectify import feature_camera, rectified, unseen_mask
from gtslam.synthetic import Scene
from gtslam.synthetic.presets import FISHEYE_LENS, PAPER_RIG, PRESETS, WIDE_LENS
from gtslam.synthetic.render import Renderer
from gtslam.synthetic.surface import Floor
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from shapely.geometry import Polygon

RECTIFIED = PAPER_RIG.camera()
K = RECTIFIED.K
LENSES = {
    "pinhole-4": Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003)),
    "pinhole-5": Distortion("pinhole", (-0.28, 0.09, 0.001, -0.002, 0.004)),
    "pinhole-8": Distortion("pinhole", (0.12, -0.05, 0.0004, 0.0002, 0.01, 0.3, -0.02, 0.01)),
    "fisheye": Distortion("fisheye", (0.03, -0.01, 0.002, -0.0005)),
}
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)


def image_pixels(rng: np.random.Generator, n: int = 400) -> NDArray[np.float64]:
    """Random pixels of the paper camera's image, with its corners and centre."""
    inside = rng.uniform((0.0, 0.0), (RECTIFIED.width - 1, RECTIFIED.height - 1), (n, 2))
    w, h = RECTIFIED.width - 1, RECTIFIED.height - 1
    edges = np.array([[0, 0], [w, 0], [w, h], [0, h], [K[0, 2], K[1, 2]]], np.float64)
    return np.vstack([inside, edges])


def opencv_undistort(pixels: NDArray[np.float64], lens: Distortion) -> NDArray[np.float64]:
    points = pixels.reshape(-1, 1, 2)
    if lens.model == "fisheye":
        out = cv2.fisheye.undistortPoints(points, K, lens.as_array(), None, None, K, CRITERIA)
    else:
        out = cv2.undistortPoints(points, K, lens.as_array(), None, None, K, CRITERIA)
    return np.asarray(out, np.float64).reshape(-1, 2)


def opencv_distort(ideal: NDArray[np.float64], lens: Distortion) -> NDArray[np.float64]:
    normalised = cv2.undistortPoints(ideal.reshape(-1, 1, 2), K, None).reshape(-1, 2)
    if lens.model == "fisheye":
        out = cv2.fisheye.distortPoints(normalised.reshape(-1, 1, 2), K, lens.as_array())
    else:
        rays = np.column_stack([normalised, np.ones(len(normalised))])
        zero = np.zeros(3)
        out, _ = cv2.projectPoints(rays, zero, zero, K, lens.as_array())
    return np.asarray(out, np.float64).reshape(-1, 2)


# --- the models -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(LENSES))
def test_undistort_and_distort_match_opencv(name: str, rng: np.random.Generator) -> None:
    lens = LENSES[name]
    pixels = image_pixels(rng)
    ideal = lens.undistort(pixels, K)
    np.testing.assert_allclose(ideal, opencv_undistort(pixels, lens), atol=1e-6)
    np.testing.assert_allclose(lens.distort(ideal, K), pixels, atol=1e-8)
    np.testing.assert_allclose(opencv_distort(ideal, lens), pixels, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-0.35, 0.0),
    st.floats(0.1, 0.2),
    st.floats(-0.002, 0.002),
    st.floats(-0.002, 0.002),
    st.floats(-0.95, 0.95),
    st.floats(-0.95, 0.95),
)
def test_undistort_inverts_distort(
    k1: float, k2: float, p1: float, p2: float, x: float, y: float
) -> None:
    # k2 >= 0.1 >= k1² / 1.8 keeps r (1 + k1 r² + k2 r⁴) increasing: the lens is one to one.
    lens = Distortion("pinhole", (k1, k2, p1, p2))
    ideal = np.array([[K[0, 2] + x * K[0, 0], K[1, 2] + y * K[1, 1]]])
    np.testing.assert_allclose(lens.undistort(lens.distort(ideal, K), K), ideal, atol=1e-6)


def test_coefficients_are_kept_in_their_shortest_form() -> None:
    assert Distortion("pinhole", (0.1, 0.0, 0.0, 0.0, 0.0)).coefficients == (0.1, 0, 0, 0)
    assert Distortion("pinhole", (0.1, 0, 0, 0, 0.2, 0, 0, 0)).coefficients == (0.1, 0, 0, 0, 0.2)
    assert Distortion("pinhole", (0.1, 0, 0, 0)) == Distortion("pinhole", (0.1, 0, 0, 0, 0))
    assert len(Distortion("pinhole", (0.1, 0, 0, 0, 0, 0.3, 0, 0)).coefficients) == 8


@pytest.mark.parametrize(
    ("model", "coefficients", "message"),
    [
        ("radtan", (0.1, 0, 0, 0), "unknown distortion model"),
        ("pinhole", (0.1, 0, 0), "takes 4 or 5 or 8"),
        ("pinhole", (0.1,) * 6, "takes 4 or 5 or 8"),
        ("fisheye", (0.1,) * 5, "takes 4"),
        ("pinhole", (0.1, float("nan"), 0, 0), "finite"),
    ],
)
def test_bad_distortions_are_refused(
    model: str, coefficients: tuple[float, ...], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        Distortion(model, coefficients)  # type: ignore[arg-type]


def test_a_lens_that_folds_over_inside_the_image_is_refused() -> None:
    # r (1 - 0.3 r²) peaks at 0.70 on the normalised plane; the image corners lie at 0.79.
    with pytest.raises(ValueError, match=r"cannot be inverted across the 1266x711 image"):
        replace(RECTIFIED, distortion=Distortion("pinhole", (-0.3, 0.0, 0.0, 0.0)))
    with pytest.raises(TypeError, match=r"gtslam\.Distortion"):
        replace(RECTIFIED, distortion=(-0.3, 0.1, 0.0, 0.0))  # type: ignore[arg-type]


def test_non_finite_pixels_are_named() -> None:
    with pytest.raises(ValueError, match="finite, found NaN at row 1"):
        WIDE_LENS.undistort(np.array([[1.0, 2.0], [np.nan, 3.0]]), K)


# --- cameras ----------------------------------------------------------------------------------


@pytest.mark.parametrize("lens", [WIDE_LENS, FISHEYE_LENS])
def test_camera_projects_undistorted_pixels(lens: Distortion, rng: np.random.Generator) -> None:
    camera = replace(RECTIFIED, distortion=lens)
    pixels = image_pixels(rng)
    np.testing.assert_allclose(
        camera.ground_points(pixels), RECTIFIED.ground_points(lens.undistort(pixels, K))
    )
    # The floor point a pixel sees projects back to it through the ideal image and the lens.
    floor = camera.ground_points(pixels)
    ideal = np.column_stack([floor, np.ones(len(floor))]) @ camera.pixel_from_floor().T
    np.testing.assert_allclose(lens.distort(ideal[:, :2] / ideal[:, 2:], K), pixels, atol=1e-7)
    assert camera != RECTIFIED
    assert camera == replace(RECTIFIED, distortion=lens)


@pytest.mark.parametrize("lens", [WIDE_LENS, FISHEYE_LENS])
def test_footprint_is_the_hull_of_the_exact_outline(lens: Distortion) -> None:
    camera = replace(RECTIFIED, distortion=lens)
    outline, hull = camera.outline(), camera.footprint()
    assert outline.shape == (64, 2)
    assert signed_area(outline) > 0
    assert signed_area(hull) > 0
    exact = Polygon(outline)
    assert exact.is_valid
    assert not exact.equals(exact.convex_hull)
    np.testing.assert_allclose(Polygon(hull).area, exact.convex_hull.area, rtol=1e-9)
    excess = camera.footprint_excess()
    np.testing.assert_allclose(excess, exact.convex_hull.area / exact.area - 1, rtol=1e-9)
    assert 0.05 < excess < 0.3
    # The corners of the image are the outline's first vertex and the hull starts there.
    np.testing.assert_allclose(hull[0], outline[0])
    # A rectified camera's outline and footprint are its four projected corners.
    np.testing.assert_array_equal(RECTIFIED.outline(), RECTIFIED.footprint())
    assert RECTIFIED.footprint_excess() == 0.0


def random_simple_polygon(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """A star-shaped polygon: vertices at sorted angles and random radii (often non-convex)."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.3, 1.0, n)
    centre = rng.uniform(-0.5, 0.5, 2)
    return centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


def test_simple_overlap_matches_shapely(rng: np.random.Generator) -> None:
    for _ in range(200):
        a = random_simple_polygon(rng, int(rng.integers(3, 30)))
        b = random_simple_polygon(rng, int(rng.integers(3, 30)))
        if rng.random() < 0.5:
            b = b[::-1]
        pa, pb = Polygon(a), Polygon(b)
        if not (pa.is_valid and pb.is_valid):
            continue
        expected = pa.intersection(pb).area
        assert simple_overlap_area(a, b) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_simple_overlap_of_distorted_outlines_matches_shapely() -> None:
    outline = replace(RECTIFIED, distortion=WIDE_LENS).outline()
    for shift in ((0.1, 0.05), (0.5, -0.3), (0.8, 0.6), (3.0, 0.0)):
        moved = outline + np.array(shift)
        expected = Polygon(outline).intersection(Polygon(moved)).area
        assert simple_overlap_area(outline, moved) == pytest.approx(expected, abs=1e-12)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert simple_overlap_area(square, square + 0.5) == pytest.approx(
        overlap_area(square, square + 0.5)
    )


@pytest.mark.parametrize(
    ("polygon", "message"),
    [
        ([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]], r"crosses itself \(edges 0 and 2\)"),
        ([[0.0, 0.0], [1.0, 0.0]], "at least 3 vertices"),
        ([[0.0, 0.0], [1.0, 0.0], [np.inf, 1.0]], "finite, found inf at row 2"),
    ],
)
def test_simple_overlap_refuses_bad_polygons(polygon: list[list[float]], message: str) -> None:
    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    with pytest.raises(ValueError, match=f"poly_b.*{message}"):
        simple_overlap_area(square, polygon)


# --- rendering, rectification and thumbnails --------------------------------------------------


def spot_floor(points: list[tuple[float, float]], texel_m: float) -> Floor:
    """A black floor with a Gaussian spot (sigma 2 texels) centred on each point."""
    size, origin = 3000, -1.05
    texels = np.zeros((size, size, 3), np.uint8)
    for x, y in points:
        col, row = (x - origin) / texel_m, (y - origin) / texel_m
        rows, cols = np.mgrid[int(row) - 8 : int(row) + 9, int(col) - 8 : int(col) + 9]
        weight = np.exp(-((rows + 0.5 - row) ** 2 + (cols + 0.5 - col) ** 2) / 8.0)
        texels[rows, cols] = (255 * weight)[..., None].astype(np.uint8)
    flat = np.zeros((size, size), np.uint8)
    return Floor(texels, flat.astype(np.int8), flat, texel_m, (origin, origin))


@pytest.mark.parametrize("preset", ["small-distorted", "small-fisheye"])
def test_renderer_draws_floor_points_where_the_lens_puts_them(preset: str) -> None:
    camera = PRESETS[preset].rig.camera()
    assert camera.distortion is not None
    points = [(0.0, 0.0), (0.3, 0.4), (0.35, -0.55), (0.1, 0.2), (-0.5, 0.3)]
    image = Renderer(camera, 0.0007, photometry=None).render(spot_floor(points, 0.0007), (0, 0, 0))
    gray = image[..., 0].astype(np.float64)
    floor = np.array(points)
    ideal = np.column_stack([floor, np.ones(len(floor))]) @ camera.pixel_from_floor().T
    expected = camera.distortion.distort(ideal[:, :2] / ideal[:, 2:], camera.K)
    seen = 0
    for (u, v), point in zip(expected, floor, strict=True):
        col, row = round(u), round(v)
        if not (8 <= col < camera.width - 8 and 8 <= row < camera.height - 8):
            continue
        rows, cols = np.mgrid[row - 6 : row + 7, col - 6 : col + 7]
        window = gray[row - 6 : row + 7, col - 6 : col + 7]
        centroid = np.array([(window * cols).sum(), (window * rows).sum()]) / window.sum()
        assert np.linalg.norm(centroid - (u, v)) < 0.05
        back = camera.ground_points(centroid[None])[0]
        assert np.linalg.norm(back - point) < 5e-5  # 0.05 mm
        seen += 1
    assert seen >= 4


def test_rectified_image_is_the_rectified_camera_view() -> None:
    """Rendered through the lens and rectified, a view matches the same view rendered through
    the rectified camera (interpolation aside)."""
    camera = PRESETS["small-distorted"].rig.camera()
    ideal_camera = feature_camera(camera, "image")
    assert ideal_camera.distortion is None
    assert feature_camera(camera, "keypoints") is camera
    points = [(x, y) for x in np.linspace(-0.3, 0.3, 5) for y in np.linspace(-0.4, 0.4, 5)]
    floor = spot_floor(points, 0.0007)
    through_lens = Renderer(camera, 0.0007, photometry=None).render(floor, (0, 0, 0))[..., 0]
    direct = Renderer(ideal_camera, 0.0007, photometry=None).render(floor, (0, 0, 0))[..., 0]
    undone = rectified(through_lens, camera)
    assert undone.shape == direct.shape
    assert undone.dtype == np.uint8
    difference = np.abs(undone.astype(int) - direct.astype(int))
    assert difference.mean() < 1.0
    assert np.percentile(difference, 99.9) < 40
    assert rectified(direct, ideal_camera) is direct


@pytest.mark.parametrize("undistort", ["image", "keypoints"])
def test_features_of_a_distorted_image_lie_where_the_floor_is(undistort: str) -> None:
    camera = PRESETS["small-distorted"].rig.camera()
    points = [(x, y) for x in np.linspace(-0.35, 0.35, 8) for y in np.linspace(-0.55, 0.55, 8)]
    image = Renderer(camera, 0.0007, photometry=None).render(spot_floor(points, 0.0007), (0, 0, 0))
    features = extract_features(image, camera, undistort=undistort)  # type: ignore[arg-type]
    assert len(features.points_m) >= 20
    nearest = np.min(
        np.linalg.norm(features.points_m[:, None, :] - np.array(points)[None], axis=2), axis=1
    )
    assert np.median(nearest) < 0.002  # ORB corners sit on the spots' flanks, within 2 mm


def test_ideal_thumbnails_undo_the_lens() -> None:
    camera = PRESETS["small-distorted"].rig.camera()
    ideal_camera = replace(camera, distortion=None)
    points = [(x, y) for x in np.linspace(-0.3, 0.3, 9) for y in np.linspace(-0.4, 0.4, 9)]
    floor = spot_floor(points, 0.0007)
    through_lens = Renderer(camera, 0.0007, photometry=None).render(floor, (0, 0, 0))
    direct = Renderer(ideal_camera, 0.0007, photometry=None).render(floor, (0, 0, 0))
    expected = thumbnail(direct).pixels.astype(np.float64)
    undone = IdealThumbnails(camera)(through_lens).pixels.astype(np.float64)
    raw = thumbnail(through_lens).pixels.astype(np.float64)

    def ncc(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])

    assert ncc(undone, expected) > 0.8 > ncc(raw, expected) + 0.3
    assert (
        IdealThumbnails(ideal_camera)(direct).pixels.tobytes() == thumbnail(direct).pixels.tobytes()
    )


# --- the pipeline -----------------------------------------------------------------------------


@pytest.mark.parametrize("undistort", ["image", "keypoints"])
def test_a_map_keeps_its_lens(tmp_path: Path, undistort: str) -> None:
    from gtslam import Config, MapError, Slam
    from gtslam.mapstore import MapStore

    camera = PRESETS["tiny-distorted"].rig.camera()
    config = Config.from_dict({"ground": {"undistort": undistort}}, Config.default("odometry"))
    scene_images = [image for image, _ in Scene(PRESETS["tiny-distorted"], 0).frames(0)][:3]
    with Slam.create(tmp_path / "map.db", config, camera) as slam:
        slam.new_session()
        for image in scene_images:
            slam.insert_frame(image)
        poses = slam.poses()
    store = MapStore.open(tmp_path / "map.db", True, 1)
    assert store.camera == camera
    assert store.camera.distortion == camera.distortion
    store.close()
    with Slam.open(tmp_path / "map.db", readonly=True, camera=camera) as reopened:
        assert reopened.config.ground.undistort == undistort
        np.testing.assert_array_equal(reopened.poses()[0], poses[0])
    with pytest.raises(MapError, match="camera"):
        Slam.open(tmp_path / "map.db", camera=replace(camera, distortion=None))


def test_rectified_twin_keeps_floor_and_paths(tmp_path: Path) -> None:
    from gtslam.cli import main

    for name, extra in (("lens", []), ("twin", ["--rectified"])):
        code = main(
            ["synth", str(tmp_path / name), "--preset", "tiny-distorted", "--no-progress", *extra]
        )
        assert code == 0
    lens, twin = Dataset.open(tmp_path / "lens"), Dataset.open(tmp_path / "twin")
    assert lens.camera.distortion == WIDE_LENS
    assert twin.camera == replace(lens.camera, distortion=None)
    assert not (twin.root / "camera_distortion.txt").exists()
    for a, b in zip(lens.sessions, twin.sessions, strict=True):
        np.testing.assert_array_equal(a.poses(), b.poses())
    first_lens, first_twin = lens.sessions[0].frames[0].image(), twin.sessions[0].frames[0].image()
    assert first_lens.shape == first_twin.shape
    assert not np.array_equal(first_lens, first_twin)


def test_skew_and_folds_are_refused() -> None:
    K_skew = K.copy()
    K_skew[0, 1] = 5.0
    with pytest.raises(ValueError, match="no skew"):
        Camera(K_skew, RECTIFIED.T_RC, RECTIFIED.width, RECTIFIED.height, WIDE_LENS)
    # r (1 - 0.5 r² + 0.1 r⁴) rises to r = 1 (observed 0.6), falls, and rises again past √2:
    # observed radius 0.7 has a root only beyond the fold, which must not be returned.
    folding = Distortion("pinhole", (-0.5, 0.1, 0.0, 0.0))
    centre = K[:2, 2]
    beyond = np.array([[centre[0] + 0.7 * K[0, 0], centre[1]]])
    with pytest.raises(ValueError, match="cannot be undistorted"):
        folding.undistort(beyond, K)
    before = np.array([[centre[0] + 0.5 * K[0, 0], centre[1]]])
    assert (folding.undistort(before, K)[0, 0] - centre[0]) / K[0, 0] < 1.0


def test_a_pincushion_lens_masks_what_it_never_saw() -> None:
    assert unseen_mask(replace(RECTIFIED, distortion=WIDE_LENS)) is None
    assert unseen_mask(RECTIFIED) is None
    pincushion = replace(RECTIFIED, distortion=Distortion("pinhole", (0.15, 0.0, 0.0, 0.0)))
    mask = unseen_mask(pincushion)
    assert mask is not None
    assert mask.shape == (RECTIFIED.height, RECTIFIED.width)
    assert mask[0, 0] == 0
    assert mask[RECTIFIED.height // 2, RECTIFIED.width // 2] == 255
    unseen = float(np.mean(mask == 0))
    assert 0.02 < unseen < 0.3
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (RECTIFIED.height, RECTIFIED.width, 3), dtype=np.uint8)
    features = extract_features(image, pincushion)
    pixels = np.round(features.keypoints_px).astype(int)
    assert len(pixels) > 100
    assert (mask[pixels[:, 1], pixels[:, 0]] == 255).all()
