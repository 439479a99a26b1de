"""Maps that cannot be lost or poisoned (issues 22 and 23): a closed map refuses writes, one
writer per map file whatever name reaches it, threads never corrupt a map, the lock file and
the map's temporary files are never followed, a full disk gives one clear error and a map that
continues, and a map in a read-only folder can still be read."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from gtslam import Config, Dataset, FrameInput, MapError, Slam


def _stored_frames(path: Path) -> list[int]:
    with Slam.open(path, readonly=True) as slam:
        return [len(p) for p in slam.poses().values()]


def _map(path: Path, dataset: Dataset, frames: int = 3, method: str = "odometry") -> Path:
    """A closed map of the first ``frames`` frames of session 0."""
    with Slam.create(path, Config.default(method), dataset.camera) as slam:
        slam.new_session(0)
        for frame in dataset.sessions[0][:frames]:
            slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)
    return path


def _python(script: str, path: Path, preexec: Callable[[], None] | None = None) -> str:
    """The output of ``script`` run with ``path`` in another Python process."""
    done = subprocess.run(
        [sys.executable, "-c", script, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=preexec,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


_WRITER = textwrap.dedent(
    """
    import sys
    from gtslam import MapError, Slam
    try:
        Slam.open(sys.argv[1]).close()
        print("opened")
    except MapError as error:
        print("refused", error)
    """
)


def _writer(path: Path) -> str:
    """Try to open ``path`` for writing in another process: ``"opened"`` or ``"refused"``."""
    return _python(_WRITER, path).split()[0]


# --- item 1: a closed map refuses every write ---------------------------------------------


@pytest.mark.parametrize("stored", [True, False], ids=["map-file", "in-memory"])
def test_a_closed_map_refuses_every_write(
    stored: bool, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = tmp_path / "map.db"
    config, camera = Config.default("odometry"), tiny_dataset.camera
    first, second = tiny_dataset.sessions[0][:2]
    slam = Slam.create(path, config, camera) if stored else Slam(config, camera)
    with slam:
        slam.new_session(0)
        slam.insert_frame(first.image(), first.pose)
    writes: list[Callable[[], object]] = [
        lambda: slam.insert_frame(second.image()),
        lambda: slam.new_session(1),
        lambda: list(slam.insert_frames([FrameInput(second.image)])),
    ]
    for write in writes:
        with pytest.raises(MapError, match="closed"):
            write()
    assert [len(p) for p in slam.poses().values()] == [1]  # still readable, unchanged
    if stored:
        assert _stored_frames(path) == [1]


# --- item 2: one writer per file, whatever name reaches it ----------------------------------


@pytest.mark.parametrize("name", ["symlink", "hardlink"])
def test_a_second_name_of_the_map_gets_no_second_writer(
    name: str, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = _map(tmp_path / "map.db", tiny_dataset)
    other = tmp_path / "elsewhere" / "alias.db"
    other.parent.mkdir()
    with Slam.open(path) as writer:
        if name == "symlink":
            other.symlink_to(path)
        else:  # made while the writer works (a writer refuses a map that has two names)
            os.link(path, other)
        with pytest.raises(MapError, match=r"already open for writing|has 2 names"):
            Slam.open(other)  # the same process
        assert _writer(other) == "refused"  # another process
        with pytest.raises(MapError):
            Slam.create(other, Config.default("odometry"), tiny_dataset.camera, overwrite=True)
        frame = tiny_dataset.sessions[0][3]
        writer.insert_frame(frame.image())
    assert _stored_frames(path) == [4]  # nothing of the writer's session was lost


def test_a_map_is_written_through_one_name_only(tiny_dataset: Dataset, tmp_path: Path) -> None:
    # SQLite keeps the journal beside the name it opens: two names would mean two journals.
    path = _map(tmp_path / "map.db", tiny_dataset)
    os.link(path, tmp_path / "alias.db")
    for name in (path, tmp_path / "alias.db"):
        with pytest.raises(MapError, match="has 2 names"):
            Slam.open(name)
        assert _stored_frames(name) == [3]  # readers are welcome
    (tmp_path / "alias.db").unlink()
    Slam.open(path).close()


def test_the_lock_goes_with_the_writer_and_the_map_is_readable_meanwhile(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = _map(tmp_path / "map.db", tiny_dataset)
    link = tmp_path / "link.db"
    link.symlink_to(path)
    with Slam.open(link):
        assert _stored_frames(path) == [3]
        assert _writer(path) == "refused"
    assert _writer(path) == "opened"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.db", "map.db"]  # no lock file


# --- item 3: threads ------------------------------------------------------------------------


@pytest.fixture
def frequent_switches() -> Iterator[None]:
    """Switch threads as often as possible, so that unsynchronised code interleaves."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(interval)


