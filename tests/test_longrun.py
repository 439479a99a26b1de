"""``gtslam bench``: the long-run benchmark's scenario, measurements, targets and outputs."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from gtslam import Config
from gtslam.cli import main
from gtslam.longrun import LongRunScenario, run_long, summarise
from gtslam.longrun.measure import FrameSample, LongRun, ProfileRun
from gtslam.longrun.summary import overhead_s, windows
from gtslam.synthetic.presets import PRESETS


def _sample(frame: int, total_s: float, orb_s: float = math.nan, rss: int = 0) -> FrameSample:
    """A frame whose work is 1.5x its wall time, and the bare ORB's 1.2x (two threads)."""
    work = 1.5 * total_s
    return FrameSample(
        frame, 0, total_s, total_s / 2, 0.0, 0.0, 0.0, 0.0, orb_s, rss, work, 1.2 * orb_s
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frames": 0}, "frames must be a positive integer"),
        ({"frames": 5, "sessions": 3}, "at least two frames per session"),
        ({"preset": "huge"}, "unknown preset"),
        ({"final_coverage": 1.0}, "final_coverage"),
        ({"sessions": True}, "sessions must be a positive integer"),
    ],
)
def test_scenario_rejects_bad_settings(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LongRunScenario(**kwargs)  # type: ignore[arg-type]


def test_scenario_splits_frames_and_ramps_coverage() -> None:
    scenario = LongRunScenario(frames=103, sessions=4, preset="tiny", final_coverage=0.3)
    assert scenario.session_frames() == (26, 26, 26, 25)
    scene = scenario.scene()
    assert scene.preset.frames == (26, 26, 26, 25)
    assert scene.preset.coverage == pytest.approx((0.0, 0.1, 0.2, 0.3))
    assert scene.preset.rig == PRESETS["tiny"].rig
    assert [len(path) for path in scene.paths] == [26, 26, 26, 25]


def test_windows_and_overhead_on_known_samples() -> None:
    samples = [_sample(k, 0.001 * (k + 1), orb_s=0.0005, rss=1000 * k) for k in range(10)]
    rows = windows(samples, 4)
    assert [(r["first_frame"], r["last_frame"]) for r in rows] == [(0, 3), (4, 7), (8, 9)]
    assert rows[0]["median_ms"] == pytest.approx(2.5)
    assert rows[0]["max_ms"] == pytest.approx(4.0)
    assert rows[2]["p95_ms"] == pytest.approx(9.95)
    assert rows[1]["features_median_ms"] == pytest.approx(3.25)
    assert rows[1]["orb_median_ms"] == pytest.approx(0.5)
    assert overhead_s(samples) == pytest.approx(0.0055 - 0.0005)


def test_targets_on_a_constructed_run() -> None:
    """Frame time doubling over the run, 50 KB per frame and a late RMSE 3x the early one."""
    n = 200
    samples = [_sample(k, 0.01 * (1 + k / n), 0.008, 10_000_000 + 50_000 * k) for k in range(n)]
    truth = {s: np.zeros((2, 3)) for s in range(4)}
    snapshots = {s: np.zeros((2, 3)) for s in range(4)}
    snapshots[0][:, 0] = 0.001
    snapshots[3][:, 0] = 0.003
    run = ProfileRun("kld", Config.default(), samples, snapshots, snapshots, 0)
    long = LongRun(LongRunScenario(frames=n, sessions=4), run, truth, 1, None)
    targets = summarise(long, None, window=50)["targets"]
    total = np.array([s.total_s for s in samples])
    expected_flat = np.median(total[-20:]) / np.median(total[10:20])
    assert targets["flat_cost"]["value"] == pytest.approx(expected_flat)
    assert not targets["flat_cost"]["met"]
    assert targets["memory_per_frame_kb"]["value"] == pytest.approx(50.0)
    assert targets["memory_per_frame_kb"]["met"]
    assert targets["accuracy_growth"]["value"] == pytest.approx(3.0)
    assert not targets["accuracy_growth"]["met"]
    assert targets["orb_floor"]["value"] == pytest.approx(np.median(total) / 0.008)
    assert targets["orb_work"]["value"] == pytest.approx(1.5 * np.median(total) / (1.2 * 0.008))
    assert not targets["orb_work"]["met"]
    assert targets["orb_wall"]["value"] == targets["orb_floor"]["value"]
    assert not targets["orb_wall"]["met"]  # 1.1 is stricter than issue 7's 1.5
    assert targets["match_share"]["value"] == 0.0  # no matching time in these samples
    assert targets["match_share"]["met"]


def test_run_long_measures_every_frame() -> None:
    # More than loop.window_frames = 30 frames per session, so that loops can close.
    scenario = LongRunScenario(frames=72, sessions=2, preset="tiny")
    long = run_long(scenario, Config.default("kld"), orb_every=3, progress=False)
    samples = long.run.samples
    assert [s.frame for s in samples] == list(range(72))
    assert [s.session for s in samples] == [0] * 36 + [1] * 36
    for s in samples:
        # The frame's own insertion runs inside its window; its features were extracted on
        # the worker during the previous window (a session's first frame: in its own).
        inserted = s.match_s + s.place_s + s.estimate_s + s.backend_s
        assert s.features_s > 0.0
        assert 0.0 < inserted <= s.total_s
        assert s.rss_bytes > 0
        assert math.isfinite(s.orb_s) == (s.frame % 3 == 0)
        assert math.isfinite(s.orb_work_s) == (s.frame % 3 == 0)
        assert s.work_s > 0.0
    # Every piece of work happens inside some window, so the windows add up to at least the
    # features (worker) and at least the insertions (main thread).
    total = sum(s.total_s for s in samples)
    assert total >= sum(s.features_s for s in samples)
    # The work counts both threads' CPU time: at least the worker's features (CPU-bound ORB)
    # less what waiting costs, and never more than the machine's cores' worth of the windows.
    work = sum(s.work_s for s in samples)
    cores = os.cpu_count() or 1
    assert 0.5 * sum(s.features_s for s in samples) <= work <= 1.05 * cores * total
    assert total >= sum(s.match_s + s.place_s + s.estimate_s + s.backend_s for s in samples)
    scene = scenario.scene()
    for session, path in enumerate(scene.paths):
        np.testing.assert_allclose(long.truth[session], path)
        assert long.run.snapshots[session].shape == (36, 3)
    assert long.run.loops_accepted > 0
    assert long.peak_rss_bytes >= max(s.rss_bytes for s in samples) // 2
    document = summarise(long, None, window=10)
    assert len(document["long_run"]["windows"]) == 8
    assert document["long_run"]["position_rmse_m"] < 0.05


def test_bench_command_writes_its_outputs(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    argv = ["bench", "--preset", "tiny", "--frames", "24", "--sessions", "2"]
    argv += ["--compare-frames", "20", "--window", "8", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    document = json.loads((out / "bench.json").read_text())
    assert set(document["targets"]) == {
        "flat_cost",
        "orb_floor",
        "orb_work",
        "orb_wall",
        "match_share",
        "memory_per_frame_kb",
        "accuracy_growth",
        "paper_overhead",
        "paper_accuracy",
    }
    for target in document["targets"].values():
        assert math.isfinite(target["value"])
        assert target["met"] == (
            target["value"] <= target["bound"]
            if target["kind"] == "max"
            else target["value"] >= target["bound"]
        )
    assert set(document["comparison"]["profiles"]) == {"default", "paper"}
    with (out / "frames.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 24
    for name in ("compare_default.csv", "compare_paper.csv"):
        with (out / name).open() as handle:
            rows = list(csv.DictReader(handle))
        assert len(rows) == 20
        assert all(math.isfinite(float(r["orb_s"])) for r in rows)
    markdown = (out / "bench.md").read_text()
    assert markdown.count("\n| ") >= 6 + 2
    from matplotlib.image import imread

    assert imread(out / "long_run.png").shape[:2] == (850, 1300)
    assert imread(out / "compare.png").shape[:2] == (500, 800)
    # Frames are rendered on the fly: nothing but the report lands on disk.
    assert {p.suffix for p in out.iterdir()} == {".json", ".md", ".csv", ".png"}
    code = main([*argv, "--check"])
    rerun = json.loads((out / "bench.json").read_text())  # timings differ between runs
    assert code == (1 if any(not t["met"] for t in rerun["targets"].values()) else 0)


@pytest.mark.parametrize(
    "flags", [["--frames", "0", "--compare-frames", "0"], ["--frames", "3", "--sessions", "2"]]
)
def test_bench_command_rejects_bad_arguments(flags: list[str], tmp_path: Path) -> None:
    assert main(["bench", "--preset", "tiny", *flags, "--out", str(tmp_path / "b")]) == 2
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("flag", ["--window", "--orb-every", "--sessions"])
def test_bench_command_rejects_non_positive_counts(
    flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", flag, "0", "--out", str(tmp_path / "b")])
    assert exit_info.value.code == 2
    assert "expected a positive integer" in capsys.readouterr().err
