"""Durable map storage for :class:`gtslam.Slam`: one SQLite file per map (issue 8).

The file (stdlib :mod:`sqlite3`, WAL journal, ``synchronous=FULL``; never pickle) holds

- ``meta``: the format version, the configuration (TOML text), the camera (JSON), the
  vocabulary (:meth:`Vocabulary.to_bytes`) and the KLD baseline's pooled histogram counts;
- ``sessions``: every session id in the order the sessions were started;
- ``frames``: per frame its session and index, odometry outcome, KLD score, stage times, the
  pose estimate when it was inserted, the odometry state of its session, its ORB features
  (floor points, descriptors, keypoints), the PNG-compressed gray image (``jih`` only), the
  dataset's (session, frame) ids when given, its verified loop-closure candidates, its own
  per-channel intensity histogram counts (KLD methods: of the image the KLD scores, as uint32)
  and its bag-of-words vector (words, weights) for the methods that close loops: from its
  insertion when a vocabulary was known, else (not ``original-many``) from when the first
  session ended and the vocabulary was trained (written with the next session, CRC recomputed);
  the verdict of its odometry fit (reason, inliers, matches, the step and the frame it starts
  from, its fragment), its session's odometry state after it, the graph it joined (the map's
  or a fragment's) and the photometric check's thumbnail (docs/method.md §10);
- ``factors``: every pose-graph operation (priors, between factors and anchors with their
  covariance and kernel, initial guesses, back-end updates, fragments started and joined) in
  insertion order, tagged with its frame and its graph.

Each frame row carries a CRC-32 of its content and its factors (the header and the KLD
baseline carry theirs), so that corrupt bytes inside a row, which SQLite's structural
``quick_check`` cannot see, are refused like a truncated or corrupt file: with a
:class:`~gtslam.errors.MapError`, without writing to the file.

Frames are written in transactions of ``commit_every`` frames (``Slam.create`` /
``Slam.open``; default 1). With 1, a frame is durable once :meth:`Slam.insert_frame` returns
and a killed process loses at most the frame in flight. With N > 1 the frames are buffered and
committed together when the buffer holds N (a new session, :meth:`Slam.flush` and
:meth:`Slam.close` commit the buffer earlier), so a SIGKILL loses at most the N - 1 buffered
frames whose ``insert_frame`` had returned, plus the frame in flight; what is stored is always
a prefix of the frames inserted, and a reopened map continues from the first unstored frame
exactly as an uninterrupted process would. Reopening replays the stored operations through
the same back-end updates in the same order, so a continued map has exactly the poses of one
uninterrupted process (iSAM2's result depends on the update order). One writer writes a
map at a time: it locks the map file itself (:class:`gtslam.files.FileLock`, the file's device
and inode, so that no second name of the file, a symbolic or hard link or another path to it,
reaches a second writer; the operating system releases the lock when the writer dies) and
refuses a map file with more than one name, since SQLite keeps its journal beside the name it
opens; any number of processes may read the map meanwhile, and see committed frames only (a
map in a read-only folder is read as it stands). A write that fails (a full disk) raises one
:class:`~gtslam.errors.MapError` naming the cause; the file keeps every frame committed before
it, and the store refuses further writes until the map is reopened.

Workflow
--------
>>> slam = Slam.create("map.db", Config.default("kld"), camera, vocabulary)  # doctest: +SKIP
>>> slam.new_session(); slam.insert_frame(image, prior=(0.0, 0.0, 0.0))  # doctest: +SKIP
>>> # ... next week, in a new process:
>>> slam = Slam.open("map.db")  # doctest: +SKIP
>>> slam.new_session(); slam.insert_frame(image)  # doctest: +SKIP
>>> # another process, while the robot maps:
>>> Slam.open("map.db", readonly=True).poses()  # doctest: +SKIP

From the command line: ``gtslam run DATASET --method kld --map map.db --sessions 0,1 --out A``,
then ``gtslam run DATASET --method kld --map map.db --sessions 2 --out B``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sqlite3
import tempfile
import tomllib
import zlib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.config import Config, Kernel
from gtslam.errors import GtslamError, MapError
from gtslam.features import Features
from gtslam.files import FileLock, file_kind, new_file_mode, sync_folder
from gtslam.lens import Distortion
from gtslam.photometric import Thumbnail
from gtslam.place import BowVector, Vocabulary
from gtslam.records import (
    FrameRecord,
    GraphOp,
    LoopRecord,
    OdometryStatus,
    OpKind,
    Reason,
    StageTimes,
    StoredFrame,
)

__all__ = ["FORMAT_VERSION", "MapStore"]

#: Version of the file layout; a map of another version is refused, naming both versions
#: (version 1 came only from development builds: it lacks the frames' histograms and
#: bag-of-words vectors; version 2 lacks the fit checks' verdicts, thumbnails and fragments of
#: docs/method.md §10).
FORMAT_VERSION = 3

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value BLOB NOT NULL);
CREATE TABLE sessions (position INTEGER PRIMARY KEY, session INTEGER NOT NULL UNIQUE);
CREATE TABLE frames (
    frame INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions (session),
    idx INTEGER NOT NULL,
    odometry TEXT NOT NULL,
    kld REAL,
    times TEXT NOT NULL,
    pose TEXT NOT NULL,
    last_transform TEXT NOT NULL,
    n INTEGER NOT NULL,
    points BLOB NOT NULL,
    descriptors BLOB NOT NULL,
    keypoints BLOB NOT NULL,
    gray BLOB,
    source_session INTEGER,
    source_frame INTEGER,
    loops TEXT NOT NULL,
    histogram BLOB,
    histogram_shape TEXT,
    verdict TEXT NOT NULL,
    track TEXT NOT NULL,
    part INTEGER NOT NULL,
    thumbnail BLOB,
    thumbnail_shape TEXT,
    bow_words BLOB,
    bow_weights BLOB,
    crc INTEGER NOT NULL
);
CREATE TABLE factors (
    seq INTEGER PRIMARY KEY,
    frame INTEGER NOT NULL REFERENCES frames (frame),
    kind TEXT NOT NULL,
    key_a INTEGER NOT NULL,
    key_b INTEGER NOT NULL,
    measurement TEXT NOT NULL,
    covariance TEXT NOT NULL,
    kernel TEXT NOT NULL,
    kernel_c REAL NOT NULL,
    loop INTEGER NOT NULL,
    graph INTEGER NOT NULL
);
"""
_TABLES = {"meta", "sessions", "frames", "factors"}
#: What decoding a corrupt row can raise (turned into :class:`MapError`).
_DECODE_ERRORS = (
    sqlite3.Error,
    ValueError,
    KeyError,
    TypeError,
    IndexError,
    AttributeError,
    OverflowError,
    GtslamError,
)
_TIME_FIELDS = ("features_s", "match_s", "place_s", "estimate_s", "backend_s", "total_s")


