"""The synthetic multi-session generator: determinism, layout, paths, floor changes, geometry."""

from __future__ import annotations

import hashlib
import itertools
import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import gtslam
import numpy as np
import pytest
import shapely
from gtslam import Dataset, ground_points
from gtslam.cli import main
from gtslam.commands.synth import FLOOR_CHOICES, PRESET_CHOICES
from gtslam.se2 import transform_polygons
from gtslam.synthetic import PRESET_NAMES, PRESETS, Scene, generate_dataset
from gtslam.synthetic import generate as generate_module
from gtslam.synthetic.floor import FLOOR_STYLES, floor_bounds, make_floor
from gtslam.synthetic.glare import Ceiling, CeilingMap
from gtslam.synthetic.presets import PAPER_RIG
from gtslam.synthetic.render import Renderer, pixel_from_world
from gtslam.synthetic.rig import Rig
from gtslam.synthetic.surface import Floor
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

ORB_PARAMS = dict(
    nfeatures=1000,
    scaleFactor=1.75,
    nlevels=2,
    edgeThreshold=31,
    firstLevel=0,
    WTA_K=2,
    scoreType=cv2.ORB_HARRIS_SCORE,
    patchSize=36,
    fastThreshold=12,
)


def digest(root: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root``, by relative path."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("synthetic") / "tiny"
    generate_dataset(root, "tiny", seed=0, progress=False)
    return root


def relative_pose(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pose of b in a's frame, (x, y, theta) with theta wrapped to (-pi, pi]."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, math.remainder(b[2] - a[2], 2 * math.pi)])


def corner_footprint(camera: gtslam.Camera) -> NDArray[np.float64]:
    """The image corners on the floor (robot frame), from the numpy homography (not Rust); a
    distorted image's corners undistorted by OpenCV (the corners span its footprint's hull)."""
    robot_from_pixel = np.linalg.inv(pixel_from_world(camera, (0.0, 0.0, 0.0)))
    w, h = camera.width - 0.5, camera.height - 0.5
    pixels = np.array([[-0.5, -0.5], [w, -0.5], [w, h], [-0.5, h]])
    lens = camera.distortion
    if lens is not None:
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
        undistort = cv2.fisheye.undistortPoints if lens.model == "fisheye" else cv2.undistortPoints
        pixels = undistort(
            pixels.reshape(-1, 1, 2), camera.K, lens.as_array(), None, None, camera.K, criteria
        ).reshape(-1, 2)
    corners = np.column_stack([pixels, np.ones(4)])
    mapped = corners @ robot_from_pixel.T
    return mapped[:, :2] / mapped[:, 2:]


def world_polygons(footprint: NDArray[np.float64], poses: NDArray[np.float64]) -> list[Any]:
    polygons = []
    for x, y, theta in poses:
        c, s = math.cos(theta), math.sin(theta)
        points = footprint @ np.array([[c, s], [-s, c]]) + (x, y)
        polygons.append(shapely.Polygon(points))
    return polygons


# --- determinism and layout ------------------------------------------------------------------


def test_same_seed_gives_identical_bytes(tiny_root: Path, tmp_path: Path) -> None:
    generate_dataset(tmp_path / "again", "tiny", seed=0, progress=False)
    assert digest(tmp_path / "again") == digest(tiny_root)


def test_different_seeds_give_different_data(tiny_root: Path, tmp_path: Path) -> None:
    generate_dataset(tmp_path / "other", "tiny", seed=1, progress=False)
    first, other = digest(tiny_root), digest(tmp_path / "other")
    assert first.keys() == other.keys()
    images = [name for name in first if name.endswith(".png")]
    assert all(first[name] != other[name] for name in images)


def test_written_dataset_has_the_preset_shape(tiny_root: Path) -> None:
    preset = PRESETS["tiny"]
    dataset = Dataset.open(tiny_root)
    camera = preset.rig.camera()
    assert [len(s) for s in dataset.sessions] == list(preset.frames)
    assert [s.session for s in dataset.sessions] == list(range(len(preset.frames)))
    assert (dataset.camera.width, dataset.camera.height) == (320, 180)
    np.testing.assert_allclose(dataset.camera.K, camera.K, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dataset.camera.T_RC, camera.T_RC, rtol=0, atol=1e-9)
    scene = Scene(preset, 0)
    for session, path in zip(dataset.sessions, scene.paths, strict=True):
        np.testing.assert_allclose(session.poses(), path, rtol=0, atol=1e-12)
    image = dataset.sessions[-1][-1].image()
    assert image.shape == (180, 320, 3)
    assert image.dtype == np.uint8


def test_generation_is_lazy_one_image_at_a_time(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, Any] = {}

    def fake_write(path: Any, camera: Any, sessions: Any, **kwargs: Any) -> str:
        seen["sessions_is_iterator"] = isinstance(sessions, Iterator)
        number, frames = next(sessions)
        seen["frames_is_iterator"] = isinstance(frames, Iterator)
        image, pose = next(frames)
        seen["first"] = (number, image.shape, pose)
        return "written"

    monkeypatch.setattr(generate_module.Dataset, "write", staticmethod(fake_write))
    assert generate_dataset("unused", "tiny", progress=False) == "written"
    assert seen["sessions_is_iterator"]
    assert seen["frames_is_iterator"]
    number, shape, pose = seen["first"]
    assert number == 0
    assert shape == (180, 320, 3)
    np.testing.assert_array_equal(pose, Scene(PRESETS["tiny"], 0).paths[0][0])


def test_existing_dataset_is_refused_before_any_rendering(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "keep.txt").write_text("old", encoding="utf-8")

    def no_floor(*args: Any) -> Floor:
        raise AssertionError("the floor must not be generated for a refused destination")

    monkeypatch.setattr(generate_module, "make_floor", no_floor)
    with pytest.raises(FileExistsError):
        generate_dataset(tmp_path, "tiny", progress=False)


def test_unknown_preset_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown preset 'huge'"):
        generate_dataset("unused", "huge")


def test_sessions_must_be_rendered_in_order() -> None:
    scene = Scene(PRESETS["tiny"], 0)
    scene.floor(2)
    with pytest.raises(RuntimeError, match="session 0 requested after session 2"):
        scene.floor(0)


def test_cli_writes_the_same_dataset(tiny_root: Path, tmp_path: Path) -> None:
    assert PRESET_CHOICES == PRESET_NAMES
    assert FLOOR_CHOICES == FLOOR_STYLES
    out = tmp_path / "cli"
    args = ["synth", str(out), "--preset", "tiny", "--seed", "0", "--no-progress"]
    assert main(args) == 0
    assert digest(out) == digest(tiny_root)
    assert main(args) == 1  # refuses to overwrite
    assert main([*args, "--overwrite"]) == 0
    assert digest(out) == digest(tiny_root)


def test_cli_renders_a_quilted_photo_floor(tiny_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "gravel"
    args = ["synth", str(out), "--preset", "tiny", "--floor", "gravel", "--no-progress"]
    assert main(args) == 0
    carpet, gravel = digest(tiny_root), digest(out)
    assert carpet.keys() == gravel.keys()
    assert all(carpet[n] != gravel[n] for n in carpet if n.endswith(".png"))
    assert carpet["path0_meters.txt"] == gravel["path0_meters.txt"]  # same paths, other floor


# --- paths -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_paths_follow_the_papers_protocol(name: str) -> None:
    preset = PRESETS[name]
    scene = Scene(preset, 7)  # plans only: the floor is made on first use
    camera = scene.camera
    # The lens's whole view stays on the floor; steps overlap as the rectified view does.
    footprint = corner_footprint(camera)
    rectified = corner_footprint(replace(camera, distortion=None))
    area = shapely.Polygon(rectified).area
    x_min, y_min, x_max, y_max = scene.bounds_m
    floor = shapely.box(x_min, y_min, x_max, y_max)
    overlaps = []
    for path, count in zip(scene.paths, preset.frames, strict=True):
        assert path.shape == (count, 3)
        assert all(floor.contains(p) for p in world_polygons(footprint, path))
        polygons = world_polygons(rectified, path)
        overlaps += [a.intersection(b).area / area for a, b in itertools.pairwise(polygons)]
        turns = np.abs([relative_pose(a, b)[2] for a, b in itertools.pairwise(path)])
        assert np.degrees(turns).max() <= 30.0 + 1e-9
    overlaps_arr = np.array(overlaps)
    # The paper's protocol leaves at least a quarter; the aliased presets' hard steps less.
    hard = preset.path.low_overlap_probability > 0
    assert overlaps_arr.min() >= (preset.path.low_overlap[0] - 0.02 if hard else 0.25)
    low, high = preset.path.overlap  # the paper's 30-45 %, or a video's 80-90 %
    assert np.mean(overlaps_arr <= high + 0.05) >= 0.95
    assert np.mean(overlaps_arr >= low - 0.05) >= 0.9
    starts = np.array([path[0] for path in scene.paths])
    assert np.ptp(starts[:, 0]) < 0.15
    assert np.ptp(starts[:, 1]) < 0.15
    assert np.degrees(np.ptp(starts[:, 2])) < 10


def test_paper_preset_sessions_revisit_each_other() -> None:
    preset = PRESETS["paper"]
    assert len(preset.frames) == 5
    assert all(225 <= n <= 249 for n in preset.frames)
    scene = Scene(preset, 0)
    footprint = scene.camera.footprint()
    area = gtslam.overlap_area(footprint, footprint)
    polygons = [transform_polygons(footprint, path) for path in scene.paths]
    for k in range(1, len(polygons)):
        best = np.array([gtslam.overlap_areas(p, polygons[0]).max() for p in polygons[k]])
        assert np.mean(best > 0.25 * area) > 0.9  # most frames revisit session 0's floor
    late = [
        gtslam.overlap_areas(p, polygons[0][: max(0, i - 30)]) for i, p in enumerate(polygons[0])
    ]
    loops = sum(1 for areas in late if areas.size and areas.max() > 0.25 * area)
    assert loops > len(polygons[0]) / 3  # and areas come back within a session


# --- floor and its changes ---------------------------------------------------------------------


def test_floor_maps_texels_to_the_world() -> None:
    floor = make_floor(0.3, 0.2, 0.001, np.random.default_rng(0))
    assert floor.texels.shape == (200, 300, 3)
    assert floor.relief.shape == (200, 300)
    assert floor.bounds_m == pytest.approx(floor_bounds(0.3, 0.2, 0.001))
    assert floor.bounds_m == pytest.approx((-0.15, -0.1, 0.15, 0.1))
    np.testing.assert_allclose(floor.world_from_texel() @ floor.texel_from_world(), np.eye(3))
    centre = floor.world_from_texel() @ [0, 0, 1]
    assert centre[:2] == pytest.approx((-0.15 + 0.0005, -0.1 + 0.0005))


@pytest.mark.parametrize(("style", "ceiling"), [("carpet", 0.25), ("gravel", 0.45)])
def test_floor_has_structure_at_every_scale_and_never_repeats(style: str, ceiling: float) -> None:
    floor = make_floor(1.4, 1.0, 0.0007, np.random.default_rng(3), style=style)
    gray = cv2.cvtColor(floor.texels, cv2.COLOR_BGR2GRAY).astype(np.float32)
    # Power from the texel scale up to decimetres.
    for factor in (1, 4, 16, 64):
        coarse = cv2.resize(gray, None, fx=1 / factor, fy=1 / factor, interpolation=cv2.INTER_AREA)
        assert np.abs(np.diff(coarse, axis=1)).mean() > 1.0, factor
    # A patch matches only where it was cut from, at full and at reduced resolution (a quilted
    # photo repeats its stones, but rotated, scaled and with unique grain on top).
    quarter = cv2.resize(gray, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    for image, size in ((gray, 96), (quarter, 64)):
        patch = image[size : 2 * size, size : 2 * size]
        scores = cv2.matchTemplate(image, patch, cv2.TM_CCOEFF_NORMED)
        assert scores[size, size] == pytest.approx(1.0, abs=1e-4)
        scores[: 2 * size, : 2 * size] = 0.0
        assert scores.max() < ceiling


def test_bad_floor_arguments_are_rejected() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown floor style 'lava'"):
        make_floor(0.1, 0.1, 0.001, rng, style="lava")
    with pytest.raises(ValueError, match="must be positive"):
        make_floor(0.1, 0.1, 0.0, rng)
    with pytest.raises(ValueError, match="must be positive"):
        make_floor(0.0, 0.1, 0.001, rng)


def test_colour_histograms_drift_from_session_0(tiny_root: Path) -> None:
    def kl(p: NDArray[np.float64], q: NDArray[np.float64]) -> float:
        both = (p > 0) & (q > 0)  # the authors' KLD skips empty bins
        return float(np.sum(p[both] * np.log(p[both] / q[both])))

    def histogram(image: NDArray[np.uint8]) -> NDArray[np.float64]:
        return np.stack([np.bincount(image[..., c].ravel(), minlength=256) for c in range(3)])

    sessions = Dataset.open(tiny_root).sessions
    baseline = sum(histogram(f.image()) for f in sessions[0])
    baseline = baseline / baseline.sum(axis=1, keepdims=True)
    means = []
    for session in sessions:
        scores = []
        for frame in session:
            h = histogram(frame.image())
            h = h / h.sum(axis=1, keepdims=True)
            scores.append(np.mean([kl(h[c], baseline[c]) for c in range(3)]))
        means.append(np.mean(scores))
    assert all(b > a for a, b in itertools.pairwise(means)), means
    assert means[-1] > 3 * means[0], means


def test_tape_accumulates_over_most_of_the_floor() -> None:
    preset = PRESETS["tiny"]
    scene = Scene(preset, 5)
    base = scene.floor(0).texels.astype(np.int16)  # session 0 has no tape
    covered = []
    previous = np.zeros(base.shape[:2], bool)
    for session in range(1, len(preset.frames)):
        changed = np.abs(scene.floor(session).texels - base).sum(axis=2) > 30
        if previous.any():  # old tape stays (but for a few texels re-covered alike)
            assert np.mean(changed[previous]) > 0.97
        covered.append(float(changed.mean()))
        previous = changed
    assert covered == sorted(covered)
    assert covered[-1] > 0.5
    np.testing.assert_allclose(covered, preset.coverage[1:], atol=0.12)


# --- rendering geometry ------------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(
    pitch=st.floats(-3, 3),
    roll=st.floats(-3, 3),
    yaw=st.floats(-180, 180),
    pose=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi)),
    u=st.floats(0, 1265),
    v=st.floats(0, 710),
)
def test_homography_inverts_rusts_ray_plane_projection(
    pitch: float, roll: float, yaw: float, pose: tuple[float, float, float], u: float, v: float
) -> None:
    rig = Rig(1266, 711, (918.6, 919.9), (1.3, -1.9), 0.72, 0.1, -0.02, pitch, roll, yaw)
    camera = rig.camera()
    robot = ground_points(np.array([[u, v]]), camera.K, camera.T_RC)[0]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = (c * robot[0] - s * robot[1] + pose[0], s * robot[0] + c * robot[1] + pose[1], 1.0)
    pixel = pixel_from_world(camera, pose) @ world
    assert pixel[:2] / pixel[2] == pytest.approx((u, v), abs=1e-6)


def test_rendered_marker_appears_where_ground_points_says() -> None:
    """Dark dots drawn on a grey floor show up in the image at the pixels that Rust's
    ray-plane projection maps back onto them, to within a tenth of a pixel."""
    camera = PAPER_RIG.camera()
    texel, sigma = 0.0007, 0.002
    rows, cols = 2000, 2400
    origin = (-0.84 + 0.06, -0.7 - 0.03)
    pose = (0.06, -0.03, 0.35)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    in_robot = [(dx, dy) for dx in (-0.15, 0.05, 0.28) for dy in (-0.42, 0.0, 0.4)]
    markers = np.array([(c * x - s * y + pose[0], s * x + c * y + pose[1]) for x, y in in_robot])
    gray = np.full((rows, cols), 200.0)
    for mx, my in markers:
        col, row = round((mx - origin[0]) / texel), round((my - origin[1]) / texel)
        r0, c0 = row - 20, col - 20
        x = origin[0] + (np.arange(c0, c0 + 41) + 0.5) * texel - mx
        y = origin[1] + (np.arange(r0, r0 + 41) + 0.5) * texel - my
        dot = np.exp(-(x[None, :] ** 2 + y[:, None] ** 2) / (2 * sigma**2))
        gray[r0 : r0 + 41, c0 : c0 + 41] -= 180 * dot
    floor = Floor(
        texels=np.repeat(gray.astype(np.uint8)[..., None], 3, axis=2),
        relief=np.zeros((rows, cols), np.int8),
        gloss=np.zeros((rows, cols), np.uint8),
        texel_m=texel,
        origin_m=origin,
    )
    image = Renderer(camera, texel, photometry=None).render(floor, pose)
    weight = np.clip(200.0 - cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), 0, None)
    count, labels = cv2.connectedComponents((weight > 20).astype(np.uint8))
    assert count - 1 == len(markers)
    vv, uu = np.mgrid[: camera.height, : camera.width]
    centroids = []
    for label in range(1, count):
        w = weight * (labels == label)
        centroids.append(((w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()))
    robot = ground_points(np.array(centroids), camera.K, camera.T_RC)
    world = robot @ np.array([[c, s], [-s, c]]) + pose[:2]
    ground_pixel_m = camera.height_m / camera.K[0, 0]
    errors = [np.min(np.linalg.norm(markers - point, axis=1)) for point in world]
    assert max(errors) < 0.1 * ground_pixel_m  # a tenth of a pixel


def test_glossy_floor_mirrors_the_ceiling_lights() -> None:
    rig = PRESETS["tiny"].rig
    camera = rig.camera()
    shape = (1200, 1400)
    floor = Floor(
        texels=np.full((*shape, 3), 90, np.uint8),
        relief=np.zeros(shape, np.int8),
        gloss=np.zeros(shape, np.uint8),
        texel_m=0.002,
        origin_m=(-1.4, -1.2),
    )
    lights = CeilingMap(Ceiling(), camera, floor.bounds_m)
    plain, lit = Renderer(camera, 0.002), Renderer(camera, 0.002, ceiling=lights)
    pose = (0.1, 0.2, 0.3)
    matte = lit.render(floor, pose, np.random.default_rng(1))
    assert np.array_equal(matte, plain.render(floor, pose, np.random.default_rng(1)))
    floor.gloss[...] = 255
    glossy = lit.render(floor, pose, np.random.default_rng(1)).astype(int) - matte
    assert glossy.max() > 60  # a panel's reflection
    assert np.mean(glossy > 30) > 0.05
    assert np.mean(np.abs(glossy) < 15) > 0.5  # and the dark ceiling between panels


def test_orb_odometry_recovers_the_ground_truth_motion() -> None:
    """The issue's geometry check on full-size frames of the small preset: ORB matches between
    successive frames, projected by exact ray-plane intersection and fitted with RANSAC (5 mm),
    agree with the ground-truth relative pose to < 1 mm and < 0.05 deg, before and after the
    floor is taped."""
    scene = Scene(PRESETS["small"], 0)
    camera = scene.camera
    orb = cv2.ORB_create(**ORB_PARAMS)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    for session in (0, 2):
        frames = scene.frames(session)
        previous = None
        for _ in range(4):
            image, pose = next(frames)
            keypoints, descriptors = orb.detectAndCompute(
                cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None
            )
            pixels = np.array([k.pt for k in keypoints], np.float64)
            if previous is not None:
                pixels_prev, descriptors_prev, pose_prev = previous
                matches = [
                    pair[0]
                    for pair in matcher.knnMatch(descriptors_prev, descriptors, k=2)
                    if len(pair) == 2 and pair[0].distance < 0.5 * pair[1].distance
                ]
                assert len(matches) >= 30
                points_prev = ground_points(
                    pixels_prev[[m.queryIdx for m in matches]], camera.K, camera.T_RC
                )
                points = ground_points(pixels[[m.trainIdx for m in matches]], camera.K, camera.T_RC)
                estimate = gtslam.estimate_transform(
                    points_prev, points, loss="cauchy", sigma_m=0.005, c=1.0, init="ransac"
                )
                truth = relative_pose(np.array(pose_prev), np.array(pose))
                error = np.array(estimate.pose) - truth
                assert math.hypot(error[0], error[1]) < 0.001
                assert abs(math.degrees(error[2])) < 0.05
            previous = (pixels, descriptors, pose)
