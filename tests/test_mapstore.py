"""The SQLite map store (issue 8): file format, writer lock and readers, and bad input, which
always gets a clear error and never loses what is already stored."""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import sqlite3
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam import (
    Config,
    Dataset,
    DatasetError,
    FrameError,
    GtslamError,
    MapError,
    PlaceDatabase,
    Slam,
    Vocabulary,
)
from gtslam.cli import main
from gtslam.features import extract_features
from gtslam.mapstore import FORMAT_VERSION, MapStore, StoredFrame
from gtslam.place import BowVector
from gtslam.texture import HistogramAccumulator
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


def _feed(slam: Slam, dataset: Dataset, session: int, count: int, start: int = 0) -> None:
    frames = dataset.sessions[session]
    if start == 0:
        slam.new_session(frames.session)
    for position in range(start, start + count):
        frame = frames[position]
        slam.insert_frame(frame.image(), frame.pose if position == 0 else None)


@pytest.fixture(scope="module")
def stored_map(
    tiny_dataset: Dataset, vocabulary: Vocabulary, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """A closed kld map of 6 + 3 frames over two sessions."""
    path = tmp_path_factory.mktemp("map") / "map.db"
    with Slam.create(path, Config.default("kld"), tiny_dataset.camera, vocabulary) as slam:
        _feed(slam, tiny_dataset, 0, 6)
        _feed(slam, tiny_dataset, 1, 3)
    return path


@pytest.fixture
def map_copy(stored_map: Path, tmp_path: Path) -> Path:
    path = tmp_path / "map.db"
    shutil.copyfile(stored_map, path)
    return path


def _poses(path: Path) -> dict[int, np.ndarray]:
    with Slam.open(path, readonly=True) as slam:
        return slam.poses()


def _assert_poses_equal(a: dict[int, np.ndarray], b: dict[int, np.ndarray]) -> None:
    assert list(a) == list(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


# --- the file ----------------------------------------------------------------------------------


def test_file_layout(stored_map: Path, vocabulary: Vocabulary, tiny_dataset: Dataset) -> None:
    db = sqlite3.connect(f"{stored_map.as_uri()}?mode=ro", uri=True)
    try:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        meta = dict(db.execute("SELECT key, value FROM meta"))
        assert int(meta["format_version"]) == FORMAT_VERSION
        assert Config.from_dict(tomllib.loads(meta["config"])) == Config.default()
        assert Vocabulary.from_bytes(meta["vocabulary"]) == vocabulary
        assert meta["baseline_session"] == "0"
        assert db.execute("SELECT session FROM sessions ORDER BY position").fetchall() == [
            (0,),
            (1,),
        ]
        rows = db.execute("SELECT frame, session, idx, n, descriptors FROM frames").fetchall()
        assert [r[:3] for r in rows] == [(f, 0, f) for f in range(6)] + [
            (6 + i, 1, i) for i in range(3)
        ]
        first = extract_features(tiny_dataset.sessions[0][0].image(), tiny_dataset.camera)
        assert rows[0][3] == len(first)
        assert rows[0][4] == first.descriptors.tobytes()
        # The file keeps the pixel keypoints that the map in memory does not.
        (pixels,) = db.execute("SELECT keypoints FROM frames WHERE frame = 0").fetchone()
        assert pixels == first.keypoints_px.tobytes()
        with Slam.open(stored_map, readonly=True) as reopened:
            kept = reopened._state.features[0]
            np.testing.assert_array_equal(kept.descriptors, first.descriptors)
            assert kept.keypoints_px.shape == (0, 2)
        ops = db.execute("SELECT kind, graph FROM factors ORDER BY seq").fetchall()
        kinds = [kind for kind, _ in ops]
        # frame 0: its prior, its guess and one back-end update; then odometry factors
        assert kinds[:3] == ["prior", "guess", "update"]
        assert kinds[3:6] == ["between", "guess", "update"]
        # one iSAM2 update of the map's graph per kld frame (a fragment's graph has its own)
        assert ops.count(("update", -1)) == 9
        assert {graph for _, graph in ops} - {-1} == {
            key_a
            for kind, key_a in db.execute("SELECT kind, key_a FROM factors")
            if kind == "fragment"
        }
        cells = db.execute("SELECT verdict, track, part, thumbnail, thumbnail_shape FROM frames")
        for verdict, track, part, thumb, shape in cells:
            assert set(json.loads(verdict)) == {
                "reason",
                "inliers",
                "matches",
                "from",
                "step",
                "fragment",
            }
            assert set(json.loads(track)) == {"verified", "pending", "has_step", "fragments"}
            rows_px, cols_px, factor = json.loads(shape)
            assert len(thumb) == rows_px * cols_px <= 7000
            assert factor >= 1
            assert isinstance(part, int)
    finally:
        db.close()


def test_create_refuses_an_existing_file(stored_map: Path, tiny_dataset: Dataset) -> None:
    before = stored_map.read_bytes()
    with pytest.raises(MapError, match="already exists"):
        Slam.create(stored_map, Config.default("kld"), tiny_dataset.camera)
    assert stored_map.read_bytes() == before


def test_create_overwrite_and_empty_sessions(map_copy: Path, tiny_dataset: Dataset) -> None:
    """A session without frames and a session of one frame are stored and continue."""
    with Slam.create(map_copy, Config.default("odometry"), tiny_dataset.camera, overwrite=True):
        pass
    with Slam.open(map_copy) as slam:
        assert slam.poses() == {}
        slam.new_session(4)  # empty
        slam.new_session(5)
        frame = tiny_dataset.sessions[0][0]
        slam.insert_frame(frame.image(), frame.pose)  # a session of one frame
    with Slam.open(map_copy) as slam:
        poses = slam.poses()
        assert [len(poses[k]) for k in (4, 5)] == [0, 1]
        np.testing.assert_allclose(poses[5][0], frame.pose, atol=1e-2)
        slam.new_session()
        assert slam.poses().keys() == {4, 5, 6}
    assert _poses(map_copy).keys() == {4, 5, 6}


def _stored_frames(path: Path) -> list[StoredFrame]:
    store = MapStore.open(path, readonly=True)
    try:
        return [item for item in store.history() if isinstance(item, StoredFrame)]
    finally:
        store.close()


@pytest.mark.parametrize("method", ["kld", "kld-gray", "jih"])
def test_frame_histograms(method: str, tiny_dataset: Dataset, tmp_path: Path) -> None:
    """The KLD methods store each frame's own histogram counts of the image the KLD scores."""
    path = tmp_path / "map.db"
    with Slam.create(path, Config.default(method), tiny_dataset.camera) as slam:
        _feed(slam, tiny_dataset, 0, 2)
        _feed(slam, tiny_dataset, 1, 1)
    store = MapStore.open(path, readonly=True)
    try:
        histograms = store.frame_histograms()
    finally:
        store.close()
    if method == "jih":
        assert histograms == {}
        assert all(frame.histogram is None for frame in _stored_frames(path))
        return
    images = [tiny_dataset.sessions[s][f].image() for s, f in ((0, 0), (0, 1), (1, 0))]
    assert list(histograms) == [0, 1, 2]
    for image, counts in zip(images, histograms.values(), strict=True):
        if method == "kld-gray":
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        expected = HistogramAccumulator()
        expected.add(image)
        assert counts.dtype == np.uint64
        np.testing.assert_array_equal(counts, expected.counts())
        channels = 1 if method == "kld-gray" else 3
        assert counts.shape == (channels, 256)
        np.testing.assert_array_equal(
            counts.sum(axis=1), [image.shape[0] * image.shape[1]] * channels
        )


def test_bow_vectors_are_stored_and_replayed(
    stored_map: Path, vocabulary: Vocabulary, monkeypatch: pytest.MonkeyPatch
) -> None:
    frames = _stored_frames(stored_map)
    for frame in frames:
        assert frame.bow is not None
        expected = vocabulary.transform(frame.features.descriptors)
        assert frame.bow.words.dtype == np.uint32
        np.testing.assert_array_equal(frame.bow.words, expected.words)
        np.testing.assert_array_equal(frame.bow.weights, expected.weights)
    added: list[object] = []
    original = PlaceDatabase.add
    monkeypatch.setattr(
        PlaceDatabase, "add", lambda self, item: (added.append(item), original(self, item))[1]
    )
    with Slam.open(stored_map, readonly=True):
        pass
    assert len(added) == len(frames)
    assert all(isinstance(item, BowVector) for item in added)  # not transformed again


def test_bow_vectors_of_the_first_session_are_written_when_it_ends(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """Without a vocabulary the first session's frames have none until it ends (the vocabulary
    is trained from them, stored with the next session); odometry frames never have one."""
    for method in ("kld", "original-many", "odometry"):
        path = tmp_path / f"{method}.db"
        with Slam.create(path, Config.default(method), tiny_dataset.camera, commit_every=2) as slam:
            _feed(slam, tiny_dataset, 0, 3)
            slam.flush()
            assert [frame.bow for frame in _stored_frames(path)] == [None] * 3
            _feed(slam, tiny_dataset, 1, 2)
            vocabulary = slam.vocabulary
        frames = _stored_frames(path)
        if method == "odometry":
            assert [frame.bow for frame in frames] == [None] * 5
            continue
        assert vocabulary is not None
        stored = [f for f in frames if f.record.session == 1 or method == "kld"]
        assert [f.bow is None for f in frames] == [f not in stored for f in frames]
        for frame in stored:
            expected = vocabulary.transform(frame.features.descriptors)
            assert frame.bow is not None
            np.testing.assert_array_equal(frame.bow.words, expected.words)
            np.testing.assert_array_equal(frame.bow.weights, expected.weights)


# --- transaction batches ----------------------------------------------------------------------


def test_commit_every_batches_frames(
    tiny_dataset: Dataset, vocabulary: Vocabulary, tmp_path: Path
) -> None:
    path = tmp_path / "map.db"
    config, camera = Config.default("kld"), tiny_dataset.camera
    visible = []
    with Slam.create(path, config, camera, vocabulary, commit_every=3) as slam:
        slam.new_session(0)
        for position in range(7):
            frame = tiny_dataset.sessions[0][position]
            slam.insert_frame(frame.image(), frame.pose if position == 0 else None)
            visible.append(len(_stored_frames(path)))
        assert visible == [0, 0, 3, 3, 3, 6, 6]  # after every 3rd frame only
        with Slam.open(path, readonly=True) as reader:  # a reader replays what is committed
            assert len(reader.frames()) == 6
        slam.flush()
        assert len(_stored_frames(path)) == 7
        slam.flush()  # nothing buffered: nothing to do
        _feed(slam, tiny_dataset, 0, 2, start=7)
        assert len(_stored_frames(path)) == 7
        slam.new_session(1)  # commits the buffered frames with the session
        assert len(_stored_frames(path)) == 9
        frame = tiny_dataset.sessions[1][0]
        slam.insert_frame(frame.image(), frame.pose)
        assert len(_stored_frames(path)) == 9
        poses = slam.poses()
    assert len(_stored_frames(path)) == 10  # leaving the with block flushes
    _assert_poses_equal(_poses(path), poses)
    with Slam.open(path, commit_every=2) as slam:  # a per-process setting, not stored
        _feed(slam, tiny_dataset, 1, 1, start=1)
        assert len(_stored_frames(path)) == 10
        slam.close()
        slam.close()  # a second close does nothing
    assert len(_stored_frames(path)) == 11


def test_commit_every_must_be_a_positive_integer(tiny_dataset: Dataset, tmp_path: Path) -> None:
    path = tmp_path / "map.db"
    config, camera = Config.default("odometry"), tiny_dataset.camera
    for bad, error in ((0, ValueError), (-2, ValueError), (1.5, TypeError), (True, TypeError)):
        with pytest.raises(error, match="commit_every must be a positive integer"):
            Slam.create(path, config, camera, commit_every=bad)
        assert not path.exists()
    Slam.create(path, config, camera, commit_every=np.int64(4)).close()
    with pytest.raises(ValueError, match="commit_every"):
        Slam.open(path, commit_every=0)
    with Slam.open(path):  # the refused open took no lock
        pass


# --- concurrency ------------------------------------------------------------------------------

_READER = textwrap.dedent(
    """
    import sys
    from gtslam import MapError, Slam
    try:
        with Slam.open(sys.argv[1], readonly=sys.argv[2] == "ro") as slam:
            print(sum(len(p) for p in slam.poses().values()))
    except MapError as error:
        print("refused:", error)
    """
)


def _other_process(path: Path, mode: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", _READER, str(path), mode],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return done.stdout.strip()


def test_reader_beside_writer_and_second_writer_refused(
    map_copy: Path, tiny_dataset: Dataset
) -> None:
    import os

    with Slam.open(map_copy) as writer:
        assert _other_process(map_copy, "ro") == "9"
        refused = _other_process(map_copy, "rw")
        assert refused.startswith("refused:")
        assert f"by process {os.getpid()}" in refused
        with pytest.raises(MapError, match="already open for writing"):
            Slam.open(map_copy)  # also within one process
        _feed(writer, tiny_dataset, 1, 2, start=3)
        assert _other_process(map_copy, "ro") == "11"  # a reader sees each committed frame
        with Slam.open(map_copy, readonly=True) as reader:
            np.testing.assert_array_equal(reader.poses()[1], writer.poses()[1])
            with pytest.raises(MapError, match="read-only"):
                reader.new_session()
            with pytest.raises(MapError, match="read-only"):
                reader.insert_frame(tiny_dataset.sessions[1][5].image())
    assert _other_process(map_copy, "rw") == "11"  # the lock went with the writer


# --- bad input --------------------------------------------------------------------------------


def test_bad_frames_are_refused_and_nothing_is_stored(
    map_copy: Path, tiny_dataset: Dataset
) -> None:
    before = _poses(map_copy)
    image = tiny_dataset.sessions[1][3].image()
    with Slam.open(map_copy) as slam:
        with pytest.raises(TypeError, match="uint8"):
            slam.insert_frame(image.astype(np.float32))
        with pytest.raises(FrameError, match="320x180"):
            slam.insert_frame(image[:100])
        with pytest.raises(FrameError, match=r"\(H, W, 3\)"):
            slam.insert_frame(image[:, :, 0])
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(FrameError, match="finite"):
                slam.insert_frame(image, prior=(0.0, bad, 0.0))
        assert issubclass(FrameError, GtslamError)
        assert issubclass(FrameError, ValueError)
    _assert_poses_equal(_poses(map_copy), before)


def test_corrupt_image_in_a_continued_run_keeps_the_map(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    data = tmp_path / "data"
    shutil.copytree(tiny_dataset.root, data)
    corrupt = Dataset.open(data).sessions[1][4].image_path
    corrupt.write_bytes(corrupt.read_bytes()[:50])
    m = str(tmp_path / "m.db")
    argv = ["run", str(data), "--method", "odometry", "--map", m, "--no-progress"]
    assert main([*argv, "--sessions", "0", "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--sessions", "1", "--out", str(tmp_path / "b")]) == 1
    poses = _poses(Path(m))
    assert [len(poses[k]) for k in (0, 1)] == [12, 4]  # every frame before the corrupt one


def test_not_a_map_is_refused(tmp_path: Path, rng: np.random.Generator) -> None:
    missing = tmp_path / "missing.db"
    with pytest.raises(MapError, match="no such map file"):
        Slam.open(missing)
    garbage = tmp_path / "garbage.db"
    garbage.write_bytes(rng.integers(0, 256, 5000, dtype=np.uint8).tobytes())
    before = garbage.read_bytes()
    for readonly in (True, False):
        with pytest.raises(MapError, match="not a readable map"):
            Slam.open(garbage, readonly=readonly)
    assert garbage.read_bytes() == before
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE t (x)")
    db.close()
    with pytest.raises(MapError, match="not a gtslam map"):
        Slam.open(other)
    empty = tmp_path / "empty.db"
    empty.touch()
    with pytest.raises(MapError):
        Slam.open(empty)


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9])
def test_truncated_map_is_refused(map_copy: Path, keep: float) -> None:
    data = map_copy.read_bytes()
    truncated = map_copy.with_name("truncated.db")
    truncated.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(MapError):
        Slam.open(truncated)
    assert truncated.read_bytes() == data[: int(len(data) * keep)]
    assert _poses(map_copy)  # the original is untouched


def test_corrupt_pages_are_refused(map_copy: Path) -> None:
    """A zeroed page anywhere but the header is refused, unless it is a free page (SQLite's
    freelist), whose loss changes nothing."""
    expected = _poses(map_copy)
    data = bytearray(map_copy.read_bytes())
    page = 4096
    refused = 0
    for start in range(page, len(data), page):
        broken = bytearray(data)
        broken[start : start + page] = bytes(page)
        path = map_copy.with_name(f"broken{start}.db")
        path.write_bytes(bytes(broken))
        try:
            poses = _poses(path)
        except MapError:
            refused += 1
        else:
            _assert_poses_equal(poses, expected)
    with sqlite3.connect(f"{map_copy.as_uri()}?mode=ro", uri=True) as db:
        free = db.execute("PRAGMA freelist_count").fetchone()[0]
    db.close()
    assert refused >= len(data) // page - 1 - free


def test_corrupt_content_fails_its_checksum(map_copy: Path) -> None:
    """Bytes changed inside a row (which SQLite's structural checks cannot see) are refused."""
    statements = [
        "UPDATE frames SET descriptors = CAST(substr(descriptors, 1, 99) || x'ff' || "
        "substr(descriptors, 101) AS BLOB) WHERE frame = 3",
        "UPDATE frames SET kld = kld + 1e-9 WHERE frame = 7",
        "UPDATE frames SET histogram = zeroblob(length(histogram)) WHERE frame = 2",
        "UPDATE frames SET bow_weights = zeroblob(length(bow_weights)) WHERE frame = 5",
        "UPDATE frames SET bow_words = NULL, bow_weights = NULL WHERE frame = 6",
        "UPDATE factors SET measurement = '[0.1, 0.0, 0.0]' WHERE seq = 4",
        "UPDATE meta SET value = replace(value, 'window_frames = 30', 'window_frames = 31') "
        "WHERE key = 'config'",
        "UPDATE meta SET value = CAST(substr(value, 1, 10) || x'01' || substr(value, 12) AS BLOB) "
        "WHERE key = 'baseline'",
    ]
    for number, statement in enumerate(statements):
        path = map_copy.with_name(f"content{number}.db")
        shutil.copyfile(map_copy, path)
        with sqlite3.connect(path) as db:
            assert db.execute(statement).rowcount == 1
        db.close()
        with pytest.raises(MapError, match="checksum"):
            Slam.open(path)


def test_a_map_from_before_live_frames_continues_without_it(map_copy: Path) -> None:
    """A map whose stored configuration has no ``session.live_frames`` (written before it
    existed) reopens with ``live_frames = None``, the freezing it was built with."""
    from gtslam.mapstore import _crc

    with sqlite3.connect(map_copy) as db:
        meta = dict(db.execute("SELECT key, value FROM meta"))
        config = "\n".join(
            line for line in meta["config"].splitlines() if not line.startswith("live_frames")
        )
        assert config != meta["config"]
        crc = _crc([meta["format_version"], config, meta["camera"]])
        db.execute("UPDATE meta SET value = ? WHERE key = 'config'", (config,))
        db.execute("UPDATE meta SET value = ? WHERE key = 'header_crc'", (str(crc),))
    db.close()
    with Slam.open(map_copy, readonly=True) as slam:
        assert slam.config.session.live_frames is None
        assert slam.config.session.live_sessions == Config.default().session.live_sessions


def test_corrupt_rows_are_refused(map_copy: Path) -> None:
    statements = [
        "UPDATE frames SET descriptors = x'00' WHERE frame = 3",
        "UPDATE frames SET loops = 'not json' WHERE frame = 2",
        "UPDATE factors SET covariance = '[1, 2]' WHERE seq = 4",
        "UPDATE factors SET kind = 'teleport' WHERE seq = 5",
        "UPDATE frames SET odometry = 'psychic' WHERE frame = 1",
        "DELETE FROM frames WHERE frame = 4",
        "UPDATE meta SET value = 'x = ' WHERE key = 'config'",
        "UPDATE meta SET value = x'0102' WHERE key = 'vocabulary'",
        "UPDATE meta SET value = '{}' WHERE key = 'camera'",
        "DELETE FROM meta WHERE key = 'format_version'",
        "UPDATE factors SET covariance = '[1,0,0,0,-1,0,0,0,1]' WHERE kind = 'between'",
    ]
    for number, statement in enumerate(statements):
        path = map_copy.with_name(f"rows{number}.db")
        shutil.copyfile(map_copy, path)
        with sqlite3.connect(path) as db:
            db.execute(statement)
        db.close()
        with pytest.raises(MapError):
            Slam.open(path)


def test_newer_format_is_refused(map_copy: Path) -> None:
    with sqlite3.connect(map_copy) as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (FORMAT_VERSION + 1,))
    db.close()
    with pytest.raises(MapError, match="newer"):
        Slam.open(map_copy)


@pytest.mark.parametrize("version", ["1", "2"])
def test_older_formats_are_refused_naming_both_versions(map_copy: Path, version: str) -> None:
    """Format 2 maps lack the fit checks' verdicts, thumbnails and fragments; format 1 came
    from development builds. Both are refused, read-only too, and the file is untouched."""
    assert FORMAT_VERSION == 3
    with sqlite3.connect(map_copy) as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (version,))
    db.close()
    before = map_copy.read_bytes()
    for readonly in (True, False):
        message = f"map format version {version} was written by an older gtslam .*format 3"
        with pytest.raises(MapError, match=message):
            Slam.open(map_copy, readonly=readonly)
    assert map_copy.read_bytes() == before


def test_store_errors_are_gtslam_errors() -> None:
    assert issubclass(MapError, GtslamError)


# --- fuzzing ------------------------------------------------------------------------------


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=8192))
def test_random_bytes_never_crash_the_reader(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "fuzz.db"
    path.write_bytes(b"SQLite format 3\x00" + data if data[:1] == b"\x00" else data)
    with contextlib.suppress(MapError):
        MapStore.open(path, readonly=True).close()


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_mutated_maps_open_or_raise_map_error(
    stored_map: Path, tmp_path: Path, data: st.DataObject
) -> None:
    original = stored_map.read_bytes()
    mutated = bytearray(original)
    for _ in range(data.draw(st.integers(1, 8))):
        position = data.draw(st.integers(0, len(mutated) - 1))
        mutated[position] = data.draw(st.integers(0, 255))
    path = tmp_path / "mutated.db"
    path.write_bytes(bytes(mutated))
    with contextlib.suppress(MapError), Slam.open(path, readonly=True) as slam:
        slam.poses()


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_mutated_vocabulary_and_database_bytes(data: st.DataObject) -> None:
    rng = np.random.default_rng(5)
    descriptors = [rng.integers(0, 256, (40, 32), dtype=np.uint8) for _ in range(3)]
    vocabulary = Vocabulary.train(descriptors, k=3, levels=2)
    database = PlaceDatabase(vocabulary)
    for item in descriptors:
        database.add(item)
    for blob, reader in (
        (vocabulary.to_bytes(), Vocabulary.from_bytes),
        (database.to_bytes(), PlaceDatabase.from_bytes),
    ):
        mutated = bytearray(blob)
        cut = data.draw(st.integers(0, len(mutated)))
        del mutated[cut : cut + data.draw(st.integers(0, 3))]
        for _ in range(data.draw(st.integers(0, 4))):
            if mutated:
                mutated[data.draw(st.integers(0, len(mutated) - 1))] ^= 1 << data.draw(
                    st.integers(0, 7)
                )
        with contextlib.suppress(GtslamError):
            reader(bytes(mutated))


_TEXT_FILES = ("path0_meters.txt", "camera_matrix.txt", "camera_pose.txt")


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_mutated_dataset_files_open_or_raise_dataset_error(
    tiny_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    root = tmp_path_factory.mktemp("mutated")
    for name in (*_TEXT_FILES, "path1_meters.txt", "path2_meters.txt"):
        shutil.copyfile(tiny_dataset.root / name, root / name)
    for session in range(3):
        (root / f"session_{session}").symlink_to(tiny_dataset.root / f"session_{session}")
    target = root / data.draw(st.sampled_from(_TEXT_FILES))
    text = bytearray(target.read_bytes())
    for _ in range(data.draw(st.integers(1, 6))):
        position = data.draw(st.integers(0, len(text) - 1))
        text[position : position + 1] = data.draw(st.binary(max_size=3))
    target.write_bytes(bytes(text))
    with contextlib.suppress(DatasetError):
        Dataset.open(root, allow_outside=True)  # the session folders are links to the source
