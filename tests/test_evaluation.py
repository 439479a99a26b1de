"""Evaluation building blocks against hand-computed cases and independent references
(GTSAM for relative poses, shapely for footprint overlap, evo for trajectory error)."""

from __future__ import annotations

import math
from pathlib import Path

import gtsam
import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core.trajectory import PosePath3D
from gtslam import Dataset
from gtslam.evaluation.accuracy import markdown_table, rmse
from gtslam.evaluation.loops import (
    authors_confusion,
    confusion_matrix,
    kept_and_removed_errors,
    label_loops,
    session_matrix,
)
from gtslam.evaluation.names import label, result_name, split_name
from gtslam.evaluation.rundata import read_columns
from gtslam.evaluation.wear import GRID_COLUMNS, image_centres, wear_grid
from gtslam.se2 import between, transform_points
from shapely.geometry import Polygon


def _path(poses: np.ndarray) -> PosePath3D:
    """An evo path of planar poses (x, y, theta): z = 0, rotation about z."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    xyz = np.column_stack([poses[:, :2], np.zeros(len(poses))])
    half = poses[:, 2] / 2
    quat = np.column_stack([np.cos(half), np.zeros((len(poses), 2)), np.sin(half)])
    return PosePath3D(positions_xyz=xyz, orientations_quat_wxyz=quat)


def evo_rmse(estimates: dict[int, np.ndarray], truth: dict[int, np.ndarray]) -> tuple[float, float]:
    """evo's APE without alignment, pooled over sessions: translation [m], angle [deg]."""
    est = _path(np.vstack([estimates[s] for s in sorted(truth)]))
    ref = _path(np.vstack([truth[s] for s in sorted(truth)]))
    out = []
    for relation in (
        evo_metrics.PoseRelation.translation_part,
        evo_metrics.PoseRelation.rotation_angle_deg,
    ):
        ape = evo_metrics.APE(relation)
        ape.process_data((ref, est))
        out.append(float(ape.get_statistic(evo_metrics.StatisticsType.rmse)))
    return out[0], out[1]


# --- accuracy ---------------------------------------------------------------------------------


def test_rmse_hand_computed_with_wrapping_and_unequal_sessions() -> None:
    # session 0: one frame 5 m off (3-4-5), heading pi-0.1 vs -pi+0.1: 0.2 rad apart across ±pi
    # session 1: three frames 0, 1, 2 m off, headings 0, 0.1, -0.3 rad off
    truth = {
        0: np.array([[0.0, 0.0, -math.pi + 0.1]]),
        1: np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 3.0], [0.0, 0.0, -3.0]]),
    }
    estimates = {
        0: np.array([[3.0, 4.0, math.pi - 0.1]]),
        1: np.array([[1.0, 1.0, 0.0], [2.0, 3.0, 3.1], [0.0, 2.0, -2.7]]),
    }
    scores = rmse(estimates, truth)
    assert scores["position_rmse_m"] == pytest.approx(math.sqrt((25 + 0 + 1 + 4) / 4))
    expected = math.degrees(math.sqrt((0.2**2 + 0 + 0.1**2 + 0.3**2) / 4))
    assert scores["orientation_rmse_deg"] == pytest.approx(expected)
    assert (scores["position_rmse_m"], scores["orientation_rmse_deg"]) == pytest.approx(
        evo_rmse(estimates, truth)
    )


def test_rmse_rejects_missing_estimates() -> None:
    truth = {0: np.zeros((2, 3)), 1: np.zeros((3, 3))}
    with pytest.raises(ValueError, match="sessions"):
        rmse({0: np.zeros((2, 3))}, truth)
    with pytest.raises(ValueError, match="session 1"):
        rmse({0: np.zeros((2, 3)), 1: np.zeros((0, 3))}, truth)
    with pytest.raises(ValueError, match="2 estimates for 3"):
        rmse({0: np.zeros((2, 3)), 1: np.zeros((2, 3))}, truth)


def test_rmse_scores_the_located_frames_and_counts_them() -> None:
    """A frame without an estimate (NaN: not on the map) is not scored; ``located`` is the
    fraction of frames with one, and no located frame gives NaN errors."""
    truth = {0: np.zeros((2, 3)), 1: np.zeros((3, 3))}
    estimates = {0: np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]), 1: np.full((3, 3), np.nan)}
    estimates[1][2] = (0.0, 0.0, 0.1)
    scores = rmse(estimates, truth)
    assert scores["located"] == pytest.approx(3 / 5)
    assert scores["position_rmse_m"] == pytest.approx(np.sqrt(25 / 3))
    assert scores["orientation_rmse_deg"] == pytest.approx(np.degrees(np.sqrt(0.01 / 3)))
    nothing = rmse({0: np.full((2, 3), np.nan)}, {0: truth[0]})
    assert nothing["located"] == 0.0
    assert np.isnan(nothing["position_rmse_m"])