@dataclass(frozen=True, slots=True)
class _FrameRows:
    """A frame encoded for the file: its ``frames`` row (with its CRC), its ``factors`` rows
    and the ``meta`` rows it replaces (the KLD baseline)."""

    frame: tuple[object, ...]
    factors: Sequence[tuple[object, ...]]
    meta: Sequence[tuple[str, str | bytes]]


def _lock(path: Path) -> FileLock:
    """The writer's lock on the map file at ``path``."""
    lock = FileLock.acquire(path)
    if lock is None:
        raise MapError(
            f"{path} is already open for writing by process {FileLock.holder(path)}; one "
            "writer writes a map at a time (open it read-only to read it meanwhile)"
        )
    return lock


def _check_writable_place(path: Path) -> None:
    """Refuse to write the map at ``path`` when its folder is missing or read-only, the file
    is read-only, or it has more than one name."""
    if not path.parent.is_dir():
        raise MapError(f"{path}: the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise MapError(
            f"{path}: the map's folder is read-only, and a writer needs to create its journal "
            f"({path.name}-wal) there; open the map read-only to read it"
        )
    if path.exists() and not os.access(path, os.W_OK):
        raise MapError(f"{path}: the map file is read-only; open it read-only to read it")
    links = path.stat().st_nlink if path.exists() else 1
    if links > 1:
        raise MapError(
            f"{path}: the map file has {links} names (hard links); SQLite keeps a map's journal "
            "beside the name it is opened by, so a map is written through one name only: "
            "remove the other links"
        )


def _camera_json(camera: Camera) -> str:
    return json.dumps(
        {
            "K": camera.K.tolist(),
            "T_RC": camera.T_RC.tolist(),
            "width": camera.width,
            "height": camera.height,
            "distortion": None
            if camera.distortion is None
            else {
                "model": camera.distortion.model,
                "coefficients": list(camera.distortion.coefficients),
            },
        }
    )


