"""The live view (issue 20, docs/method.md §17): what a run and a replayed map record in rerun,
read back with rerun's own reader; the observer's events against the map; errors."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

pytest.importorskip("rerun", reason="the live view needs gtslam[view] (make test installs it)")

from gtslam import Config, Slam
from gtslam.cli import main
from gtslam.errors import ConfigError, OutputError
from gtslam.records import FrameEvent
from gtslam.view import REASON_COLOURS, RerunObserver
from gtslam.view.scene import ESTIMATE_FRAMES
from rerun.chunk import RrdReader

if TYPE_CHECKING:
    from gtslam import Dataset


def entity_rows(path: Path) -> Counter[str]:
    """Rows logged per entity on the frame timeline in the recording ``path`` (rerun's reader;
    the static styles left out)."""
    rows: Counter[str] = Counter()
    for chunk in RrdReader(path).stream():
        if not chunk.is_static:
            rows[str(chunk.entity_path)] += chunk.num_rows
    return rows


class Both:
    """Shows each frame to a live view and keeps the events (what the recording should hold)."""

    def __init__(self, view: RerunObserver) -> None:
        self.view = view
        self.events: list[FrameEvent] = []

    def frame_inserted(self, event: FrameEvent) -> None:
        self.events.append(event)
        self.view.frame_inserted(event)


@pytest.fixture(scope="module")
def live(
    tiny_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Both, Slam]:
    """The tiny preset run through the API with a live view recording to a file."""
    path = tmp_path_factory.mktemp("view") / "live.rrd"
    truth = {s.session: s.poses() for s in tiny_dataset.sessions}
    both = Both(RerunObserver(tiny_dataset.camera, path=path, truth=truth))
    slam = Slam(Config.default("kld"), tiny_dataset.camera, observer=both)
    for session in tiny_dataset.sessions:
        slam.new_session(session.session)
        for index, frame in enumerate(session):
            prior = session.poses()[0] if index == 0 else None
            slam.insert_frame(frame.image(), prior=prior, source=(session.session, index))
    both.view.close()
    return path, both, slam


def test_recording_holds_every_entity_with_the_expected_counts(
    live: tuple[Path, Both, Slam], tiny_dataset: Dataset
) -> None:
    path, both, slam = live
    rows = entity_rows(path)
    events = both.events
    frames = tiny_dataset.frame_count
    assert len(events) == frames == len(slam.frames())
    for entity in ("camera/image", "camera/image/keypoints", "camera/image/inliers"):
        assert rows[f"/{entity}"] == frames, entity
    assert rows["/world/loops"] == frames
    assert rows["/fragments/floating"] == frames
    on_map = sum(np.isfinite(e.pose).all() for e in events)
    assert 0 < on_map < frames  # the tiny preset loses odometry now and then
    assert rows["/world/robot"] == rows["/world/footprint"] == on_map
    fitted = sum(e.record.inliers >= 0 for e in events)
    assert rows["/odometry/inliers"] == rows["/odometry/matches"] == fitted
    assert rows["/signal/kld"] == sum(np.isfinite(e.record.kld) for e in events) == frames
    estimated = sum(any(loop.cov is not None for loop in e.loops) for e in events)
    assert rows["/signal/cov_scale"] == estimated > 0
    # The estimates are redrawn every ESTIMATE_FRAMES frames (every 2 % of the frames, at
    # least that many) and at the end; the truth once, whole, at the session's first frame.
    redraws = list(range(ESTIMATE_FRAMES, frames + 1, ESTIMATE_FRAMES))
    redraws += [frames] if redraws[-1:] != [frames] else []
    for session in tiny_dataset.sessions:
        k = session.session
        assert rows[f"/world/s{k}/truth"] == 1
        first = next(n for n, e in enumerate(events) if e.record.session == k)
        assert rows[f"/world/s{k}/estimate"] == sum(n > first for n in redraws)
    lost = sum(e.record.odometry == "fragment" for e in events)
    loops = sum(loop.accepted or loop.reason == "link" for e in events for loop in e.loops)
    assert lost > 0
    assert loops > 0
    assert rows["/events"] >= lost + loops


def test_events_match_the_map(live: tuple[Path, Both, Slam]) -> None:
    _, both, slam = live
    loops = slam.loop_closures()
    assert [loop for e in both.events for loop in e.loops] == loops
    final = slam.poses()
    last = both.events[-1]
    for session, poses in last.poses().items():
        np.testing.assert_array_equal(poses, final[session])
    for event in both.events:
        record = event.record
        assert event.features.keypoints_px.shape == (len(event.features), 2)
        assert event.image is not None
        assert event.image.shape[:2] == (180, 320)
        inliers = event.odometry_inliers
        assert inliers.size == 0 or (inliers.min() >= 0 and inliers.max() < len(event.features))
        if record.odometry == "ok":
            # The inliers shown are exactly the robust fit's (one threshold defines both).
            assert inliers.size == record.inliers > 0
        else:
            assert inliers.size == 0
        assert (event.part == -1) == bool(np.isfinite(event.pose).all())
        assert set(event.floating) >= ({event.part} - {-1})
    assert {r for e in both.events for r in (loop.reason for loop in e.loops)} <= set(
        REASON_COLOURS
    )


def test_view_cost_is_measured(live: tuple[Path, Both, Slam]) -> None:
    _, both, _ = live
    assert both.view.frames == len(both.events)
    assert both.view.seconds > 0


def test_no_observer_imports_no_rerun(tiny_dataset: Dataset) -> None:
    """Zero when off: a run without a view never imports rerun."""
    code = (
        "import sys\n"
        "from gtslam import Config, Dataset, Slam\n"
        f"d = Dataset.open({str(tiny_dataset.root)!r})\n"
        "s = Slam(Config.default('kld'), d.camera)\n"
        "for f in d.sessions[0][:3]:\n"
        "    s.insert_frame(f.image(), prior=(0, 0, 0))\n"
        "from gtslam.cli import build_parser\n"
        "build_parser()\n"
        "assert 'rerun' not in sys.modules, 'rerun imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_cli_run_records_and_view_replays(tiny_dataset: Dataset, tmp_path: Path) -> None:
    rrd, db = tmp_path / "run.rrd", tmp_path / "map.db"
    root = str(tiny_dataset.root)
    args = ["run", root, "--method", "kld", "--map", str(db), "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "a"), "--rerun", str(rrd)]) == 0
    live = entity_rows(rrd)
    replay = tmp_path / "replay.rrd"
    assert main(["view", str(db), "--dataset", root, "--rerun", str(replay), "--no-progress"]) == 0
    again = entity_rows(replay)
    # The replay draws what the run drew, plus the final estimates and their event.
    for entity, count in live.items():
        if entity.startswith("/world/s") and entity.endswith("/estimate"):
            assert again[entity] == count + 1, entity
        elif entity == "/events":
            assert again[entity] == count + 1
        elif entity != "/__properties":
            assert again[entity] == count, entity
    # Without the dataset: no images and no ground truth, everything else.
    bare = tmp_path / "bare.rrd"
    assert main(["view", str(db), "--rerun", str(bare), "--no-progress"]) == 0
    rows = entity_rows(bare)
    assert "/camera/image" not in rows
    assert not any(e.endswith("/truth") for e in rows)
    assert rows["/camera/image/keypoints"] == tiny_dataset.frame_count


def test_cli_refuses_to_replace_a_recording(
    tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    rrd = tmp_path / "kept.rrd"
    rrd.write_bytes(b"earlier recording")
    root = str(tiny_dataset.root)
    out = ["--out", str(tmp_path / "out"), "--no-progress", "--method", "odometry"]
    assert main(["run", root, *out, "--rerun", str(rrd)]) == 1
    assert "exists; pass --overwrite" in caplog.text
    assert rrd.read_bytes() == b"earlier recording"
    assert not (tmp_path / "out").exists()
    assert main(["run", root, *out, "--rerun", str(tmp_path)]) == 1
    assert "is a directory" in caplog.text
    assert main(["run", root, *out, "--rerun", str(tmp_path / "no" / "x.rrd")]) == 1
    assert "does not exist" in caplog.text
    assert main(["run", root, *out, "--rerun", str(tmp_path / "x.txt")]) == 1
    assert "an .rrd file" in caplog.text


def test_cli_view_errors(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    assert main(["view", str(tmp_path / "none.db"), "--rerun", str(tmp_path / "x.rrd")]) == 1
    assert "no such map file" in caplog.text
    bad = tmp_path / "bad.db"
    bad.write_bytes(b"not a map")
    assert main(["view", str(bad), "--rerun", str(tmp_path / "y.rrd")]) == 1


def test_replay_refuses_another_camera(
    tiny_dataset: Dataset, small_like: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    db = tmp_path / "map.db"
    root = str(tiny_dataset.root)
    assert (
        main(
            [
                "run",
                root,
                "--method",
                "odometry",
                "--map",
                str(db),
                "--out",
                str(tmp_path / "o"),
                "--no-progress",
            ]
        )
        == 0
    )
    code = main(
        [
            "view",
            str(db),
            "--dataset",
            str(small_like),
            "--rerun",
            str(tmp_path / "z.rrd"),
            "--no-progress",
        ]
    )
    assert code == 1
    assert "another camera" in caplog.text


@pytest.fixture
def small_like(tmp_path: Path) -> Path:
    """A one-session dataset through another camera (the distorted tiny preset)."""
    from gtslam.synthetic import generate_dataset

    return generate_dataset(tmp_path / "other", "tiny-distorted", seed=1, progress=False).root


def test_without_rerun_the_view_says_how_to_get_it(
    tiny_dataset: Dataset, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(ConfigError, match=r"gtslam\[view\]"):
        RerunObserver(tiny_dataset.camera, path=tmp_path / "x.rrd")


def test_observer_arguments_are_checked(tiny_dataset: Dataset, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"viewer to spawn or an \.rrd file"):
        RerunObserver(tiny_dataset.camera)
    with pytest.raises(ValueError, match="image_scale"):
        RerunObserver(tiny_dataset.camera, path=tmp_path / "a.rrd", image_scale=0)
    existing = tmp_path / "b.rrd"
    existing.write_bytes(b"x")
    from gtslam.view import check_recording_path

    with pytest.raises(OutputError):
        check_recording_path(existing, overwrite=False)