def test_rmse_matches_evo_on_random_trajectories(rng: np.random.Generator) -> None:
    truth = {s: rng.uniform(-4, 4, (n, 3)) for s, n in ((0, 7), (1, 30), (3, 12))}
    estimates = {s: v + rng.normal(0, 0.2, v.shape) * [1, 1, 10] for s, v in truth.items()}
    scores = rmse(estimates, truth)
    position, orientation = evo_rmse(estimates, truth)
    assert scores["position_rmse_m"] == pytest.approx(position, rel=1e-12)
    assert scores["orientation_rmse_deg"] == pytest.approx(orientation, rel=1e-9)


def test_markdown_table_shape_and_rounding() -> None:
    pair = {"position_rmse_m": 0.123456, "orientation_rmse_deg": 1.23456}
    document = {
        "position_rmse_m": {"kld@paper": 0.123456},
        "orientation_rmse_deg": {"kld@paper": 1.23456},
        "located": {"kld@paper": 0.98765},
        "priors": {"kld@paper": "none"},
        "per_session": {"kld@paper": {"0": pair, "4": pair}},
        "final_graph": {"kld@paper": pair},
    }
    lines = markdown_table(document).splitlines()
    assert lines[0].split(" | ")[1:5] == [
        "Position RMSE [m]",
        "Orientation RMSE [deg]",
        "Located [%]",
        "Priors",
    ]
    assert "Session 4 [m / deg]" in lines[0]
    assert lines[2] == (
        "| KLD [paper] | 0.1235 | 1.235 | 98.8 | none (aligned: one SE(2)) | 0.1235 / 1.235 "
        "| 0.1235 / 1.235 | 0.1235 / 1.235 |"
    )


def test_names() -> None:
    assert result_name("kld-gray", "paper", both=True) == "kld-gray@paper"
    assert result_name("kld-gray", "paper", both=False) == "kld-gray"
    assert split_name("jih@default") == ("jih", "default")
    assert label("original-many") == "Original (Many)"
    assert label("overlap", table=True) == "Visual Overlap"
    assert label("kld-overlap@default") == "KLD + Overlap [default]"


# --- loops ------------------------------------------------------------------------------------


def test_relative_pose_matches_gtsam(rng: np.random.Generator) -> None:
    for _ in range(50):
        a, b = rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 3)
        expected = gtsam.Pose2(*a).between(gtsam.Pose2(*b))
        mine = between(a, b)
        np.testing.assert_allclose(mine[:2], [expected.x(), expected.y()], atol=1e-12)
        assert math.isclose(
            math.remainder(mine[2] - expected.theta(), 2 * math.pi), 0, abs_tol=1e-12
        )
        assert -math.pi < mine[2] <= math.pi


def _loops(rows: list[dict[str, float]]) -> dict[str, np.ndarray]:
    names = ["session", "frame", "cand_session", "cand_frame", "accepted"]
    columns = {k: np.array([r[k] for r in rows], dtype=np.int64) for k in names}
    for key in ("x", "y", "theta", "log10_lambda_max", "cov_scale"):
        columns[key] = np.array([r.get(key, math.nan) for r in rows], dtype=np.float64)
    return columns


def test_label_loops_against_shapely_and_gtsam(tiny_dataset: Dataset) -> None:
    camera = tiny_dataset.camera
    truth = {0: np.array([[0.0, 0.0, 0.3], [0.05, 0.02, 0.5], [9.0, 9.0, 0.0]])}
    true = gtsam.Pose2(*truth[0][0]).between(gtsam.Pose2(*truth[0][1]))
    estimate = (true.x() + 0.003, true.y() - 0.004, true.theta() + math.radians(2))
    base = {"session": 0, "frame": 0, "cand_session": 0, "accepted": 1}
    loops = _loops(
        [
            {**base, "cand_frame": 1, "x": estimate[0], "y": estimate[1], "theta": estimate[2]},
            {**base, "cand_frame": 2, "accepted": 0},
        ]
    )
    labelled = label_loops(loops, truth, camera)
    footprint = camera.footprint("exact")
    shapes = [Polygon(transform_points(pose, footprint)) for pose in truth[0]]
    assert labelled["true_overlap_m2"][0] == pytest.approx(
        shapes[0].intersection(shapes[1]).area, rel=1e-9
    )
    assert labelled["true_overlap_m2"][1] == 0.0
    np.testing.assert_array_equal(labelled["true_loop"], [1, 0])
    assert labelled["err_m"][0] == pytest.approx(0.005, rel=1e-9)
    assert labelled["err_deg"][0] == pytest.approx(2.0, rel=1e-9)
    assert math.isnan(labelled["err_m"][1])
    assert math.isnan(labelled["err_deg"][1])


