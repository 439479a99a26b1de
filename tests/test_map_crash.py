"""Crash safety (issue 8, part 2): a mapping process killed with SIGKILL at random moments
loses at most the frame in flight (with ``commit_every=N``, at most the N - 1 buffered frames
too); the map always reopens, its frames are a prefix of the frames fed, and continuing it
from the next unstored frame ends with the poses of one uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from gtslam import Config, Dataset, Slam
from gtslam.runner import run_dataset
from test_map_continue import _all_frames, _assert_same_map, _feed

#: SIGKILLs per test run (the issue asks for at least 20) and the seed of their timing.
KILLS = 24
SEED = 8

#: Continue the map (create it if missing) with the dataset's frames from the first unstored
#: one, as ``gtslam run --map`` does; prints "ready" once the map is open.
_CHILD = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    from gtslam import Config, Dataset
    from gtslam.mapstore import MapStore
    from gtslam.runner import run_dataset

    path, root = Path(sys.argv[1]), sys.argv[2]
    dataset = Dataset.open(root)
    config = Config.default("kld")
    sessions = None
    if path.exists():
        store = MapStore.open(path, readonly=True)
        stored = [item for item in store.history() if isinstance(item, int)]
        store.close()
        sessions = [s.session for s in dataset.sessions if s.session not in stored[:-1]]
    print("ready", flush=True)
    run_dataset(dataset, config, None, progress=False, sessions=sessions, map_path=path)
    """
)


def _sources(path: Path) -> list[tuple[int, int]]:
    with Slam.open(path, readonly=True) as slam:
        return [r.source or (-1, -1) for r in slam.frames()]


def test_sigkill_at_random_moments_loses_at_most_the_frame_in_flight(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    config = Config.default("kld")
    reference = run_dataset(tiny_dataset, config, None, progress=False)
    fed = [(s.session, f.index) for s in tiny_dataset.sessions for f in s]
    rng = np.random.default_rng(SEED)
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    kills = finished = 0
    kill_points: list[int] = []
    maps = 0
    path = tmp_path / "map0.db"
    while kills < KILLS:
        before = _sources(path) if path.exists() else []
        child = subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(path), str(tiny_dataset.root)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=env,
        )
        if kills % 6 == 5:  # now and then, during start-up or while the map is replayed
            time.sleep(rng.uniform(0.0, 1.0))
        else:
            assert child.stdout is not None
            assert child.stdout.readline().strip() == b"ready"
            time.sleep(rng.uniform(0.0, 1.5))
        killed = child.poll() is None
        if killed:
            child.send_signal(signal.SIGKILL)
            kills += 1
        _, stderr = child.communicate(timeout=120)
        if child.returncode not in (0, -signal.SIGKILL):
            pytest.fail(f"the child failed: {stderr.decode()}")
        if not path.exists():
            continue  # killed before the map file was created
        stored = _sources(path)  # the map reopens, whatever the moment of the kill
        assert stored == fed[: len(stored)]  # a prefix of the frames fed
        assert len(stored) >= len(before)  # nothing stored earlier was lost
        if killed:
            kill_points.append(len(stored))
        if len(stored) == len(fed):
            with Slam.open(path, readonly=True) as slam:
                poses = slam.poses()
                assert len(slam.loop_closures()) == len(reference.loops)
            for session, expected in reference.final.items():
                np.testing.assert_allclose(poses[session], expected, rtol=0, atol=1e-6)
            finished += 1
            maps += 1
            path = tmp_path / f"map{maps}.db"
    # The kills landed at several points of several whole runs (the points depend on the
    # machine's speed; measured 9-12 distinct stored-frame counts on a busy 2-core machine).
    assert finished >= 2
    assert len(set(kill_points)) >= 4, kill_points


#: Feed the first ``sys.argv[3]`` frames of the dataset to a new kld map with
#: ``commit_every=3`` (no vocabulary: it is trained when session 0 ends), then wait to be killed.
_BATCH_CHILD = textwrap.dedent(
    """
    import sys
    import time

    sys.path.insert(0, sys.argv[4])
    from gtslam import Config, Dataset, Slam
    from test_map_continue import _all_frames, _feed

    dataset = Dataset.open(sys.argv[2])
    slam = Slam.create(sys.argv[1], Config.default("kld"), dataset.camera, commit_every=3)
    _feed(slam, dataset, _all_frames(dataset)[: int(sys.argv[3])])
    print("fed", flush=True)
    time.sleep(600)
    """
)


def test_sigkill_with_commit_every_loses_only_buffered_frames(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    frames = _all_frames(tiny_dataset)
    first = len(tiny_dataset.sessions[0])
    stored = first + 3  # session 0 (committed by new_session), then one batch of 3
    path = tmp_path / "map.db"
    tests = str(Path(__file__).parent)
    argv = [sys.executable, "-c", _BATCH_CHILD, str(path), str(tiny_dataset.root)]
    child = subprocess.Popen(
        [*argv, str(stored + 2), tests], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == b"fed"
        assert len(_sources(path)) == stored  # what a reader sees while the writer runs
    finally:
        child.send_signal(signal.SIGKILL)
        _, stderr = child.communicate(timeout=120)
    assert child.returncode == -signal.SIGKILL, stderr.decode()
    expected = [(s, tiny_dataset.sessions[s][f].index) for s, f in frames[:stored]]
    assert _sources(path) == expected  # the two buffered frames are lost, nothing else
    with Slam.open(path, commit_every=3) as slam:
        _feed(slam, tiny_dataset, frames[stored:])
    reference = Slam(Config.default("kld"), tiny_dataset.camera)
    _feed(reference, tiny_dataset, frames)
    with Slam.open(path, readonly=True) as continued:
        _assert_same_map(reference, continued)
