"""Floor mosaics and the change map (docs/method.md §16): the grid's geometry, the mosaic of a
tiny synthetic set against the floor it was rendered from, the change map against the
generator's change masks, and ``gtslam mosaic``'s command line."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam.cli import main
from gtslam.dataset import Dataset
from gtslam.errors import DatasetError
from gtslam.mosaic import (
    Mosaic,
    MosaicGrid,
    build_mosaic,
    compare_mosaics,
    footprints,
    read_poses,
    snapped_extent,
)
from gtslam.synthetic import Scene, change_masks
from gtslam.synthetic.presets import PRESETS
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

#: The mosaics' pixel [mm]: the tiny floor's texel, so the reference needs no resampling.
MM_PER_PX = 2.0
#: NCC of the mosaic at ground-truth poses against the floor it was rendered from, measured on
#: the tiny preset (seeds 0-2): 0.88-0.89 for the bare carpet of session 0 and 0.91-0.96 for
#: the taped sessions (the images carry glare, vignetting, blur and sensor noise). Moving every
#: pose 1 cm in a random direction and turning it by 1° takes session 0 to 0.22-0.26 (the
#: taped sessions keep 0.62-0.82: tape is large and smooth), so the test uses session 0.
NCC_AT_TRUTH = 0.8


def truth(dataset: Dataset) -> dict[int, NDArray[np.float64]]:
    return {s.session: s.poses() for s in dataset.sessions}


def floor_on_grid(
    texels: NDArray[np.uint8], origin_m: tuple[float, float], texel_m: float, grid: MosaicGrid
) -> NDArray[np.uint8]:
    """Floor texels (rows growing with world y from ``origin_m``) looked up at the grid's pixel
    centres (bilinear)."""
    x0, y0 = origin_m
    columns = (grid.x_m() - x0) / texel_m - 0.5
    rows = (grid.y_m() - y0) / texel_m - 0.5
    map_x, map_y = np.meshgrid(columns.astype(np.float32), rows.astype(np.float32))
    return np.asarray(cv2.remap(texels, map_x, map_y, cv2.INTER_LINEAR))


def ncc(mosaic: Mosaic, reference: NDArray[np.uint8]) -> float:
    """Normalised cross-correlation of the gray mosaic and reference where it is well covered."""
    where = mosaic.weight > 0.2
    a = cv2.cvtColor(mosaic.image, cv2.COLOR_BGR2GRAY)[where].astype(np.float64)
    b = cv2.cvtColor(reference, cv2.COLOR_BGR2GRAY)[where].astype(np.float64)
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum()))


@pytest.fixture(scope="module")
def session_grid(tiny_dataset: Dataset) -> MosaicGrid:
    poses = np.vstack(list(truth(tiny_dataset).values()))
    return MosaicGrid.for_points(footprints(tiny_dataset.camera, poses), MM_PER_PX)


# --- the grid -------------------------------------------------------------------------------


def test_grid_pixel_centres_are_multiples_of_the_pixel() -> None:
    grid = MosaicGrid.from_extent((-1.0, -0.5, 2.0, 1.5), 1.0)
    assert grid.shape == (2000, 3000)
    assert grid.x_m()[0] == pytest.approx(-1.0)
    assert grid.x_m()[-1] == pytest.approx(1.999)
    assert grid.y_m()[0] == pytest.approx(1.499)
    assert grid.y_m()[-1] == pytest.approx(-0.5)
    assert np.allclose(grid.x_m() / grid.pixel_m, np.round(grid.x_m() / grid.pixel_m))
    assert grid.bounds_m == pytest.approx((-1.0005, -0.5005, 1.9995, 1.4995))


def test_snapped_extent_rounds_outwards_to_whole_metres() -> None:
    points = np.array([[0.2, -0.1], [2.5, 1.0], [np.nan, 7.0]])
    assert snapped_extent(points) == (0.0, -1.0, 3.0, 1.0)
    assert snapped_extent([[1.0, 1.0]]) == (1.0, 1.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="no finite floor point"):
        snapped_extent([[np.nan, np.nan]])


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(0.5, 5.0),
    st.floats(0.01, 3.0),
    st.floats(0.01, 3.0),
)
def test_grid_maps_round_trip_and_agree(
    x: float, y: float, mm_per_px: float, width: float, height: float
) -> None:
    grid = MosaicGrid.from_extent((x, y, x + width, y + height), mm_per_px)
    points = np.array([[x, y], [x + width / 2, y + height / 3]])
    pixels = grid.pixels_of(points)
    homogeneous = np.column_stack([pixels, np.ones(2)]) @ grid.world_from_pixel().T
    assert np.allclose(homogeneous[:, :2], points, atol=1e-9)
    matrix = np.column_stack([points, np.ones(2)]) @ grid.pixel_from_world().T
    assert np.allclose(matrix[:, :2], pixels, atol=1e-6)
    # Every centre lies inside the extent, and the first/last ones within a pixel of its edges.
    assert grid.x_m()[0] >= x - 1e-9
    assert grid.x_m()[-1] < x + width + 1e-9
    assert grid.x_m()[0] - x < grid.pixel_m + 1e-9


def test_grid_refusals() -> None:
    with pytest.raises(ValueError, match="x_min < x_max"):
        MosaicGrid.from_extent((1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="four finite numbers"):
        MosaicGrid.from_extent((0.0, 0.0, np.nan, 1.0))
    with pytest.raises(ValueError, match="positive number of millimetres"):
        MosaicGrid.from_extent((0.0, 0.0, 1.0, 1.0), 0.0)
    with pytest.raises(ValueError, match="--mm-per-px"):
        MosaicGrid.from_extent((0.0, 0.0, 100.0, 100.0), 0.5)


# --- the mosaic against the floor it was rendered from -----------------------------------------


def test_mosaic_at_truth_matches_the_floor_and_perturbed_poses_do_not(
    tiny_dataset: Dataset, session_grid: MosaicGrid
) -> None:
    poses = truth(tiny_dataset)
    floor = Scene(PRESETS["tiny"], 0).floor(0)
    reference = floor_on_grid(floor.texels, floor.origin_m, floor.texel_m, session_grid)
    mosaic = build_mosaic(tiny_dataset, poses, session_grid, [0])
    assert mosaic.frames == len(tiny_dataset.session(0))
    assert ncc(mosaic, reference) > NCC_AT_TRUTH
    rng = np.random.default_rng(5)
    angle = rng.uniform(0, 2 * math.pi, len(poses[0]))
    offsets = np.column_stack(
        [
            0.01 * np.cos(angle),
            0.01 * np.sin(angle),
            np.deg2rad(rng.choice([-1.0, 1.0], len(angle))),
        ]
    )
    perturbed = build_mosaic(tiny_dataset, {0: poses[0] + offsets}, session_grid, [0])
    assert ncc(perturbed, reference) < NCC_AT_TRUTH
    # The last session's mosaic matches the floor with its tape (painted in session order).
    floor = Scene(PRESETS["tiny"], 0).floor(2)
    reference = floor_on_grid(floor.texels, floor.origin_m, floor.texel_m, session_grid)
    assert ncc(build_mosaic(tiny_dataset, poses, session_grid, [2]), reference) > NCC_AT_TRUTH


def test_mosaic_skips_frames_without_a_pose_and_is_black_where_uncovered(
    tiny_dataset: Dataset, session_grid: MosaicGrid
) -> None:
    poses = truth(tiny_dataset)[0].copy()
    poses[3:] = np.nan
    mosaic = build_mosaic(tiny_dataset, {0: poses}, session_grid, [0])
    assert mosaic.frames == 3
    assert (mosaic.image[~mosaic.covered] == 0).all()
    assert 0 < mosaic.covered.mean() < 0.5
    # Every covered pixel's centre lies inside one of the three images' floor outlines.
    outlines = footprints(tiny_dataset.camera, poses[:3])
    inside = np.zeros(session_grid.shape, np.uint8)
    for outline in session_grid.pixels_of(outlines):
        cv2.fillPoly(inside, [np.round(outline * 16).astype(np.int32)], 1, shift=4)
    grown = cv2.dilate(inside, np.ones((3, 3), np.uint8))
    assert (grown[mosaic.covered] == 1).all()


def test_mosaic_does_not_depend_on_the_tiling(
    tiny_dataset: Dataset, session_grid: MosaicGrid
) -> None:
    poses = truth(tiny_dataset)
    whole = build_mosaic(tiny_dataset, poses, session_grid, [1], tile_px=4096)
    tiled = build_mosaic(tiny_dataset, poses, session_grid, [1], tile_px=97)
    assert np.array_equal(whole.image, tiled.image)
    assert np.allclose(whole.weight, tiled.weight)


def test_mosaic_refusals(tiny_dataset: Dataset) -> None:
    poses = truth(tiny_dataset)
    with pytest.raises(ValueError, match="no poses for session 1"):
        build_mosaic(tiny_dataset, {0: poses[0]}, sessions=[1])
    with pytest.raises(ValueError, match=r"must be \(12, 3\)"):
        build_mosaic(tiny_dataset, {0: poses[0][:5]})
    with pytest.raises(ValueError, match="has a pose"):
        build_mosaic(tiny_dataset, {0: np.full_like(poses[0], np.nan)})


# --- the change map against the generator's masks ----------------------------------------------


def test_change_map_finds_the_tape_laid_between_sessions(
    tiny_dataset: Dataset, session_grid: MosaicGrid
) -> None:
    poses = truth(tiny_dataset)
    before = build_mosaic(tiny_dataset, poses, session_grid, [0])
    after = build_mosaic(tiny_dataset, poses, session_grid, [1])
    change = compare_mosaics(before, after)
    masks = change_masks("tiny", 0)
    new = masks[1]

    def on_grid(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        return (
            floor_on_grid(mask.astype(np.uint8) * 255, new.origin_m, new.texel_m, session_grid)
            > 127
        )

    tape, changed = on_grid(new.tape), on_grid(new.changed)
    compared = change.common
    assert compared.mean() > 0.2
    assert tape[compared].mean() > 0.05
    found = change.mask & compared
    precision = (found & changed).sum() / found.sum()
    recall = (found & tape).sum() / (tape & compared).sum()
    # Measured on seeds 0-2, sessions 0 → 1, 1 → 2 and 0 → 2: precision 0.95-1.0, recall 0.95-1.0.
    assert precision >= 0.8, precision
    assert recall >= 0.8, recall
    # The same session against itself changed nowhere.
    assert not compare_mosaics(before, before).mask.any()


def test_change_masks_cover_only_new_changes() -> None:
    masks = change_masks("tiny", 0)
    assert [m.session for m in masks] == [0, 1, 2]
    assert not masks[0].changed.any()  # the first session has no tape (coverage 0)
    assert masks[1].tape.any()
    assert masks[2].tape.any()
    assert not (masks[1].tape & masks[1].wear).any()
    with pytest.raises(ValueError, match="unknown preset"):
        change_masks("nope")


def test_compare_refuses_different_grids(tiny_dataset: Dataset, session_grid: MosaicGrid) -> None:
    poses = truth(tiny_dataset)
    a = build_mosaic(tiny_dataset, poses, session_grid, [0])
    b = build_mosaic(tiny_dataset, poses, sessions=[0], mm_per_px=4.0)
    with pytest.raises(ValueError, match="share one grid"):
        compare_mosaics(a, b)
    with pytest.raises(ValueError, match="threshold_dn must be a positive"):
        compare_mosaics(a, a, threshold_dn=-1)


# --- poses files and the command line -------------------------------------------------------


def write_poses(path: Path, dataset: Dataset, rows: dict[int, NDArray[np.float64]]) -> Path:
    lines = ["session,frame,x,y,theta"]
    for session, poses in rows.items():
        lines += [f"{session},{i},{x},{y},{t}" for i, (x, y, t) in enumerate(poses.tolist())]
    path.write_text("\n".join(lines) + "\n", "utf-8")
    return path


def test_read_poses_round_trips_and_names_problems(tiny_dataset: Dataset, tmp_path: Path) -> None:
    poses = truth(tiny_dataset)
    poses[0][2] = np.nan
    source = write_poses(tmp_path / "poses.csv", tiny_dataset, poses)
    read = read_poses(source, tiny_dataset)
    assert sorted(read) == [0, 1, 2]
    assert np.array_equal(read[1], poses[1])
    assert np.isnan(read[0][2]).all()
    assert np.isfinite(read[0][3]).all()
    cases = {
        "session,frame,x,y\n0,0,1,2\n": "no column theta",
        "session,frame,x,y,theta\n0,0,1,2,zz\n": r"poses.csv:2: theta 'zz' is not a number",
        "session,frame,x,y,theta\n0,0,1,2,inf\n": "theta is infinite",
        "session,frame,x,y,theta\n9,0,1,2,3\n": "session 9 is not in the dataset",
        "session,frame,x,y,theta\n0,0,1,2,3\n": "a mosaic needs one row per frame",
        "session,frame,x,y,theta\n0,0,1,2,3\n0,0,1,2,3\n": "listed twice",
        "": "empty",
    }
    for text, message in cases.items():
        (tmp_path / "poses.csv").write_text(text, "utf-8")
        with pytest.raises(DatasetError, match=message):
            read_poses(tmp_path / "poses.csv", tiny_dataset)
    with pytest.raises(DatasetError, match="does not exist"):
        read_poses(tmp_path / "missing.csv", tiny_dataset)


def test_cli_mosaic_and_compare(tiny_dataset: Dataset, tmp_path: Path) -> None:
    source = write_poses(tmp_path / "poses_final.csv", tiny_dataset, truth(tiny_dataset))
    out = tmp_path / "floor.png"
    common = [str(tiny_dataset.root), "--poses", str(source), "--no-progress"]
    assert main(["mosaic", *common, "--out", str(out), "--mm-per-px", "4"]) == 0
    image = cv2.imread(str(out))
    grid = MosaicGrid.for_points(
        footprints(tiny_dataset.camera, np.vstack(list(truth(tiny_dataset).values()))), 4.0
    )
    assert image.shape[:2] == grid.shape
    args = ["--out", str(tmp_path / "s1.png"), "--session", "1", "--extent", "0,0,1,1"]
    assert main(["mosaic", *common, *args]) == 0
    assert cv2.imread(str(tmp_path / "s1.png")).shape[:2] == (1000, 1000)
    compare = tmp_path / "change.png"
    assert main(["mosaic", *common, "--out", str(compare), "--compare", "0", "2"]) == 0
    mask = cv2.imread(str(tmp_path / "change_mask.png"), cv2.IMREAD_GRAYSCALE)
    assert compare.stat().st_size > 10_000
    assert (mask == 255).any()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--compare", "1", "1"], "two different sessions"),
        (["--session", "7"], "no session 7"),
        (["--extent", "0,0,0,1"], "is empty"),
        (["--mm-per-px", "0.01"], "--mm-per-px"),
    ],
)
def test_cli_mosaic_refusals(
    tiny_dataset: Dataset,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
    extra: list[str],
    message: str,
) -> None:
    source = write_poses(tmp_path / "poses_final.csv", tiny_dataset, truth(tiny_dataset))
    out = tmp_path / "floor.png"
    argv = ["mosaic", str(tiny_dataset.root), "--poses", str(source), "--out", str(out), *extra]
    try:
        code = main([*argv, "--no-progress"])
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    assert code != 0
    assert message in capsys.readouterr().err + caplog.text
    assert not out.exists()