def test_confusion_matrix_counts() -> None:
    truth = np.array([0, 0, 1, 1, 1, 0, 1], dtype=bool)
    accepted = np.array([0, 1, 1, 1, 0, 0, 1], dtype=bool)
    np.testing.assert_array_equal(confusion_matrix(truth, accepted), [[2, 1], [1, 3]])
    with pytest.raises(ValueError, match="shape"):
        confusion_matrix(truth, accepted[:3])


def test_authors_confusion_and_box_plot_groups() -> None:
    gate = 1.1
    rows = [
        # scaled log10, scale, truth: both gates accept
        {"log10_lambda_max": 1.0, "cov_scale": 1.0, "true_loop": 1, "err_m": 0.01},
        # scaled 1.3 rejected; unscaled 1.3 - log10(2) = 0.999 accepted
        {"log10_lambda_max": 1.3, "cov_scale": 2.0, "true_loop": 1, "err_m": 0.2},
        {"log10_lambda_max": 1.3, "cov_scale": 2.0, "true_loop": 0, "err_m": 0.5},
        # both reject
        {"log10_lambda_max": 2.0, "cov_scale": 1.0, "true_loop": 0, "err_m": 0.3},
        # not estimated: outside the population
        {"log10_lambda_max": math.nan, "cov_scale": 1.0, "true_loop": 1, "err_m": math.nan},
    ]
    columns = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    pair = authors_confusion(columns, gate)
    np.testing.assert_array_equal(pair["original"], [[1, 1], [0, 2]])
    np.testing.assert_array_equal(pair["kld"], [[2, 0], [1, 1]])
    kept, removed = kept_and_removed_errors(columns, gate)
    np.testing.assert_array_equal(kept, [0.01])
    np.testing.assert_array_equal(removed, [0.2])


def test_session_matrix_counts_accepted_only() -> None:
    base = {"frame": 0, "cand_frame": 0}
    loops = _loops(
        [
            {**base, "session": 2, "cand_session": 0, "accepted": 1},
            {**base, "session": 2, "cand_session": 0, "accepted": 1},
            {**base, "session": 2, "cand_session": 2, "accepted": 1},
            {**base, "session": 5, "cand_session": 0, "accepted": 0},
        ]
    )
    np.testing.assert_array_equal(
        session_matrix(loops, [0, 2, 5]), [[0, 0, 0], [2, 1, 0], [0, 0, 0]]
    )


# --- wear -------------------------------------------------------------------------------------


def test_image_centres_follow_the_pose(tiny_dataset: Dataset) -> None:
    camera = tiny_dataset.camera
    centre = camera.ground_points(np.array([[camera.width / 2, camera.height / 2]]))[0]
    poses = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, math.pi / 2]])
    points = image_centres(poses, camera)
    np.testing.assert_allclose(points[0], centre, atol=1e-12)
    np.testing.assert_allclose(points[1], [1.0 - centre[1], -2.0 + centre[0]], atol=1e-12)


def test_wear_grid_hand_computed(tmp_path: Path) -> None:
    centres = {1: np.array([[0.5, 0.5], [0.7, 0.2]]), 2: np.array([[1.5, 0.5], [9.0, 9.0]])}
    scores = {1: np.array([1.0, 3.0]), 2: np.array([2.0, np.nan])}
    grid = wear_grid(centres, scores, cell_m=1.0)
    assert grid.origin_m == (0.0, 0.0)
    np.testing.assert_array_equal(grid.frames, [[2, 1]])
    np.testing.assert_array_equal(grid.mean_kld, [[2.0, 2.0]])
    np.testing.assert_array_equal(grid.max_kld, [[3.0, 2.0]])
    grid.write_csv(tmp_path / "wear.csv")
    table = read_columns(tmp_path / "wear.csv")
    assert tuple(table) == GRID_COLUMNS
    np.testing.assert_array_equal(table["x_min_m"], [0.0, 1.0])
    np.testing.assert_array_equal(table["x_max_m"], [1.0, 2.0])
    np.testing.assert_array_equal(table["frames"], [2, 1])
    negative = wear_grid({0: np.array([[-0.3, -1.2]])}, {0: np.array([0.5])}, cell_m=0.5)
    assert negative.origin_m == (-0.5, -1.5)
    with pytest.raises(ValueError, match="cell_m"):
        wear_grid(centres, scores, cell_m=0.0)
    with pytest.raises(ValueError, match="no frame"):
        wear_grid({0: np.zeros((1, 2))}, {0: np.array([np.nan])}, cell_m=1.0)