def _nan_to_null(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _loop_json(loop: LoopRecord) -> dict[str, Any]:
    return {
        "frame": loop.frame,
        "session": loop.session,
        "cand_frame": loop.cand_frame,
        "cand_session": loop.cand_session,
        "bow_score": loop.bow_score,
        "matches": loop.matches,
        "pose": loop.pose,
        "cov": None if loop.cov is None else np.asarray(loop.cov).reshape(9).tolist(),
        "log10_lambda_max": _nan_to_null(loop.log10_lambda_max),
        "cov_scale": loop.cov_scale,
        "accepted": loop.accepted,
        "reason": loop.reason,
    }


def _loop_from_json(data: dict[str, Any]) -> LoopRecord:
    if data["reason"] not in get_args(Reason):
        raise ValueError(f"unknown loop reason {data['reason']!r}")
    pose = data["pose"]
    cov = data["cov"]
    lam = data["log10_lambda_max"]
    return LoopRecord(
        int(data["frame"]),
        int(data["session"]),
        int(data["cand_frame"]),
        int(data["cand_session"]),
        float(data["bow_score"]),
        int(data["matches"]),
        None if pose is None else (float(pose[0]), float(pose[1]), float(pose[2])),
        None if cov is None else np.array(cov, dtype=np.float64).reshape(3, 3),
        math.nan if lam is None else float(lam),
        float(data["cov_scale"]),
        bool(data["accepted"]),
        data["reason"],
    )


def _array(data: bytes, dtype: type[np.generic], shape: tuple[int, ...]) -> NDArray[Any]:
    array = np.frombuffer(data, dtype=dtype)
    if array.size != math.prod(shape):
        raise ValueError(f"an array of {array.size} values where {shape} was expected")
    array = array.reshape(shape).copy()
    array.setflags(write=False)
    return array


def _stage_times(text: str) -> StageTimes:
    """The stored seconds of ``_TIME_FIELDS`` (the guided-match counts are not stored)."""
    features, match, place, estimate, backend, total = _floats(text, len(_TIME_FIELDS))
    return StageTimes(features, match, place, estimate, backend, total)


def _floats(text: str, count: int) -> tuple[float, ...]:
    values = tuple(float(v) for v in json.loads(text))
    if len(values) != count:
        raise ValueError(f"{len(values)} numbers where {count} were expected")
    return values


class MapStore:
    """One map file. Build with :meth:`create` or :meth:`open`; :meth:`close` when done.

    ``commit_every`` frames are written per transaction (see the module's documentation).
    """

    def __init__(
        self,
        path: Path,
        connection: sqlite3.Connection,
        lock: FileLock | None,
        commit_every: int = 1,
    ):
        self.path = path
        self._db = connection
        self._lock = lock
        self._commit_every = _check_commit_every(commit_every)
        self._pending: list[_FrameRows] = []
        self._failed: str | None = None  # why a write failed: the store takes no more
        self._check()
        self.config, self.camera, self.vocabulary = self._read_meta()
        self.baseline: tuple[int, NDArray[np.uint64]] | None = None

    @property
    def readonly(self) -> bool:
        """Whether this store only reads the map."""
        return self._lock is None

    # --- opening ----------------------------------------------------------------------------

    @classmethod
    def create(
        cls,
        path: str | PathLike[str],
        config: Config,
        camera: Camera,
        vocabulary: Vocabulary | None = None,
        overwrite: bool = False,
        commit_every: int = 1,
    ) -> MapStore:
        """Start a new map file at ``path``. An existing map file is refused unless
        ``overwrite``, anything else (another file, a symbolic link, a folder) always. The
        file appears complete or not at all: it is written under a new temporary name and
        linked into place (renamed over the old map with ``overwrite``), locked before it
        appears."""
        _check_commit_every(commit_every)
        where = Path(path)
        kind = file_kind(where)
        if kind is not None and not overwrite:
            raise MapError(f"{where} already exists; open it, or pass overwrite=True")
        if kind not in (None, "file") or (kind == "file" and not _is_sqlite(where)):
            what = "not a map file" if kind == "file" else kind
            raise MapError(f"{where} is {what}; overwrite replaces only a map file")
        _check_writable_place(where)
        old = None if kind is None else _lock(where)
        descriptor, name = tempfile.mkstemp(
            dir=where.parent, prefix=f".{where.name}.", suffix=".new"
        )
        os.close(descriptor)
        draft = Path(name)
        try:
            _write_empty_map(draft, config, camera, vocabulary)
            lock = _lock(draft)
            try:
                _put_in_place(draft, where, replace=old is not None)
                return cls._attach(where, lock, commit_every)
            except BaseException:
                lock.release()
                raise
        finally:
            for suffix in ("", "-wal", "-shm"):
                Path(str(draft) + suffix).unlink(missing_ok=True)
            if old is not None:
                old.release()

    @classmethod
    def open(
        cls, path: str | PathLike[str], readonly: bool = False, commit_every: int = 1
    ) -> MapStore:
        """Open an existing map file; a writer takes the map's lock (a second is refused)."""
        _check_commit_every(commit_every)
        where = Path(path)
        if not where.is_file():
            raise MapError(f"{where}: no such map file")
        if not readonly:
            _check_writable_place(where)
        lock = None if readonly else _lock(where)
        try:
            return cls._attach(where, lock, commit_every)
        except BaseException:
            if lock is not None:
                lock.release()
            raise

    @classmethod
    def _attach(cls, where: Path, lock: FileLock | None, commit_every: int) -> MapStore:
        """Connect to ``where`` (read-only without ``lock``) and wrap the connection, closing it
        again if that fails."""
        connection = _connect(where, readonly=lock is None)
        try:
            return cls(where, connection, lock, commit_every)
        except BaseException:
            connection.close()
            raise

    def close(self) -> None:
        """Write the buffered frames (:meth:`flush`), close the file and release the writer's
        lock; the file is closed and the lock released even when that write fails. After a
        failed write nothing more is tried: the buffered frames are dropped."""
        try:
            if self._failed is None:
                self.flush()
        finally:
            self._pending.clear()
            self._db.close()
            if self._lock is not None:
                self._lock.release()
                self._lock = None

    def _check(self) -> None:
        try:
            check = self._db.execute("PRAGMA quick_check").fetchone()
            if check is None or check[0] != "ok":
                raise MapError(f"{self.path}: the map file is corrupt ({check})")
            tables = {row[0] for row in self._db.execute("SELECT name FROM sqlite_master")}
            if not tables >= _TABLES:
                raise MapError(f"{self.path}: not a gtslam map (tables {sorted(tables)})")
            row = self._db.execute("SELECT value FROM meta WHERE key = 'format_version'")
            version = row.fetchone()
        except (sqlite3.Error, UnicodeDecodeError) as error:  # corrupt text cells too
            raise MapError(f"{self.path}: not a readable map file ({error})") from error
        if version is None or not str(version[0]).isdigit():
            raise MapError(f"{self.path}: the map has no valid format version")
        if int(version[0]) > FORMAT_VERSION:
            raise MapError(
                f"{self.path}: map format version {version[0]} is newer than this gtslam's "
                f"({FORMAT_VERSION}); upgrade gtslam to open it"
            )
        if int(version[0]) < FORMAT_VERSION:
            raise MapError(
                f"{self.path}: map format version {version[0]} was written by an older "
                f"gtslam and cannot be read or continued by this one (format "
                f"{FORMAT_VERSION}); open it with the gtslam that wrote it, or build a new map "
                "from the dataset (gtslam run DATASET --map NEW.db)"
            )

    def _read_meta(self) -> tuple[Config, Camera, Vocabulary | None]:
        with self._reading():
            meta = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
            header = [meta["format_version"], meta["config"], meta["camera"]]
            if str(_crc(header)) != meta["header_crc"]:
                raise ValueError("the configuration or camera fails its checksum")
            document = tomllib.loads(meta["config"])
            # Maps written before session.live_frames existed froze sessions by
            # live_sessions alone; they continue that way.
            document.setdefault("session", {}).setdefault("live_frames", "none")
            config = Config.from_dict(document)
            data = json.loads(meta["camera"])
            lens = data.get("distortion")  # maps written before lenses were known have none
            camera = Camera(
                np.array(data["K"], dtype=np.float64),
                np.array(data["T_RC"], dtype=np.float64),
                int(data["width"]),
                int(data["height"]),
                None if lens is None else Distortion(lens["model"], tuple(lens["coefficients"])),
            )
            vocabulary = meta.get("vocabulary")
            return config, camera, None if vocabulary is None else Vocabulary.from_bytes(vocabulary)

    # --- reading ----------------------------------------------------------------------------

    def _reading(self) -> _Reading:
        return _Reading(self.path)

    def history(self) -> Iterator[int | StoredFrame]:
        """The map's sessions (ids) and frames in the order they were added, read in one
        consistent snapshot."""
        with self._reading():
            self._db.execute("BEGIN")
            try:
                sessions = [
                    r[0] for r in self._db.execute("SELECT session FROM sessions ORDER BY position")
                ]
                frames = self._db.execute("SELECT * FROM frames ORDER BY frame").fetchall()
                factors = self._db.execute("SELECT * FROM factors ORDER BY seq").fetchall()
                meta = dict(self._db.execute("SELECT key, value FROM meta").fetchall())
            finally:
                self._db.execute("COMMIT")
            factor_rows: dict[int, list[tuple[Any, ...]]] = {}
            for row in factors:
                factor_rows.setdefault(int(row[1]), []).append(tuple(row[1:]))
            by_session: dict[int, list[StoredFrame]] = {s: [] for s in sessions}
            for row in frames:
                mine = factor_rows.get(int(row[0]), [])
                if _crc(row[:-1], mine) != row[-1]:
                    raise ValueError(f"frame {row[0]} fails its checksum")
                frame = _frame_from_row(row[:-1], [_op_from_row(op) for op in mine])
                by_session[frame.record.session].append(frame)
            expected = 0
            items: list[int | StoredFrame] = []
            for session in sessions:
                items.append(session)
                for frame in by_session[session]:
                    if frame.record.frame != expected:
                        raise ValueError(f"frame {frame.record.frame} where {expected} was due")
                    expected += 1
                    items.append(frame)
            if "baseline" in meta:
                baseline = [meta[key] for key in ("baseline", "baseline_shape", "baseline_session")]
                if str(_crc(baseline)) != meta["baseline_crc"]:
                    raise ValueError("the KLD baseline fails its checksum")
                self.baseline = (
                    int(meta["baseline_session"]),
                    _array(meta["baseline"], np.uint64, tuple(json.loads(meta["baseline_shape"]))),
                )
        yield from items

    def session_frames(self) -> dict[int, int]:
        """How many frames the map holds of each session, in the order the sessions were
        started (a session without frames counts 0)."""
        with self._reading():
            rows = self._db.execute(
                "SELECT s.session, COUNT(f.frame) FROM sessions AS s LEFT JOIN frames AS f "
                "ON f.session = s.session GROUP BY s.position ORDER BY s.position"
            ).fetchall()
        return {int(session): int(count) for session, count in rows}

    def frame_histograms(self) -> dict[int, NDArray[np.uint64]]:
        """Each stored frame's own ``(C, 256)`` histogram counts by frame id (KLD methods; the
        image the KLD scores: gray for ``kld-gray``), read with :meth:`history`."""
        return {
            item.record.frame: item.histogram
            for item in self.history()
            if isinstance(item, StoredFrame) and item.histogram is not None
        }

    # --- writing ----------------------------------------------------------------------------

    def add_session(
        self,
        session: int,
        vocabulary: Vocabulary | None = None,
        vectors: Mapping[int, BowVector] | None = None,
    ) -> None:
        """Record a new session, in one transaction with the buffered frames, a vocabulary
        trained when the previous session ended and the bag-of-words ``vectors`` (by frame
        id) it gave that session's frames."""
        with self._transaction() as db:
            position = db.execute("SELECT COUNT(*) FROM sessions").fetchone()[0]
            db.execute("INSERT INTO sessions VALUES (?, ?)", (position, session))
            if vocabulary is not None:
                db.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('vocabulary', ?)", (vocabulary.to_bytes(),)
                )
            for frame, vector in (vectors or {}).items():
                self._set_bow(db, frame, vector)

    def _set_bow(self, db: sqlite3.Connection, frame: int, vector: BowVector) -> None:
        """Store a stored frame's bag-of-words vector, its CRC recomputed (after checking the
        old one, so that corrupt content is never given a valid checksum)."""
        row = db.execute("SELECT * FROM frames WHERE frame = ?", (frame,)).fetchone()
        factors = db.execute("SELECT * FROM factors WHERE frame = ? ORDER BY seq", (frame,))
        mine = [tuple(op[1:]) for op in factors]
        if row is None or _crc(row[:-1], mine) != row[-1]:
            raise MapError(f"{self.path}: frame {frame} is missing or fails its checksum")
        updated = (*row[:-3], *_bow_columns(vector))  # the vector's columns precede the CRC
        db.execute(
            "UPDATE frames SET bow_words = ?, bow_weights = ?, crc = ? WHERE frame = ?",
            (*updated[-2:], _crc(updated, mine), frame),
        )

    def add_frame(self, frame: StoredFrame) -> None:
        """Write one frame and its graph operations: buffered, and the buffer written in one
        transaction once it holds ``commit_every`` frames (at once with the default 1)."""
        self.check_writable()
        self._pending.append(_frame_rows(frame))
        if len(self._pending) >= self._commit_every:
            self.flush()

    def flush(self) -> None:
        """Write the buffered frames in one transaction (nothing to do when there are none)."""
        if self._pending:
            with self._transaction():
                pass

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """A write transaction that first writes the buffered frames; they leave the buffer
        once it commits. On a failure nothing is written and the store refuses every later
        write (the caller's memory is then ahead of the file)."""
        self.check_writable()
        try:
            with _Transaction(self._db, self.path) as db:
                for rows in self._pending:
                    marks = ", ".join("?" * len(rows.frame))
                    db.execute(f"INSERT INTO frames VALUES ({marks})", rows.frame)
                    db.executemany(
                        "INSERT INTO factors (frame, kind, key_a, key_b, measurement, "
                        "covariance, kernel, kernel_c, loop, graph) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                        rows.factors,
                    )
                    db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)", rows.meta)
                yield db
        except BaseException as error:
            self._failed = str(error) or type(error).__name__
            raise
        self._pending.clear()

    def check_made_with(self, config: Config | None, camera: Camera | None) -> None:
        """Raise :class:`MapError` unless ``config`` and ``camera`` (each when given) equal the
        map's own: a map is never continued with different settings."""
        differences = (
            "" if config is None else self.config.differences(config, "in the map", "given")
        )
        if differences:
            raise MapError(
                f"{self.path} was made with a different configuration ({differences}); use the "
                "map's own (Slam.open without config) or start a new map"
            )
        if camera is not None and camera != self.camera:
            raise MapError(f"{self.path} was made with a different camera (K, T_RC or size)")

    def check_writable(self) -> None:
        """Raise :class:`MapError` unless frames and sessions may be written: the store is
        read-only, or an earlier write failed."""
        if self._lock is None:
            raise MapError(f"{self.path} is open read-only")
        if self._failed is not None:
            raise MapError(
                f"{self.path}: an earlier write to the map failed ({self._failed}), so the map "
                "in memory is ahead of the file; reopen the map to continue from its last "
                "stored frame"
            )


