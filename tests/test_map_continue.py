"""Persistent maps continue exactly: a map reopened in a new process (or a new ``Slam``) and fed
the remaining frames ends with the poses of one uninterrupted run (issue 8, part 1)."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

import numpy as np
import pytest
from gtslam import Config, Dataset, MapError, Slam
from gtslam.cli import main
from gtslam.place import Vocabulary
from gtslam.runner import POSE_COLUMNS

#: Map-continued poses must equal an uninterrupted run's to 1e-6 m / rad (the issue's bound);
#: replaying the stored updates in order measures 0 to 4e-16 on the tiny preset.
TOLERANCE = 1e-6


def _feed(slam: Slam, dataset: Dataset, frames: list[tuple[int, int]]) -> None:
    """Insert the dataset frames ``(session position, frame position)`` in order, starting a
    session at each new session (prior on its first frame)."""
    current = {key for key in slam.poses()}
    for s, f in frames:
        session = dataset.sessions[s]
        if session.session not in current:
            slam.new_session(session.session)
            current.add(session.session)
        frame = session[f]
        slam.insert_frame(frame.image(), frame.pose if f == 0 else None, (s, frame.index))


def _all_frames(dataset: Dataset) -> list[tuple[int, int]]:
    return [(s, f) for s, session in enumerate(dataset.sessions) for f in range(len(session))]


def _assert_same_map(a: Slam, b: Slam) -> None:
    poses_a, poses_b = a.poses(), b.poses()
    assert list(poses_a) == list(poses_b)
    for key in poses_a:
        np.testing.assert_allclose(poses_b[key], poses_a[key], rtol=0, atol=TOLERANCE)
    scores_a, scores_b = a.kld_scores(), b.kld_scores()
    for key in scores_a:
        np.testing.assert_array_equal(scores_b[key], scores_a[key])
    loops_a, loops_b = a.loop_closures(), b.loop_closures()
    assert [(x.frame, x.cand_frame, x.accepted, x.reason) for x in loops_a] == [
        (x.frame, x.cand_frame, x.accepted, x.reason) for x in loops_b
    ]
    for x, y in zip(loops_a, loops_b, strict=True):
        assert x.pose == y.pose
        if x.cov is not None:
            np.testing.assert_array_equal(x.cov, y.cov)

    def verdicts(slam: Slam) -> list[tuple[object, ...]]:
        return [
            (r.frame, r.session, r.index, r.odometry, r.reason, r.inliers, r.matches, r.step)
            for r in slam.frames()
        ] + [(r.odometry_from, r.fragment) for r in slam.frames()]

    assert verdicts(a) == verdicts(b)


@pytest.mark.parametrize(
    ("method", "profile", "vocab"),
    [
        ("kld", "default", True),
        ("kld-overlap", "paper", True),  # batch back end, two updates per frame
        ("jih", "default", True),  # stores gray images
        ("original-many", "paper", False),  # graph reset per session, vocabulary trained
        ("original-single", "default", False),  # vocabulary trained when session 0 ends
    ],
)
def test_reopened_map_continues_like_one_process(
    method: str,
    profile: str,
    vocab: bool,
    tiny_dataset: Dataset,
    vocabulary: Vocabulary,
    tmp_path: Path,
) -> None:
    config = Config.for_profile(profile, method)
    given = vocabulary if vocab else None
    frames = _all_frames(tiny_dataset)
    reference = Slam(config, tiny_dataset.camera, given)
    _feed(reference, tiny_dataset, frames)
    path = tmp_path / "map.db"
    cuts = [5, 12, 19, len(frames)]  # mid-session, at a session start, mid-session, the end
    with Slam.create(path, config, tiny_dataset.camera, given) as slam:
        _feed(slam, tiny_dataset, frames[: cuts[0]])
    for begin, end in itertools.pairwise(cuts):
        with Slam.open(path) as slam:
            _feed(slam, tiny_dataset, frames[begin:end])
    with Slam.open(path, readonly=True) as stored:
        _assert_same_map(reference, stored)
        if profile == "default":
            # tiny breaks into fragments (docs/method.md §10), and some join the map later:
            # the replay restores both the floating ones and the joins
            records = stored.frames()
            poses = np.vstack([stored.poses()[k] for k in stored.poses()])
            later = [r.frame for r in records if r.fragment > 0]
            assert later
            assert np.isnan(poses[later, 0]).any()
            if method != "original-many" and config.policy.loop_scope != "none":
                assert np.isfinite(poses[later, 0]).any()
        assert [r.source for r in stored.frames()] == [
            (s, tiny_dataset.sessions[s][f].index) for s, f in frames
        ]
        if not vocab:
            assert stored.vocabulary == reference.vocabulary


def _poses(path: Path) -> dict[tuple[int, int], np.ndarray]:
    with path.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == POSE_COLUMNS
    return {
        (int(r["session"]), int(r["frame"])): np.array([float(r[k]) for k in POSE_COLUMNS[2:]])
        for r in rows
    }


def _run(*argv: str) -> int:
    return main(["run", *argv, "--no-progress"])


def test_cli_map_in_two_runs_equals_one_run(tiny_dataset: Dataset, tmp_path: Path) -> None:
    """``--sessions 0,1 --map m.db`` then ``--sessions 2 --map m.db`` equals ``--sessions 0,1,2``
    (each ``gtslam run`` builds its own Slam; the second one only has the map file)."""
    root, m = str(tiny_dataset.root), str(tmp_path / "m.db")
    common = ["--method", "kld"]
    assert _run(root, *common, "--sessions", "0,1,2", "--out", str(tmp_path / "whole")) == 0
    assert _run(root, *common, "--sessions", "0,1", "--map", m, "--out", str(tmp_path / "a")) == 0
    first = _poses(tmp_path / "a" / "poses.csv")
    assert {s for s, _ in first} == {0, 1}
    assert _run(root, *common, "--sessions", "2", "--map", m, "--out", str(tmp_path / "b")) == 0
    for name in ("poses.csv", "poses_final.csv"):
        whole, parts = _poses(tmp_path / "whole" / name), _poses(tmp_path / "b" / name)
        assert list(parts) == list(whole)  # every session the map holds, dataset numbering
        for key, value in whole.items():
            np.testing.assert_allclose(parts[key], value, rtol=0, atol=TOLERANCE)
    for name in ("loops.csv", "times.csv"):
        whole_rows = (tmp_path / "whole" / name).read_text().splitlines()
        part_rows = (tmp_path / "b" / name).read_text().splitlines()
        assert len(part_rows) == len(whole_rows)
    # a session already complete in the map is refused; a different configuration too
    assert _run(root, *common, "--sessions", "1", "--map", m, "--out", str(tmp_path / "c")) == 1
    assert _run(root, "--method", "jih", "--map", m, "--out", str(tmp_path / "d")) == 1
    # re-running the map's last session continues nothing and changes nothing
    assert _run(root, *common, "--sessions", "2", "--map", m, "--out", str(tmp_path / "e")) == 0
    assert _poses(tmp_path / "e" / "poses_final.csv").keys() == whole.keys()


def test_cli_commit_every(tiny_dataset: Dataset, tmp_path: Path) -> None:
    root, m = str(tiny_dataset.root), tmp_path / "m.db"
    common = [root, "--method", "odometry", "--sessions", "0"]
    assert _run(*common, "--map", str(m), "--commit-every", "5", "--out", str(tmp_path / "a")) == 0
    with Slam.open(m, readonly=True) as slam:  # the last, partial batch was written at the end
        assert len(slam.frames()) == len(tiny_dataset.sessions[0])
    assert _run(*common, "--commit-every", "5", "--out", str(tmp_path / "b")) == 2  # no --map
    for bad in ("0", "-1", "x"):
        with pytest.raises(SystemExit):
            _run(*common, "--map", str(m), "--commit-every", bad, "--out", str(tmp_path / "c"))


def test_cli_unknown_session_is_an_error(tiny_dataset: Dataset, tmp_path: Path) -> None:
    argv = [str(tiny_dataset.root), "--method", "odometry", "--sessions", "0,9"]
    assert _run(*argv, "--out", str(tmp_path / "o")) == 1
    with pytest.raises(SystemExit):
        _run(str(tiny_dataset.root), "--sessions", "a,b", "--out", str(tmp_path / "o"))


def test_open_refuses_other_settings(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = tmp_path / "map.db"
    camera = tiny_dataset.camera
    with Slam.create(path, Config.default("odometry"), camera) as slam:
        _feed(slam, tiny_dataset, [(0, 0), (0, 1)])
        before = slam.poses()
    with pytest.raises(MapError, match="different configuration"):
        Slam.open(path, config=Config.default("kld"))
    with pytest.raises(MapError, match="different configuration"):
        Slam.open(path, config=Config.default("odometry").with_solver("batch"))
    other = type(camera)(camera.K * 1.01, camera.T_RC, camera.width, camera.height)
    with pytest.raises(MapError, match="different camera"):
        Slam.open(path, camera=other)
    with Slam.open(path, config=Config.default("odometry"), camera=camera) as slam:
        np.testing.assert_array_equal(slam.poses()[0], before[0])  # nothing was lost
