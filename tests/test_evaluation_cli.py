"""``gtslam demo`` and ``gtslam evaluate`` end to end on the tiny preset (every artefact and its
content) and, with the ``small`` marker, ``evaluate`` on the small preset."""

from __future__ import annotations

import json
import math
import re
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
from evo.tools import file_interface
from gtslam import Dataset
from gtslam.cli import main
from gtslam.evaluation import paths
from gtslam.evaluation.loops import LABEL_COLUMNS
from gtslam.evaluation.rundata import read_columns
from gtslam.evaluation.timing import TIMING_COLUMNS
from gtslam.evaluation.wear import GRID_COLUMNS
from gtslam.methods import METHODS
from gtslam.runner import LOOP_COLUMNS
from shapely.geometry import Polygon
from test_evaluation import evo_rmse

RUN_FILES = ("poses.csv", "poses_final.csv", "loops.csv", "times.csv", "config.toml")
TIMED = ("kld", "odometry")


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def assert_figure(path: Path) -> None:
    assert path.is_file(), path
    width, height = png_size(path)
    assert 300 <= width <= 4000, (path, width)
    assert 250 <= height <= 3000, (path, height)
    assert path.stat().st_size > 5_000  # something was drawn


@pytest.fixture(scope="module")
def report(tiny_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``gtslam demo`` on the tiny preset (a DIR/data that exists is used as it is): every
    method in the default profile, in two worker processes, two timed methods."""
    out = tmp_path_factory.mktemp("demo")
    (out / "data").symlink_to(tiny_dataset.root, target_is_directory=True)
    argv = ["demo", "--out", str(out), "--jobs", "2", "--timing-methods", ",".join(TIMED)]
    assert main([*argv, "--timing-repeats", "2", "--no-progress"]) == 0
    return out / "report"


def _truth(dataset: Dataset) -> dict[int, np.ndarray]:
    return {s.session: s.poses() for s in dataset.sessions}


def test_every_run_directory(report: Path, tiny_dataset: Dataset) -> None:
    frames = tiny_dataset.frame_count
    for method in METHODS:
        directory = report / method
        for name in (*RUN_FILES, "frames.csv"):
            assert (directory / name).is_file(), directory / name
        for name in ("poses.csv", "poses_final.csv", "times.csv", "frames.csv"):
            assert len(read_columns(directory / name)["frame"]) == frames
        for session in tiny_dataset.sessions:
            assert (directory / f"poses_s{session.session}.tum").is_file()
        assert_figure(report / paths.maps_png(method))
    assert_figure(report / paths.GROUND_TRUTH_PNG)


def test_metrics_json_matches_table_and_evo(report: Path, tiny_dataset: Dataset) -> None:
    document = json.loads((report / paths.METRICS_JSON).read_text())
    assert set(document) == {
        "priors",
        "position_rmse_m",
        "orientation_rmse_deg",
        "located",
        "per_session",
        "final_graph",
        "odometry_steps",
    }
    assert list(document["position_rmse_m"]) == list(METHODS)
    truth = _truth(tiny_dataset)
    sessions = [str(s) for s in truth]
    for method in METHODS:
        estimates = {
            s: file_interface.read_tum_trajectory_file(report / method / f"poses_s{s}.tum")
            for s in truth
        }
        # evo reads the TUM files (the located frames, by index): APE without alignment,
        # pooled over all sessions
        located = {s: t.timestamps.astype(int) for s, t in estimates.items()}
        planar = {
            s: np.column_stack(
                [
                    t.positions_xyz[:, :2],
                    2 * np.arctan2(t.orientations_quat_wxyz[:, 3], t.orientations_quat_wxyz[:, 0]),
                ]
            )
            for s, t in estimates.items()
        }
        seen = {s: truth[s][located[s]] for s in truth}
        position, orientation = evo_rmse(planar, seen)
        assert document["position_rmse_m"][method] == pytest.approx(position, rel=1e-9)
        assert document["orientation_rmse_deg"][method] == pytest.approx(orientation, rel=1e-9)
        assert list(document["per_session"][method]) == sessions
        for s in truth:
            one = evo_rmse({s: planar[s]}, {s: seen[s]})
            got = document["per_session"][method][str(s)]
            assert (got["position_rmse_m"], got["orientation_rmse_deg"]) == pytest.approx(one)
        final = read_columns(report / method / "poses_final.csv")
        assert document["final_graph"][method]["position_rmse_m"] >= 0
        assert len(final["x"]) == tiny_dataset.frame_count
        assert document["located"][method] == pytest.approx(np.isfinite(final["x"]).mean())

    table = (report / paths.TABLE_MD).read_text().splitlines()
    assert len(table) == 2 + len(METHODS)
    for method, line in zip(tuple(METHODS), table[2:], strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert float(cells[1]) == round(document["position_rmse_m"][method], 4)
        assert float(cells[2]) == round(document["orientation_rmse_deg"][method], 3)
        assert float(cells[3]) == round(100 * document["located"][method], 1)
        assert cells[4] == document["priors"][method] == "every"  # the dataset has ground truth
        pairs = [tuple(map(float, c.split(" / "))) for c in cells[5:]]
        expected = [document["per_session"][method][s] for s in sessions]
        expected.append(document["final_graph"][method])
        assert pairs == [
            (round(e["position_rmse_m"], 4), round(e["orientation_rmse_deg"], 3)) for e in expected
        ]


def test_odometry_steps_are_counted_against_the_truth(report: Path, tiny_dataset: Dataset) -> None:
    """metrics.json's odometry steps, recomputed from each run's frames.csv with GTSAM's
    Pose2.between as the reference; the report shows them."""
    import gtsam

    document = json.loads((report / paths.METRICS_JSON).read_text())
    truth = _truth(tiny_dataset)
    for method in METHODS:
        frames = read_columns(report / method / "frames.csv")
        accepted = wrong = right = 0
        worst_m = worst_deg = 0.0
        for row in range(len(frames["frame"])):
            source = int(frames["step_from"][row])
            if source < 0:
                continue
            poses = truth[int(frames["session"][row])]
            index = int(frames["frame"][row])
            true = gtsam.Pose2(*poses[source]).between(gtsam.Pose2(*poses[index]))
            step = gtsam.Pose2(*(frames[k][row] for k in ("step_x", "step_y", "step_theta")))
            error = true.between(step)
            off = math.hypot(error.x(), error.y()) > 0.01 or abs(math.degrees(error.theta())) > 1
            worst_m = max(worst_m, math.hypot(error.x(), error.y()))
            worst_deg = max(worst_deg, abs(math.degrees(error.theta())))
            accepted += 1
            wrong += off
            right += (not off) and source == index - 1
        steps = sum(len(session) - 1 for session in tiny_dataset.sessions)
        got = document["odometry_steps"][method]
        assert (got["steps"], got["accepted"], got["wrong"]) == (steps, accepted, wrong)
        assert got["true_accepted"] == right
        assert got["true_accepted_fraction"] == pytest.approx(right / steps)
        # no gross step: tiny's coarse images leave one step 1.05 deg off (13 inliers), none
        # is off by centimetres or degrees as an aliased fit would be
        assert worst_m < 0.01
        assert worst_deg < 2.0
    assert (
        "| successive steps | accepted steps | wrong accepted |"
        in (report / paths.REPORT_MD).read_text()
    )


def test_labelled_loops_and_confusion(report: Path, tiny_dataset: Dataset) -> None:
    summary = json.loads((report / paths.LOOPS_JSON).read_text())
    area = Polygon(tiny_dataset.camera.footprint()).area
    for method in METHODS:
        with (report / method / "loops.csv").open() as handle:
            assert tuple(handle.readline().strip().split(",")) == (*LOOP_COLUMNS, *LABEL_COLUMNS)
        loops = read_columns(report / method / "loops.csv")
        entry = summary[method]
        count = len(loops["frame"])
        assert entry["candidates"] == count
        assert entry["accepted"] == int(loops["accepted"].sum())
        assert np.array(entry["confusion"]).sum() == count
        assert set(loops["true_loop"]) <= {0, 1}
        np.testing.assert_array_equal(loops["true_loop"], loops["true_overlap_m2"] > 0)
        assert (loops["true_overlap_m2"] >= 0).all()
        assert (loops["true_overlap_m2"] <= area * (1 + 1e-9)).all()
        estimated = np.isfinite(loops["x"])
        np.testing.assert_array_equal(np.isfinite(loops["err_m"]), estimated)
        assert (loops["err_deg"][estimated] <= 180).all()
        assert np.array(entry["session_matrix"]).sum() == entry["accepted"]
        # Each accepted loop has its final weight in the graph; the others have none.
        accepted = loops["accepted"].astype(bool)
        weights = loops["weight"]
        assert (np.isfinite(weights) <= accepted).all()
        assert ((weights[np.isfinite(weights)] >= 0) & (weights[np.isfinite(weights)] <= 1)).all()
        false = accepted & (
            (loops["true_loop"] == 0) | (loops["err_m"] > 0.01) | (loops["err_deg"] > 1.0)
        )
        assert entry["false_accepted"] == int(false.sum())
        assert entry["false_accepted_weight_under_0.1"] == int((weights[false] < 0.1).sum())
        if method == "odometry":
            assert count == 0
            continue
        assert_figure(report / paths.session_loops_png(method))
        if method.startswith("kld"):
            population = int(np.isfinite(loops["log10_lambda_max"]).sum())
            for matrix in entry["authors"].values():
                assert np.array(matrix).sum() == population
            assert_figure(report / paths.kld_vs_original_png(method))
            assert_figure(report / paths.position_error_png(method))
    assert_figure(report / paths.CONFUSION_PNG)


def test_wear_maps(report: Path, tiny_dataset: Dataset) -> None:
    for method in ("kld", "kld-gray", "kld-overlap"):
        assert_figure(report / paths.kld_heatmap_png(method))
        assert_figure(report / paths.floor_wear_png(method))
        with (report / paths.floor_wear_csv(method)).open() as handle:
            assert tuple(handle.readline().strip().split(",")) == GRID_COLUMNS
        cells = read_columns(report / paths.floor_wear_csv(method))
        kld = read_columns(report / method / "frames.csv")
        later = kld["session"] != tiny_dataset.sessions[0].session
        # the heat map places a frame at its end-of-session estimate: located ones only
        snapshot = read_columns(report / method / "poses.csv")
        placed = later & np.isfinite(snapshot["x"])
        assert cells["frames"].sum() == np.isfinite(kld["kld"][placed]).sum()
        np.testing.assert_allclose(cells["x_max_m"] - cells["x_min_m"], 0.25)
        np.testing.assert_allclose(cells["y_max_m"] - cells["y_min_m"], 0.25)
        assert (cells["mean_kld"] >= 0).all()
        assert (cells["mean_kld"] <= cells["max_kld"]).all()
        assert (kld["kld"][~later] == 0).all()


def test_timing_profile(report: Path, tiny_dataset: Dataset) -> None:
    timing = read_columns(report / paths.TIMING_CSV)
    assert tuple(timing) == TIMING_COLUMNS
    frames = tiny_dataset.frame_count
    assert len(timing["mean_s"]) == len(TIMED) * 2 * frames
    assert (timing["mean_s"] > 0).all()
    assert (timing["mean_s"] < 10).all()
    assert (timing["repeats"] == 2).all()
    assert_figure(report / paths.TIMING_PNG)


def test_report_links_every_figure(report: Path) -> None:
    text = (report / paths.REPORT_MD).read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(links) >= 1 + 2 * len(METHODS)
    for link in links:
        assert (report / link).is_file(), link
    assert (report / paths.TABLE_MD).read_text() in text
    assert "## Timing" in text
    assert "## Floor wear" in text


def test_report_has_the_mosaics_and_the_change_map(report: Path, tiny_dataset: Dataset) -> None:
    text = (report / paths.REPORT_MD).read_text()
    assert "## Floor mosaics" in text
    assert_figure(report / paths.MOSAICS_PNG)
    assert_figure(report / paths.CHANGE_PNG)
    placed = {int(s): int(n) for s, n in re.findall(r"\[session (\d+)\]\([^)]+\) \((\d+) of", text)}
    assert placed[0] == len(tiny_dataset.session(0))  # the first session builds the map
    shape = None
    for session, images in placed.items():
        mosaic = cv2.imread(str(report / paths.mosaic_png(session)))
        assert mosaic is not None
        shape = shape or mosaic.shape
        assert mosaic.shape == shape  # one grid for all sessions
        # A tiny image covers about 0.55 m² of the floor, 3.4 % of the 4 m x 4 m grid.
        assert (mosaic > 0).any(axis=2).mean() > 0.02 * min(images, 1)
    mask = cv2.imread(str(report / paths.CHANGE_MASK_PNG), cv2.IMREAD_GRAYSCALE)
    assert shape is not None
    assert mask.shape == shape[:2]
    changed = re.search(r"([0-9.]+) % changed", text)
    assert changed is not None
    # Tape covers 75 % of the tiny floor by its last session.
    assert float(changed.group(1)) > 20
    assert (mask == 255).any()


def test_both_profiles_and_serial_timing_reuse(tiny_dataset: Dataset, tmp_path: Path) -> None:
    argv = ["evaluate", str(tiny_dataset.root), "--out", str(tmp_path), "--methods", "kld"]
    assert main([*argv, "--profile", "both", "--timing-methods", "all", "--no-progress"]) == 0
    document = json.loads((tmp_path / paths.METRICS_JSON).read_text())
    assert list(document["position_rmse_m"]) == ["kld@default", "kld@paper"]
    timing = read_columns(tmp_path / paths.TIMING_CSV)
    for name, own in (("kld@default", "isam2"), ("kld@paper", "batch")):
        times = read_columns(tmp_path / name / "times.csv")["total_s"]
        rows = (timing["name"] == name) & (timing["backend"] == own)
        np.testing.assert_array_equal(timing["mean_s"][rows], times)  # serial runs: reused
    assert "KLD [paper]" in (tmp_path / paths.TABLE_MD).read_text()


def test_bad_arguments_are_usage_errors(tiny_dataset: Dataset, tmp_path: Path) -> None:
    base = ["evaluate", str(tiny_dataset.root), "--out", str(tmp_path)]
    for extra in (
        ["--methods", "kld,nope"],
        ["--jobs", "0"],
        ["--timing-repeats", "x"],
        ["--wear-cell", "-1"],
    ):
        with pytest.raises(SystemExit) as error:
            main([*base, *extra])
        assert error.value.code == 2


@pytest.mark.small
def test_evaluate_small_preset(small_dataset: Dataset, tmp_path: Path) -> None:
    argv = ["evaluate", str(small_dataset.root), "--out", str(tmp_path)]
    argv += ["--methods", "kld,original-single", "--jobs", "2", "--timing-methods", "none"]
    assert main([*argv, "--no-progress"]) == 0
    document = json.loads((tmp_path / paths.METRICS_JSON).read_text())
    for method in ("kld", "original-single"):
        assert 0 <= document["position_rmse_m"][method] < 1.0
        assert math.isfinite(document["orientation_rmse_deg"][method])
        assert_figure(tmp_path / paths.maps_png(method))
    summary = json.loads((tmp_path / paths.LOOPS_JSON).read_text())["kld"]
    (_, _), (_, true_positives) = summary["confusion"]
    # the small preset revisits every session's path: KLD closes true loops, and labelling
    # them against the ground truth must find them accurate (a wrong direction or frame
    # convention in the labels would give errors of decimetres)
    assert true_positives > 0
    assert summary["accepted_true_median_err_m"] < 0.01
    assert not (tmp_path / paths.TIMING_CSV).exists()
    for name in (paths.kld_heatmap_png("kld"), paths.floor_wear_png("kld"), paths.REPORT_MD):
        assert (tmp_path / name).is_file()