def _check_commit_every(commit_every: object) -> int:
    """``commit_every`` itself if it is a positive integer."""
    if isinstance(commit_every, bool) or not isinstance(commit_every, int | np.integer):
        raise TypeError(f"commit_every must be a positive integer, got {commit_every!r}")
    if commit_every < 1:
        raise ValueError(f"commit_every must be a positive integer, got {commit_every}")
    return int(commit_every)


def _frame_rows(frame: StoredFrame) -> _FrameRows:
    """Encode ``frame`` (its row's CRC covers the row and its factors)."""
    record, features = frame.record, frame.features
    source = record.source or (None, None)
    histogram = None if frame.histogram is None else _compact_counts(frame.histogram)
    row = (
        record.frame,
        record.session,
        record.index,
        record.odometry,
        _nan_to_null(record.kld),
        json.dumps([getattr(record.times, name) for name in _TIME_FIELDS]),
        json.dumps(frame.pose),
        json.dumps(frame.last_transform),
        len(features),
        np.ascontiguousarray(features.points_m, dtype=np.float64).tobytes(),
        np.ascontiguousarray(features.descriptors, dtype=np.uint8).tobytes(),
        np.ascontiguousarray(features.keypoints_px, dtype=np.float64).tobytes(),
        frame.gray,
        *source,
        json.dumps([_loop_json(loop) for loop in frame.loops]),
        None if histogram is None else histogram.tobytes(),
        None if histogram is None else json.dumps(list(histogram.shape)),
        json.dumps(
            {
                "reason": record.reason,
                "inliers": record.inliers,
                "matches": record.matches,
                "from": record.odometry_from,
                "step": record.step,
                "fragment": record.fragment,
            }
        ),
        json.dumps(
            {
                "verified": frame.verified,
                "pending": frame.pending,
                "has_step": frame.has_step,
                "fragments": frame.fragments,
            }
        ),
        frame.part,
        *_thumbnail_columns(frame.thumbnail),
        *_bow_columns(frame.bow),
    )
    factors = [
        (
            record.frame,
            op.kind,
            op.key_a,
            op.key_b,
            json.dumps(op.measurement),
            json.dumps(op.covariance),
            op.kernel,
            float(op.kernel_c),
            int(op.loop),
            op.graph,
        )
        for op in frame.ops
    ]
    meta: list[tuple[str, str | bytes]] = []
    if frame.baseline is not None:
        counts = np.ascontiguousarray(frame.baseline, dtype=np.uint64)
        baseline: list[str | bytes] = [
            counts.tobytes(),
            json.dumps(list(counts.shape)),
            str(record.session),
        ]
        keys = ("baseline", "baseline_shape", "baseline_session")
        meta = [*zip(keys, baseline, strict=True), ("baseline_crc", str(_crc(baseline)))]
    return _FrameRows((*row, _crc(row, factors)), factors, meta)


