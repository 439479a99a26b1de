"""Runs that end cleanly and say what they did (issue 23, items 13, 15, 16 and 17): small or
featureless sessions are mapped, a crashed ``--map`` run says how to continue and
``--resume`` does, a refused continuation names the setting that differs, and nothing is
ignored or reordered without a word: ``frames.csv`` records every odometry fallback and the
run ends with a one-line summary."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam import Config, Dataset, MapError, Slam
from gtslam.cli import main


def _run(root: Path, out: Path, *flags: str, method: str = "odometry") -> int:
    argv = ["run", str(root), "--method", method, "--out", str(out), "--no-progress"]
    return main([*argv, *flags])


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture
def data(tiny_dataset: Dataset, tmp_path: Path) -> Path:
    root = tmp_path / "data"
    shutil.copytree(tiny_dataset.root, root)
    return root


# --- item 13: small and featureless sessions --------------------------------------------


def _one_frame_first_session(root: Path) -> None:
    path_file = root / "path0_meters.txt"
    path_file.write_text("\n".join(path_file.read_text().splitlines()[:2]) + "\n")


def _black_first_session(root: Path) -> None:
    for image in (root / "session_0").glob("*.png"):
        assert cv2.imwrite(str(image), np.zeros((180, 320, 3), np.uint8))


@pytest.mark.parametrize("spoil", [_one_frame_first_session, _black_first_session])
def test_a_first_session_that_cannot_train_a_vocabulary_is_mapped(
    spoil: object, data: Path, tmp_path: Path
) -> None:
    spoil(data)  # type: ignore[operator]
    out = tmp_path / "out"
    assert _run(data, out, method="kld") == 0
    rows = _rows(out / "poses.csv")
    assert {int(r["session"]) for r in rows} == {0, 1, 2}
    assert len(rows) == Dataset.open(data).frame_count


def test_sessions_after_a_one_frame_session_train_the_vocabulary_and_replay(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    config, camera = Config.default("kld"), tiny_dataset.camera
    feeds = [(0, 1), (1, 12), (2, 12)]  # session number, frames fed

    def feed(slam: Slam, sessions: list[tuple[int, int]]) -> None:
        for number, count in sessions:
            slam.new_session(number)
            for frame in tiny_dataset.session(number)[:count]:
                slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)

    whole = Slam(config, camera)
    feed(whole, feeds)
    assert whole.vocabulary is not None  # trained from sessions 0 and 1 when 1 ended
    path = tmp_path / "map.db"
    with Slam.create(path, config, camera) as first:
        feed(first, feeds[:2])
    with Slam.open(path) as continued:
        feed(continued, feeds[2:])
        for key, poses in whole.poses().items():
            np.testing.assert_allclose(continued.poses()[key], poses, rtol=0, atol=1e-9)
        assert [r.accepted for r in continued.loop_closures()] == [
            r.accepted for r in whole.loop_closures()
        ]


# --- item 15: a session number beyond int64 ----------------------------------------------


def test_a_session_number_beyond_int64_is_a_dataset_error(data: Path, tmp_path: Path) -> None:
    (data / "path2_meters.txt").rename(data / "path9223372036854775808_meters.txt")
    assert _run(data, tmp_path / "out", "--map", str(tmp_path / "map.db")) == 1
    assert not (tmp_path / "map.db").exists()


# --- item 16: continuing after a crash ------------------------------------------------------


def test_a_crashed_map_run_says_how_to_continue_and_resume_does(
    tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    root, path = tiny_dataset.root, tmp_path / "map.db"
    assert _run(root, tmp_path / "a", "--map", str(path), "--sessions", "0") == 0
    with Slam.open(path) as slam:  # the run that crashed in session 1, after 5 frames
        slam.new_session(1)
        for frame in tiny_dataset.session(1)[:5]:
            slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)
    caplog.clear()
    assert _run(root, tmp_path / "b", "--map", str(path)) == 1  # the same command again
    message = caplog.text
    assert "holds sessions 0 (12 of 12 frames), 1 (5 of 12 frames)" in message
    assert "--resume (maps session 1 from frame 5, then 2)" in message
    assert "--sessions" in message
    assert "Slam.open" not in message
    assert _run(root, tmp_path / "b", "--map", str(path), "--resume") == 0
    with Slam.open(path, readonly=True) as reader:
        assert [len(p) for p in reader.poses().values()] == [12, 12, 12]
    assert _run(root, tmp_path / "c", "--map", str(path), "--resume") == 0  # nothing left
    assert _run(root, tmp_path / "d", "--map", str(path), "--resume", "--sessions", "2") == 0
    uninterrupted = tmp_path / "e"
    assert _run(root, uninterrupted) == 0
    for name in ("poses.csv", "poses_final.csv"):
        ours = [(r["session"], r["frame"]) for r in _rows(tmp_path / "b" / name)]
        assert ours == [(r["session"], r["frame"]) for r in _rows(uninterrupted / name)]


def test_a_map_continued_with_another_method_names_the_setting(
    tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "map.db"
    assert _run(tiny_dataset.root, tmp_path / "a", "--map", str(path), "--sessions", "0") == 0
    caplog.clear()
    flags = ("--map", str(path), "--sessions", "1")
    assert _run(tiny_dataset.root, tmp_path / "b", *flags, method="kld") == 1
    assert 'method = "odometry" in the map, "kld" here' in caplog.text
    assert "--method" in caplog.text
    assert "Slam.open" not in caplog.text
    caplog.clear()
    assert _run(tiny_dataset.root, tmp_path / "b", *flags, "--backend", "batch") == 1
    assert 'backend.solver = "isam2" in the map, "batch" here' in caplog.text
    with pytest.raises(MapError, match='method = "odometry" in the map, "kld" given'):
        Slam.open(path, config=Config.default("kld"))


# --- item 17: nothing ignored or reordered without a word ------------------------------------


def test_a_vocabulary_that_would_be_ignored_is_refused(
    tiny_dataset: Dataset, tmp_path: Path, vocabulary: object
) -> None:
    file = tmp_path / "vocabulary.bow"
    vocabulary.save(file)  # type: ignore[attr-defined]
    root = tiny_dataset.root
    assert _run(root, tmp_path / "a", "--vocabulary", str(file)) == 2  # odometry: no loops
    assert not (tmp_path / "a").exists()
    path = tmp_path / "map.db"
    flags = ("--map", str(path), "--sessions")
    assert _run(root, tmp_path / "b", *flags, "0", "--vocabulary", str(file), method="kld") == 0
    again = ("--vocabulary", str(file))
    assert _run(root, tmp_path / "c", *flags, "1", *again, method="kld") == 2  # the map's own
    assert _run(root, tmp_path / "c", *flags, "1", method="kld") == 0


def test_sessions_run_in_the_order_given(tiny_dataset: Dataset, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert _run(tiny_dataset.root, out, "--sessions", "2,0") == 0
    assert [r["session"] for r in _rows(out / "poses.csv")][::12] == ["2", "0"]
    assert [r["session"] for r in _rows(out / "frames.csv")] == ["2"] * 12 + ["0"] * 12
    with pytest.raises(SystemExit):
        _run(tiny_dataset.root, tmp_path / "again", "--sessions", "0,0")


def test_frames_csv_records_every_fallback_and_the_run_ends_with_a_summary(
    tiny_dataset: Dataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert _run(tiny_dataset.root, out, "--profile", "paper") == 0
    frames = _rows(out / "frames.csv")
    assert [(int(r["session"]), int(r["frame"])) for r in frames] == [
        (s.session, f.index) for s in tiny_dataset.sessions for f in s
    ]
    fallbacks = sum(r["odometry"] == "fallback" for r in frames)
    fragments = sum(r["odometry"] in ("first", "boundary-skipped") for r in frames)
    assert fallbacks > 0  # the paper profile's estimator fails on some of the tiny frames
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert summary.startswith(
        f"36 frames in 3 sessions, 36 on the map, {fallbacks} odometry fallbacks, "
    )
    assert f", {fragments} fragments, loops 0 accepted / 0 rejected, " in summary
    assert summary.endswith(" s")


def test_a_run_without_loops_says_which_frames_can_never_attach(
    tiny_dataset: Dataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Default profile, odometry only: the frames no verified step joins stay in fragments,
    frames.csv says which (attached 0, with the reason of the failed fit), and the summary
    says they can never attach."""
    out = tmp_path / "out"
    assert _run(tiny_dataset.root, out) == 0
    frames = _rows(out / "frames.csv")
    loose = [r for r in frames if r["attached"] == "0"]
    assert loose
    assert all(r["fragment"] != "0" for r in loose)
    starts = [r for r in frames if r["odometry"] == "fragment"]
    assert starts
    assert all(r["reason"] not in ("accepted", "link") for r in starts)
    assert all(r["reason"] == "accepted" for r in frames if r["odometry"] == "ok")
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    on_map = len(frames) - len(loose)
    assert summary.startswith(f"36 frames in 3 sessions, {on_map} on the map, 0 odometry ")
    assert f"; {len(loose)} frames in fragments that cannot attach (no loops)" in summary