@pytest.mark.usefixtures("frequent_switches")
def test_threads_inserting_into_one_slam_never_corrupt_it(tiny_dataset: Dataset) -> None:
    slam = Slam(Config.default("odometry"), tiny_dataset.camera)
    slam.new_session(0)
    images = [frame.image() for frame in tiny_dataset.sessions[0]]
    start = threading.Barrier(4)
    errors: list[BaseException] = []

    def insert(part: int) -> None:
        start.wait()
        try:
            for image in images[part::4] * 2:
                slam.insert_frame(image)
        except BaseException as error:  # collected, the test fails on it below
            errors.append(error)

    threads = [threading.Thread(target=insert, args=(part,)) for part in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    records = slam.frames()
    assert len(records) == 2 * len(images)
    assert [r.frame for r in records] == list(range(len(records)))
    assert [r.index for r in records] == list(range(len(records)))
    assert len(slam.poses()[0]) == len(records)


def test_a_map_may_be_written_from_another_thread(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = tmp_path / "map.db"
    slam = Slam.create(path, Config.default("odometry"), tiny_dataset.camera)
    frames = tiny_dataset.sessions[0][:3]
    errors: list[BaseException] = []

    def feed() -> None:
        try:
            slam.new_session(0)
            for frame in frames:
                slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)
        except BaseException as error:  # collected, the test fails on it below
            errors.append(error)

    worker = threading.Thread(target=feed)
    worker.start()
    worker.join()
    slam.close()
    assert errors == []
    assert _stored_frames(path) == [3]


def test_observe_runs_while_the_map_is_busy(tiny_dataset: Dataset) -> None:
    slam = Slam(Config.default("kld"), tiny_dataset.camera)
    image = tiny_dataset.sessions[0][0].image()
    observed: list[object] = []
    with slam._lock:  # another thread is inside insert_frame
        worker = threading.Thread(target=lambda: observed.append(slam.observe(image)))
        worker.start()
        worker.join(timeout=60)
        assert observed, "observe waited for the map"


# --- item 6: nothing planted beside a map is followed ----------------------------------------


def test_a_planted_lock_file_symlink_is_never_followed(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    path = tmp_path / "map.db"
    (tmp_path / "map.db.lock").symlink_to(victim)
    _map(path, tiny_dataset)
    with Slam.open(path):
        pass
    assert victim.read_text() == "keep me"


@pytest.mark.parametrize("suffix", ["-wal", "-shm"])
def test_a_planted_journal_symlink_is_refused(
    suffix: str, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    path = _map(tmp_path / "map.db", tiny_dataset)
    Path(f"{path}{suffix}").symlink_to(victim)
    for readonly in (False, True):
        with pytest.raises(MapError, match=f"map.db{suffix} is a symbolic link"):
            Slam.open(path, readonly=readonly)
    assert victim.read_text() == "keep me"


@pytest.mark.parametrize("kind", ["symlink", "fifo", "folder", "other file"])
def test_create_replaces_only_a_map_file(kind: str, tiny_dataset: Dataset, tmp_path: Path) -> None:
    target = tmp_path / "map.db"
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    if kind == "symlink":
        target.symlink_to(victim)
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "folder":
        target.mkdir()
    else:
        target.write_text("not a map")
    with pytest.raises(MapError, match="overwrite replaces only a map file"):
        Slam.create(target, Config.default("odometry"), tiny_dataset.camera, overwrite=True)
    assert victim.read_text() == "keep me"
    assert target.is_symlink() == (kind == "symlink")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.db", "precious.txt"]


def test_create_overwrite_replaces_a_map_whole(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = _map(tmp_path / "map.db", tiny_dataset, frames=4)
    with Slam.create(path, Config.default("odometry"), tiny_dataset.camera, overwrite=True):
        pass
    assert _stored_frames(path) == []
    assert {p.name for p in tmp_path.iterdir()} <= {"map.db", "map.db-wal", "map.db-shm"}


# --- item 14: a full disk -------------------------------------------------------------------


def test_a_full_disk_gives_one_map_error_and_the_map_continues(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = tmp_path / "map.db"
    frames = tiny_dataset.sessions[0]
    slam = Slam.create(path, Config.default("kld"), tiny_dataset.camera)
    slam.new_session(0)
    slam.insert_frame(frames[0].image(), frames[0].pose)
    # SQLite's own limit on the file's pages gives the error a full disk gives (SQLITE_FULL).
    pages = slam._sink._db.execute("PRAGMA page_count").fetchone()[0]  # type: ignore[union-attr]
    slam._sink._db.execute(f"PRAGMA max_page_count = {pages + 2}")  # type: ignore[union-attr]
    inserted = 1
    error = None
    for frame in frames[1:]:
        try:
            slam.insert_frame(frame.image())
        except MapError as caught:
            error = caught
            break
        inserted += 1
    assert error is not None
    assert "the disk is full" in str(error)
    assert "rollback" not in str(error).lower()
    with pytest.raises(MapError, match="reopen the map"):  # its memory is ahead of the file
        slam.insert_frame(frames[-1].image())
    slam.close()
    assert _stored_frames(path) == [inserted]  # every frame before the failed one
    with Slam.open(path) as resumed:  # and it continues from there
        for frame in frames[inserted:]:
            resumed.insert_frame(frame.image())
    assert _stored_frames(path) == [len(frames)]


# --- item 15: session ids and read-only folders ----------------------------------------------


def test_a_session_id_beyond_int64_is_refused_before_anything_changes(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = tmp_path / "map.db"
    with Slam.create(path, Config.default("odometry"), tiny_dataset.camera) as slam:
        for bad in (2**63, -(2**63) - 1):
            with pytest.raises(ValueError, match="64-bit"):
                slam.new_session(bad)
        slam.new_session(2**63 - 1)
        slam.insert_frame(tiny_dataset.sessions[0][0].image(), (0.0, 0.0, 0.0))
    with Slam.open(path, readonly=True) as reader:
        assert list(reader.poses()) == [2**63 - 1]


_AS_READER = textwrap.dedent(
    """
    import sys
    from gtslam import MapError, Slam
    with Slam.open(sys.argv[1], readonly=True) as slam:
        print(sum(len(p) for p in slam.poses().values()))
    try:
        Slam.open(sys.argv[1])
    except MapError as error:
        print("refused:", error)
    """
)


def _drop_file_capabilities() -> None:  # pragma: no cover (runs in the child)
    """Make root subject to file permissions, as every other user (Linux: drop
    CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH from the bounding set before exec)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _without_write_access(folder: Path, script: str, path: Path) -> str:
    """Run ``script`` on ``path`` in a process that may not write ``folder`` (read-only; as
    root, without the capabilities that override file permissions)."""
    folder.chmod(0o555)
    try:
        return _python(script, path, _drop_file_capabilities if os.geteuid() == 0 else None)
    finally:
        folder.chmod(0o755)


def test_a_map_in_a_read_only_folder_is_read_and_not_written(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    path = _map(tmp_path / "map.db", tiny_dataset)
    lines = _without_write_access(tmp_path, _AS_READER, path).splitlines()
    assert lines[0] == "3"
    assert lines[1].startswith("refused:")
    assert "folder is read-only" in lines[1]