def _thumbnail_columns(thumb: Thumbnail | None) -> tuple[bytes | None, str | None]:
    """A thumbnail's ``thumbnail`` and ``thumbnail_shape`` (rows, columns, factor) cells."""
    if thumb is None:
        return None, None
    rows, cols = thumb.pixels.shape
    return thumb.pixels.tobytes(), json.dumps([rows, cols, thumb.factor])


def _thumbnail_from_row(data: Any, shape: Any) -> Thumbnail | None:
    """The stored thumbnail (``None`` when both columns are NULL)."""
    if data is None and shape is None:
        return None
    rows, cols, factor = (int(v) for v in json.loads(shape))
    if factor < 1:
        raise ValueError(f"a thumbnail factor of {factor}")
    return Thumbnail(_array(data, np.uint8, (rows, cols)), factor)


def _bow_columns(bow: BowVector | None) -> tuple[bytes | None, bytes | None]:
    """A bag-of-words vector's ``bow_words`` and ``bow_weights`` cells."""
    if bow is None:
        return None, None
    words = np.ascontiguousarray(bow.words, dtype=np.uint32)
    return words.tobytes(), np.ascontiguousarray(bow.weights, dtype=np.float64).tobytes()


def _compact_counts(counts: NDArray[np.uint64]) -> NDArray[np.uint32]:
    """A frame's histogram counts as uint32 (a bin holds at most the image's pixel count)."""
    counts = np.asarray(counts)
    if counts.size and int(counts.max()) > np.iinfo(np.uint32).max:
        raise MapError(f"a histogram bin of {int(counts.max())} pixels does not fit in uint32")
    return np.ascontiguousarray(counts, dtype=np.uint32)


