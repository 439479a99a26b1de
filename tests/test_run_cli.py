"""``gtslam run``: the output files and the command-line contract."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import get_args

import numpy as np
import pytest
from gtslam import Config, Dataset
from gtslam.cli import main
from gtslam.records import Reason
from gtslam.runner import FRAME_COLUMNS, LOOP_COLUMNS, POSE_COLUMNS, TIME_COLUMNS


def _rows(path: Path, columns: tuple[str, ...]) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames or ()) == columns
        return list(reader)


@pytest.mark.parametrize(
    ("method", "flags"),
    [("kld", ["--profile", "paper"]), ("jih", ["--backend", "batch"]), ("odometry", [])],
)
def test_run_writes_every_file(
    method: str, flags: list[str], tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    argv = ["run", str(tiny_dataset.root), "--method", method, "--out", str(out)]
    assert main([*argv, *flags, "--no-progress"]) == 0
    frames = [(s.session, f.index) for s in tiny_dataset.sessions for f in s]
    records = _rows(out / "frames.csv", FRAME_COLUMNS)
    assert [(int(r["session"]), int(r["frame"])) for r in records] == frames
    for name in ("poses.csv", "poses_final.csv"):
        rows = _rows(out / name, POSE_COLUMNS)
        assert [(int(r["session"]), int(r["frame"])) for r in rows] == frames
        # one row per frame: numbers where located, "nan" in all three where not
        for row in rows:
            values = [row[k] for k in ("x", "y", "theta")]
            assert all(math.isfinite(float(v)) for v in values) or values == ["nan"] * 3
    final = _rows(out / "poses_final.csv", POSE_COLUMNS)
    assert [r["attached"] == "1" for r in records] == [r["x"] != "nan" for r in final]
    if flags[:2] == ["--profile", "paper"]:
        assert all(r["attached"] == "1" for r in records)  # the fallback locates every frame
    else:
        assert {"ok", "fragment"} <= {r["odometry"] for r in records}  # tiny breaks apart
    poses = _rows(out / "poses.csv", POSE_COLUMNS)
    for session in tiny_dataset.sessions:
        mine = [r for r in poses if int(r["session"]) == session.session and r["x"] != "nan"]
        tum = np.loadtxt(out / f"poses_s{session.session}.tum", ndmin=2)
        assert tum.shape == (len(mine), 8)  # TUM lists the located frames only
        np.testing.assert_array_equal(tum[:, 0], [int(r["frame"]) for r in mine])
        np.testing.assert_allclose(tum[:, 1], [float(r["x"]) for r in mine])
        theta = np.array([float(r["theta"]) for r in mine])
        np.testing.assert_allclose(tum[:, 3:6], 0.0)
        np.testing.assert_allclose(np.arctan2(tum[:, 6], tum[:, 7]) * 2, theta, atol=1e-12)
    times = _rows(out / "times.csv", TIME_COLUMNS)
    assert [(int(r["session"]), int(r["frame"])) for r in times] == frames
    for row in times:
        parts = sum(float(row[k]) for k in TIME_COLUMNS[3:])
        assert 0.0 <= parts <= float(row["total_s"])
    loops = _rows(out / "loops.csv", LOOP_COLUMNS)
    assert all(r["accepted"] in ("0", "1") for r in loops)
    if method == "odometry":
        assert loops == []
    config = Config.from_toml(out / "config.toml")
    assert config.method == method
    expected_solver = {"kld": "batch", "jih": "batch", "odometry": "isam2"}[method]
    assert config.backend.solver == expected_solver


def test_run_with_config_file(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('method = "overlap"\n[loop]\nwindow_frames = 5\n', encoding="utf-8")
    out = tmp_path / "out"
    argv = ["run", str(tiny_dataset.root), "--config", str(path), "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    config = Config.from_toml(out / "config.toml")
    assert (config.method, config.loop.window_frames) == ("overlap", 5)
    loops = _rows(out / "loops.csv", LOOP_COLUMNS)
    assert loops  # a 5-frame window lets intra-session candidates through
    assert {r["reason"] for r in loops} <= set(get_args(Reason))


def test_run_without_method_is_a_usage_error(tiny_dataset: Dataset, tmp_path: Path) -> None:
    assert main(["run", str(tiny_dataset.root), "--out", str(tmp_path / "o")]) == 2


def test_run_with_bad_config_is_an_error(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[loop]\nwindow = 3\n", encoding="utf-8")
    argv = ["run", str(tiny_dataset.root), "--method", "kld", "--config", str(path)]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 1