class _Reading:
    """Turns any failure while decoding stored rows into a :class:`MapError`."""

    def __init__(self, path: Path) -> None:
        self._path = path

    def __enter__(self) -> None:
        return None

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, _: Any
    ) -> None:
        if error is None or isinstance(error, MapError):
            return
        if isinstance(error, _DECODE_ERRORS):
            detail = f"{type(error).__name__}: {error}"
            if len(detail) > 200:
                detail = detail[:200] + "..."
            raise MapError(f"{self._path}: corrupt map data ({detail})") from error


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on error); sqlite errors become one
    :class:`MapError` naming the cause."""

    def __init__(self, db: sqlite3.Connection, path: Path) -> None:
        self._db = db
        self._path = path

    def __enter__(self) -> sqlite3.Connection:
        try:
            self._db.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as error:
            raise _write_error(self._path, error) from error
        return self._db

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, _: Any
    ) -> None:
        if error is not None:
            self._rollback()
            if isinstance(error, sqlite3.Error):
                raise _write_error(self._path, error) from error
            return
        try:
            self._db.execute("COMMIT")
        except sqlite3.Error as failure:
            self._rollback()
            raise _write_error(self._path, failure) from failure

    def _rollback(self) -> None:
        """Undo the open transaction, if SQLite has not already (it does on a full disk); a
        failing rollback must not hide the error that caused it."""
        if self._db.in_transaction:
            with contextlib.suppress(sqlite3.Error):
                self._db.execute("ROLLBACK")


#: Causes of failed writes, by SQLite's primary result code.
_WRITE_CAUSES = {
    "SQLITE_FULL": "the disk is full",
    "SQLITE_IOERR": "the disk failed to write",
    "SQLITE_READONLY": "the map file or its folder became read-only",
    "SQLITE_BUSY": "another connection kept the map busy",
    "SQLITE_CORRUPT": "the map file is corrupt",
}


def _write_error(path: Path, error: sqlite3.Error) -> MapError:
    name = str(getattr(error, "sqlite_errorname", ""))
    cause = next((text for code, text in _WRITE_CAUSES.items() if name.startswith(code)), None)
    reason = str(error) if cause is None else f"{cause} ({error})"
    return MapError(
        f"{path}: cannot write the map: {reason}; the file keeps every frame written before"
    )


def _crc(values: Sequence[object], rows: Sequence[Sequence[object]] = ()) -> int:
    """CRC-32 of stored values (and rows), so that corrupt content is refused: SQLite's own
    checks cover the file's structure, not the bytes inside a row."""
    crc = 0
    for value in [*values, *(v for row in rows for v in row)]:
        if value is None:
            data = b"N"
        elif isinstance(value, bytes):
            data = b"B" + value
        elif isinstance(value, str):
            data = b"S" + value.encode("utf-8", "surrogatepass")
        elif isinstance(value, float):
            data = b"F" + repr(value).encode("ascii")
        elif isinstance(value, int):
            data = b"I" + str(value).encode("ascii")
        else:
            raise TypeError(f"cannot checksum {type(value).__name__}")
        crc = zlib.crc32(data, zlib.crc32(len(data).to_bytes(8, "little"), crc))
    return crc


def _connect(path: Path, readonly: bool) -> sqlite3.Connection:
    """A connection to the map file; any thread may use it (:class:`gtslam.Slam` serialises
    the calls). A reader in a folder it may not write (where SQLite cannot create the map's
    shared-memory index) reads the file as it stands, provided no journal holds frames not yet
    in it. Journal names holding anything but a regular file are refused (SQLite would read
    and write through a planted symbolic link)."""
    real = path.resolve()  # SQLite keeps the journal beside the file a link leads to
    for suffix in ("-wal", "-shm", "-journal"):
        kind = file_kind(Path(f"{real}{suffix}"))
        if kind not in (None, "file"):
            raise MapError(
                f"{real}{suffix} is {kind}, where SQLite keeps the map's journal; remove it"
            )
    try:
        connection = _open_connection(path, readonly, immutable=False)
        if readonly and _folder_refused(connection):
            connection.close()
            if Path(f"{real}-wal").exists():
                raise MapError(
                    f"{path}: the map's folder is read-only and {path.name}-wal holds frames "
                    "not yet in the map file; read the map where its folder is writable"
                )
            connection = _open_connection(path, readonly, immutable=True)
    except sqlite3.Error as error:
        raise MapError(f"{path}: not a readable map file ({error})") from error
    return connection


def _open_connection(path: Path, readonly: bool, immutable: bool) -> sqlite3.Connection:
    if readonly:
        mode = "mode=ro&immutable=1" if immutable else "mode=ro"
        connection = sqlite3.connect(
            f"{path.resolve().as_uri()}?{mode}",
            uri=True,
            isolation_level=None,
            check_same_thread=False,
        )
    else:
        connection = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    try:
        connection.execute("PRAGMA busy_timeout = 10000")
        if not readonly:  # the WAL journal mode is set once, by create, and persists
            connection.execute("PRAGMA synchronous = FULL")
    except BaseException:
        connection.close()
        raise
    return connection


def _folder_refused(connection: sqlite3.Connection) -> bool:
    """Whether a read-only connection cannot read because SQLite may not write the folder."""
    try:
        connection.execute("PRAGMA schema_version").fetchone()
    except sqlite3.Error as error:
        if getattr(error, "sqlite_errorname", "") == "SQLITE_READONLY_DIRECTORY":
            return True
        raise
    return False


def _is_sqlite(path: Path) -> bool:
    """Whether the file at ``path`` is empty or starts as an SQLite database does."""
    with path.open("rb") as handle:
        head = handle.read(16)
    return head in (b"", b"SQLite format 3\x00")


def _write_empty_map(
    path: Path, config: Config, camera: Camera, vocabulary: Vocabulary | None
) -> None:
    """Write a complete map without frames into the empty file ``path``."""
    connection = _connect(path, readonly=False)
    try:
        connection.execute("PRAGMA journal_mode = WAL")
        header = [str(FORMAT_VERSION), config.to_toml(), _camera_json(camera)]
        meta: list[tuple[str, str | bytes]] = [
            ("format_version", header[0]),
            ("config", header[1]),
            ("camera", header[2]),
            ("header_crc", str(_crc(header))),
        ]
        if vocabulary is not None:
            meta.append(("vocabulary", vocabulary.to_bytes()))
        connection.executescript(f"BEGIN;\n{_SCHEMA}")
        connection.executemany("INSERT INTO meta VALUES (?, ?)", meta)
        connection.execute("COMMIT")
    finally:
        connection.close()  # checkpoints the WAL into the file
    os.chmod(path, new_file_mode())


def _put_in_place(draft: Path, where: Path, replace: bool) -> None:
    """Give the finished ``draft`` the name ``where``: renamed over the old map (whose journal
    goes first, so it is never applied to the new file), or linked where nothing may appear
    meanwhile (a map created by someone else at the same moment is refused)."""
    if replace:
        for suffix in ("-wal", "-shm"):
            Path(f"{where}{suffix}").unlink(missing_ok=True)
        os.replace(draft, where)
    else:
        try:
            os.link(draft, where)
        except FileExistsError:
            raise MapError(f"{where} already exists; open it, or pass overwrite=True") from None
        except OSError:  # no hard links on this file system: rename, checking first
            if file_kind(where) is not None:
                raise MapError(f"{where} already exists; open it, or pass overwrite=True") from None
            os.replace(draft, where)
    sync_folder(where.parent)


def _op_from_row(row: Sequence[Any]) -> GraphOp:
    kind, key_a, key_b, measurement, covariance, kernel, kernel_c, loop, graph = row[1:]
    if kind not in get_args(OpKind) or kernel not in get_args(Kernel):
        raise ValueError(f"unknown factor kind {kind!r} or kernel {kernel!r}")
    sizes = {
        "prior": (3, 3),
        "between": (3, 9),
        "anchor": (3, 9),
        "guess": (3, 0),
        "update": (0, 0),
        "fragment": (0, 0),
        "attach": (0, 0),
    }[kind]
    return GraphOp(
        kind,
        int(key_a),
        int(key_b),
        _floats(measurement, sizes[0]),
        _floats(covariance, sizes[1]),
        kernel,
        float(kernel_c),
        bool(loop),
        int(graph),
    )


def _frame_from_row(row: Sequence[Any], ops: list[GraphOp]) -> StoredFrame:
    (frame, session, index, odometry, kld, times, pose, last, n, points, descriptors) = row[:11]
    keypoints, gray, source_session, source_frame, loops = row[11:16]
    histogram, histogram_shape, verdict, track, part, thumb, thumb_shape = row[16:23]
    bow_words, bow_weights = row[23:]
    if odometry not in get_args(OdometryStatus):
        raise ValueError(f"unknown odometry status {odometry!r}")
    verdict, track = json.loads(verdict), json.loads(track)
    if verdict["reason"] not in get_args(Reason):
        raise ValueError(f"unknown odometry reason {verdict['reason']!r}")
    step = verdict["step"]
    n = int(n)
    features = Features(
        _array(points, np.float64, (n, 2)),
        _array(descriptors, np.uint8, (n, 32)),
        _array(keypoints, np.float64, (n, 2)),
    )
    source = None if source_session is None else (int(source_session), int(source_frame))
    record = FrameRecord(
        int(frame),
        int(session),
        int(index),
        odometry,
        math.nan if kld is None else float(kld),
        _stage_times(times),
        source,
        verdict["reason"],
        int(verdict["inliers"]),
        int(verdict["matches"]),
        int(verdict["from"]),
        None if step is None else (float(step[0]), float(step[1]), float(step[2])),
        int(verdict["fragment"]),
    )
    p, t = _floats(pose, 3), _floats(last, 3)
    return StoredFrame(
        record,
        features,
        (p[0], p[1], p[2]),
        (t[0], t[1], t[2]),
        tuple(_loop_from_json(item) for item in json.loads(loops)),
        tuple(ops),
        None if gray is None else bytes(gray),
        histogram=_histogram_from_row(histogram, histogram_shape),
        bow=_bow_from_row(bow_words, bow_weights),
        verified=int(track["verified"]),
        pending=int(track["pending"]),
        has_step=bool(track["has_step"]),
        fragments=int(track["fragments"]),
        thumbnail=_thumbnail_from_row(thumb, thumb_shape),
        part=int(part),
    )


def _histogram_from_row(data: Any, shape: Any) -> NDArray[np.uint64] | None:
    """The stored histogram counts (``None`` when both columns are NULL; one NULL is corrupt)."""
    if data is None and shape is None:
        return None
    dims = tuple(int(v) for v in json.loads(shape))
    counts = _array(data, np.uint32, dims).astype(np.uint64)
    counts.setflags(write=False)
    return counts


def _bow_from_row(words: Any, weights: Any) -> BowVector | None:
    """The stored bag-of-words vector (``None`` when both columns are NULL)."""
    if words is None and weights is None:
        return None
    count = len(words) // np.dtype(np.uint32).itemsize
    return BowVector(_array(words, np.uint32, (count,)), _array(weights, np.float64, (count,)))
