"""Multi-session ground-texture SLAM: :class:`Slam` (method.md §6).

One :class:`Slam` holds a pose graph (:mod:`gtslam.graph`) keyed by global frame ids, a table of
the session of every frame, the frames' ORB features and a bag-of-words database. Each
:meth:`Slam.insert_frame` runs method.md §6.1 for the configured method: features, odometry to
the previous frame of the session, an optional prior, loop-closure candidates from the
database (window, score, match-count and covariance gates, with the method's covariance
scaling, §6.2) and a back-end update. Every verified candidate is recorded with the reason it
was accepted or rejected (:meth:`Slam.loop_closures`).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from os import PathLike
from time import perf_counter
from typing import TYPE_CHECKING, Literal

import cv2
import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.camera import Camera
from gtslam.config import Config
from gtslam.errors import EstimationError, FrameError, GtslamError, MapError
from gtslam.estimate import RobustEstimate, estimate_transform
from gtslam.features import Features, extract_features
from gtslam.geometry import overlap_area
from gtslam.graph import PoseGraph, anchor, pose2
from gtslam.matching import match_features
from gtslam.place import BowVector, PlaceDatabase, Vocabulary, training_problem
from gtslam.texture import HistogramAccumulator, histogram_counts, jih_score, kld_score_counts
from gtslam.threads import serialised

if TYPE_CHECKING:
    from gtslam.mapstore import MapStore, StoredFrame

__all__ = ["FrameInput", "FrameRecord", "LoopRecord", "Observation", "Slam", "StageTimes"]

log = logging.getLogger(__name__)

#: Odometry outcome of a frame: ``"first"`` (first frame of a session, no odometry),
#: ``"ok"``, ``"fallback"`` (matching or estimation failed: the previous transform with the
#: fallback covariance), ``"boundary"`` (the paper profile's odometry factor from the previous
#: session's last frame) or ``"boundary-skipped"`` (that cross-session match failed; no factor).
OdometryStatus = Literal["first", "ok", "fallback", "boundary", "boundary-skipped"]
#: Why a candidate was accepted or rejected.
Reason = Literal["accepted", "no-overlap", "few-matches", "estimation-failed", "covariance"]

_KLD_METHODS = ("kld", "kld-gray", "kld-overlap")
_OVERLAP_METHODS = ("overlap", "kld-overlap")
#: Marks the end of :meth:`Slam.insert_frames`' input.
_END = object()


@dataclass(slots=True)
class StageTimes:
    """Seconds spent on one frame per stage; ``total_s`` is all the work of the frame."""

    features_s: float = 0.0
    match_s: float = 0.0
    place_s: float = 0.0
    estimate_s: float = 0.0
    backend_s: float = 0.0
    total_s: float = 0.0


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """One inserted frame: global id, session, index in the session, odometry outcome, KLD
    score (NaN for methods that do not compute it), stage timings and the caller's
    ``source`` ids of the frame (e.g. the dataset's session and frame index) if given."""

    frame: int
    session: int
    index: int
    odometry: OdometryStatus
    kld: float
    times: StageTimes
    source: tuple[int, int] | None = None


@dataclass(frozen=True, slots=True, eq=False)
class LoopRecord:
    """One verified loop-closure candidate of frame ``frame`` against ``cand_frame``.

    ``pose`` is the estimated pose of the candidate in the current frame (x, y, theta) and
    ``cov`` its covariance after scaling by ``cov_scale``, both ``None`` when the candidate was
    rejected before estimation; ``log10_lambda_max`` is log10 of the largest eigenvalue of
    ``cov`` (NaN without one); ``matches`` is -1 when the candidate was not matched.
    """

    frame: int
    session: int
    cand_frame: int
    cand_session: int
    bow_score: float
    matches: int
    pose: tuple[float, float, float] | None
    cov: NDArray[np.float64] | None
    log10_lambda_max: float
    cov_scale: float
    accepted: bool
    reason: Reason


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """What one image yields before it meets the map (:meth:`Slam.observe`): its ORB features,
    the per-channel intensity counts the KLD methods score (``None`` for the others), the
    PNG-compressed gray image the JIH method compares (``None`` for the others) and the
    seconds it took."""

    features: Features
    counts: NDArray[np.uint64] | None
    gray_png: bytes | None
    seconds: float
    _maker: tuple[object, ...] = field(repr=False)


@dataclass(frozen=True, slots=True, eq=False)
class FrameInput:
    """One frame for :meth:`Slam.insert_frames`: the BGR image, or a function that returns it
    (called on the worker thread, so loading overlaps too), and the ``prior`` and ``source``
    of :meth:`Slam.insert_frame`."""

    image: NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]
    prior: ArrayLike | gtsam.Pose2 | None = None
    source: tuple[int, int] | None = None


@dataclass(slots=True)
class _Session:
    """The frames of one session, its position among the map's sessions (0 for the first
    started) and its odometry state."""

    session_id: int
    position: int
    frames: list[int] = field(default_factory=list)
    last_transform: gtsam.Pose2 = field(default_factory=gtsam.Pose2)


class Slam:
    """Multi-session ground-texture SLAM with one of method.md's methods.

    Parameters
    ----------
    config : Config
        The method and every parameter (:meth:`Config.default` / :meth:`Config.paper`).
    camera : Camera
        The floor camera; every image must have its size.
    vocabulary : Vocabulary, optional
        The bag-of-words vocabulary. Without one, methods that close loops train one
        (``config.vocabulary``) from the map's first session when that session ends, so loops
        are searched from the second session on only; pass the dataset's vocabulary (or one
        trained with ``gtslam vocab``) to close loops within the first session too.

    Examples
    --------
    >>> slam = Slam(Config.default("kld"), camera)  # doctest: +SKIP
    >>> slam.new_session()  # doctest: +SKIP
    >>> frame_id = slam.insert_frame(image_bgr, prior=(0.0, 0.0, 0.0))  # doctest: +SKIP

    Persistent maps
    ---------------
    :meth:`create` starts a map file and :meth:`open` reopens one (:mod:`gtslam.mapstore`):
    every frame is durable once :meth:`insert_frame` returns (with ``commit_every=N``, once N
    frames are buffered or at :meth:`flush`, :meth:`new_session` or :meth:`close`), and a
    reopened map continues exactly as one uninterrupted process would. Without a map file
    nothing is stored. After :meth:`close` (or leaving a ``with`` block) a map refuses every
    write with :class:`MapError`, as it does after a failed write to its file.

    Threads
    -------
    Any thread may use a :class:`Slam`, one call at a time: concurrent calls wait for each
    other (each :meth:`insert_frame` is one step; frames fed from several threads at once
    enter the current session in the order their calls get through). :meth:`observe` reads no
    map state and runs concurrently with everything.
    """

    def __init__(
        self, config: Config, camera: Camera, vocabulary: Vocabulary | None = None
    ) -> None:
        if not isinstance(config, Config):
            raise TypeError(f"config must be a gtslam.Config, got {type(config).__name__}")
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a gtslam.Camera, got {type(camera).__name__}")
        if vocabulary is not None and not isinstance(vocabulary, Vocabulary):
            raise TypeError(f"vocabulary must be a gtslam.Vocabulary, got {vocabulary!r}")
        self._config = config
        self._camera = camera
        self._vocabulary = vocabulary
        self._footprint = camera.footprint(config.ground.projection)
        # What an Observation depends on: only one made with equal settings may be inserted.
        self._observer = (config.method, config.orb, config.ground.projection, camera)
        self._graph = PoseGraph(config.backend)
        self._database: PlaceDatabase | None = None
        self._database_frames: list[int] = []
        self._new_database()
        self._sessions: dict[int, _Session] = {}
        self._current: _Session | None = None
        self._finished: dict[int, NDArray[np.float64]] = {}  # original-many: finished maps
        self._features: list[Features] = []
        self._grays: list[bytes] = []  # jih: PNG-compressed gray images
        self._records: list[FrameRecord] = []
        self._loops: list[LoopRecord] = []
        self._baseline = HistogramAccumulator()
        self._baseline_session: int | None = None
        self._store: MapStore | None = None
        self._restored_snapshots: dict[int, NDArray[np.float64]] = {}
        self._lock = threading.RLock()
        self._closed = False

    # --- map files --------------------------------------------------------------------------

    @classmethod
    def create(
        cls,
        path: str | PathLike[str],
        config: Config,
        camera: Camera,
        vocabulary: Vocabulary | None = None,
        overwrite: bool = False,
        commit_every: int = 1,
    ) -> Slam:
        """A new, empty map stored in the SQLite file ``path`` (see :class:`Slam`).

        ``commit_every`` frames are written per transaction (default 1: each frame is durable
        when :meth:`insert_frame` returns). With N > 1 frames are buffered and committed
        together once N are buffered, and by :meth:`new_session`, :meth:`flush` and
        :meth:`close` (or leaving a ``with`` block); a killed process loses at most the N - 1
        buffered frames whose :meth:`insert_frame` had returned, plus the frame in flight, and
        the reopened map continues exactly from the first unstored frame.

        Raises
        ------
        MapError
            ``path`` exists (unless ``overwrite``), or another process writes it.
        TypeError, ValueError
            ``commit_every`` is not a positive integer.
        """
        from gtslam.mapstore import MapStore, RecordingGraph

        slam = cls(config, camera, vocabulary)
        slam._graph = RecordingGraph(config.backend)
        slam._store = MapStore.create(path, config, camera, vocabulary, overwrite, commit_every)
        return slam

    @classmethod
    def open(
        cls,
        path: str | PathLike[str],
        readonly: bool = False,
        config: Config | None = None,
        camera: Camera | None = None,
        commit_every: int = 1,
    ) -> Slam:
        """Reopen the map file ``path`` with its stored configuration, camera and vocabulary.

        Parameters
        ----------
        path : path
            A map written by :meth:`create`.
        readonly : bool
            Only read the map (any number of readers may run beside its writer); inserting
            raises :class:`MapError`.
        config, camera : optional
            When given, they must equal the map's (a map is never continued with different
            settings).
        commit_every : int
            Frames written per transaction, as for :meth:`create` (not stored in the map).

        Raises
        ------
        MapError
            No such file, a corrupt or truncated file, another format version, a differing
            ``config`` or ``camera``, or (unless ``readonly``) another process writes the map.
        TypeError, ValueError
            ``commit_every`` is not a positive integer.
        """
        from gtslam.mapstore import MapStore, RecordingGraph

        store = MapStore.open(path, readonly, commit_every)
        try:
            differences = (
                "" if config is None else store.config.differences(config, "in the map", "given")
            )
            if differences:
                raise MapError(
                    f"{path} was made with a different configuration ({differences}); use the "
                    "map's own (Slam.open without config) or start a new map"
                )
            if camera is not None and camera != store.camera:
                raise MapError(f"{path} was made with a different camera (K, T_RC or size)")
            slam = cls(store.config, store.camera, store.vocabulary)
            slam._graph = RecordingGraph(store.config.backend)
            slam._replay(store)
        except BaseException:
            store.close()
            raise
        slam._store = store
        return slam

    @serialised
    def close(self) -> None:
        """Write the buffered frames (:meth:`flush`), close the map file (if any) and release
        its writer's lock (also when that write fails); the in-memory map stays readable and
        refuses every write from now on."""
        self._closed = True
        if self._store is not None:
            store, self._store = self._store, None
            store.close()

    @serialised
    def flush(self) -> None:
        """Write the frames buffered by ``commit_every`` to the map file now, in one
        transaction (nothing to do without a map file or buffered frames)."""
        if self._store is not None:
            self._store.flush()

    def __enter__(self) -> Slam:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    @property
    @serialised
    def restored_snapshots(self) -> dict[int, NDArray[np.float64]]:
        """For a map reopened with :meth:`open`: each stored session's ``(N, 3)`` estimates as
        they stood after its last stored frame (the paper's end-of-session metric)."""
        return {key: value.copy() for key, value in self._restored_snapshots.items()}

    def _replay(self, store: MapStore) -> None:
        """Rebuild the map from the store's history through the same back-end updates."""
        from gtslam.mapstore import StoredFrame

        try:
            for item in store.history():
                if isinstance(item, StoredFrame):
                    self._restore_frame(item)
                else:
                    self._snapshot_current()
                    self.new_session(item)
            self._snapshot_current()
            if store.baseline is not None:
                self._baseline_session = store.baseline[0]
                self._baseline = HistogramAccumulator.from_counts(store.baseline[1])
        except (ValueError, KeyError, RuntimeError, IndexError, TypeError, GtslamError) as error:
            if isinstance(error, MapError):
                raise
            raise MapError(f"{store.path}: inconsistent map data ({error})") from error

    def _snapshot_current(self) -> None:
        if self._current is not None:
            session = self._current.session_id
            self._restored_snapshots[session] = self.poses()[session]

    def _restore_frame(self, stored: StoredFrame) -> None:
        record = stored.record
        session = self._current
        if session is None or session.session_id != record.session:
            raise ValueError(f"frame {record.frame} is not in the current session")
        if self._config.method == "jih":
            if stored.gray is None:
                raise ValueError(f"frame {record.frame} has no gray image")
            self._grays.append(stored.gray)
        self._features.append(stored.features)
        self._add_to_database(record.frame, stored.bow)
        for op in stored.ops:
            op.apply(self._graph)
        self._graph.drain()  # type: ignore[attr-defined]
        session.frames.append(record.frame)
        session.last_transform = pose2(stored.last_transform)
        self._records.append(record)
        self._loops.extend(stored.loops)

    def _writable(self) -> None:
        """Refuse a write (before anything changes) to a closed map, a read-only one or one
        whose file failed a write."""
        if self._closed:
            raise MapError("the map is closed; open it again to add sessions or frames")
        if self._store is not None:
            self._store.check_writable()

    @property
    def config(self) -> Config:
        """The configuration."""
        return self._config

    @property
    def vocabulary(self) -> Vocabulary | None:
        """The vocabulary in use (``None`` until one is trained when none was given)."""
        return self._vocabulary

    # --- sessions ---------------------------------------------------------------------------

    @serialised
    def new_session(self, session_id: int | None = None) -> int:
        """Start a new session and return its id (``None``: one more than the largest so far,
        0 for the first; ids are 64-bit signed integers). Frames inserted next belong to it."""
        if session_id is None:
            session_id = max(self._sessions, default=-1) + 1
        if isinstance(session_id, bool) or not isinstance(session_id, int | np.integer):
            raise TypeError(f"session_id must be an integer, got {session_id!r}")
        session_id = int(session_id)
        if not -(2**63) <= session_id < 2**63:
            raise ValueError(f"session_id must be a 64-bit signed integer, got {session_id}")
        if session_id in self._sessions:
            raise ValueError(f"session {session_id} already exists")
        self._writable()
        previous = self._current
        vocabulary = self._vocabulary
        vectors: dict[int, BowVector] = {}
        if previous is not None and previous.frames:
            vectors = self._end_session(previous)
        self._current = self._sessions[session_id] = _Session(session_id, len(self._sessions))
        if self._store is not None:
            trained = self._vocabulary if vocabulary is None else None
            self._store.add_session(session_id, trained, vectors)
        return session_id

    def _end_session(self, session: _Session) -> dict[int, BowVector]:
        """Finish ``session``; returns the bag-of-words vectors of the map's frames when a
        vocabulary trained now added them to the database (they had none at insertion)."""
        vectors: dict[int, BowVector] = {}
        if self._config.method != "odometry" and self._vocabulary is None:
            vectors = self._train_vocabulary(session.session_id)
        if self._config.method == "original-many":
            self._finished[session.session_id] = self._graph.poses(session.frames)
            self._graph = type(self._graph)(self._config.backend)
            self._new_database()
        return vectors

    def _train_vocabulary(self, session_id: int) -> dict[int, BowVector]:
        """Train the vocabulary from every frame so far, once they hold enough texture, and
        add them to the new database (not for ``original-many``); returns their vectors."""
        frames = [f for s in self._sessions.values() for f in s.frames]
        descriptors = [self._features[f].descriptors for f in frames]
        problem = training_problem(descriptors)
        if problem is not None:
            log.warning(
                "no vocabulary after session %d (%s): loops are searched once the map's "
                "frames can train one",
                session_id,
                problem,
            )
            return {}
        settings = self._config.vocabulary
        self._vocabulary = Vocabulary.train(
            descriptors, k=settings.k, levels=settings.levels, seed=settings.seed
        )
        self._new_database()
        vectors: dict[int, BowVector] = {}
        if self._config.method != "original-many":
            for frame in frames:
                vector = self._bow_vector(frame)
                self._add_to_database(frame, vector)
                if vector is not None:
                    vectors[frame] = vector
        return vectors

    def _new_database(self) -> None:
        vocabulary = None if self._config.method == "odometry" else self._vocabulary
        self._database = None if vocabulary is None else PlaceDatabase(vocabulary)
        self._database_frames = []

    def _add_to_database(self, frame: int, vector: BowVector | None = None) -> None:
        """Add ``frame`` to the database (its bag-of-words ``vector`` when already known)."""
        if self._database is not None:
            self._database.add(self._features[frame].descriptors if vector is None else vector)
            self._database_frames.append(frame)

    def _bow_vector(self, frame: int) -> BowVector | None:
        """The frame's bag-of-words vector (``None`` without a database), computed once for
        both adding and querying."""
        if self._database is None:
            return None
        assert self._vocabulary is not None  # a database is only built on a vocabulary
        return self._vocabulary.transform(self._features[frame].descriptors)

    # --- frames -----------------------------------------------------------------------------

    def observe(self, image_bgr: NDArray[np.uint8]) -> Observation:
        """Everything the method computes from ``image_bgr`` alone: the ORB features on the
        floor and the KLD methods' intensity counts or the JIH method's gray image.

        It reads no map state, so it may run on another thread while :meth:`insert_frame`
        inserts the previous frame (:meth:`insert_frames` does that); insert the result with
        :meth:`insert_frame` of this map or one with the same method, ORB, ground projection
        and camera.

        Raises
        ------
        TypeError
            The image is not a uint8 array.
        FrameError
            The image has the wrong shape or size.
        """
        start = perf_counter()
        try:
            if self._config.method in ("kld", "kld-overlap"):
                _check_color(image_bgr)
            features = extract_features(
                image_bgr, self._camera, self._config.orb, self._config.ground.projection
            )
        except ValueError as error:
            raise FrameError(str(error)) from error
        texture = self._kld_image(image_bgr)
        counts = None if texture is None else histogram_counts(texture)
        gray = _encode_gray(image_bgr) if self._config.method == "jih" else None
        return Observation(features, counts, gray, perf_counter() - start, self._observer)

    @serialised
    def insert_frame(
        self,
        image_bgr: NDArray[np.uint8] | Observation,
        prior: ArrayLike | gtsam.Pose2 | None = None,
        source: tuple[int, int] | None = None,
    ) -> int:
        """Add the next image of the current session and return its global frame id.

        Parameters
        ----------
        image_bgr : ndarray of uint8, shape (H, W, 3), or Observation
            The BGR image (a gray ``(H, W)`` image works for methods other than ``kld``
            and ``kld-overlap``); its size must be the camera's. Or the image's
            :meth:`observe` result, made ahead (its time counts in the frame's record).
        prior : (x, y, theta) or gtsam.Pose2, optional
            A pose of the robot in the world [m, rad], added as a prior with variance
            ``config.session.prior_variance`` (the paper's driver passes the ground truth for
            each session's first frame).
        source : (int, int), optional
            The caller's ids of the frame (``gtslam run`` passes the dataset's session and
            frame index), kept in :meth:`frames` and in the map file.

        Raises
        ------
        TypeError
            The image is not a uint8 array.
        ValueError
            The observation was made for a different method, ORB, ground projection or camera.
        FrameError
            The image has the wrong shape or size, or the prior is not three finite numbers
            (a :class:`GtslamError` and a ``ValueError``); nothing is inserted or stored.
        MapError
            The map file is read-only or cannot be written.
        """
        start = perf_counter()
        times = StageTimes()
        self._writable()
        try:
            prior_pose = None if prior is None else pose2(prior)
            if source is not None:
                source = (int(source[0]), int(source[1]))
        except ValueError as error:
            raise FrameError(str(error)) from error
        ahead = 0.0
        if isinstance(image_bgr, Observation):
            observation, ahead = image_bgr, image_bgr.seconds
            if observation._maker != self._observer:
                raise ValueError(
                    "the observation was made for a different method, ORB, ground projection "
                    "or camera than this map's"
                )
        else:
            observation = self.observe(image_bgr)
        if self._current is None:
            self.new_session()
        assert self._current is not None
        session = self._current
        frame = len(self._features)
        kld = self._kld(observation.counts, session.session_id)
        self._features.append(observation.features)
        if observation.gray_png is not None:
            self._grays.append(observation.gray_png)
        times.features_s = ahead + perf_counter() - start

        loops_before = len(self._loops)
        tick = perf_counter()
        vector = self._bow_vector(frame)
        self._add_to_database(frame, vector)
        times.place_s += perf_counter() - tick
        status, guess = self._odometry(session, frame, times)
        if prior_pose is not None:
            sigma = math.sqrt(self._config.session.prior_variance)
            self._graph.add_prior(frame, prior_pose, (sigma, sigma, sigma))
            guess = prior_pose
        elif status in ("first", "boundary-skipped"):
            self._graph.add_prior(frame, guess, self._config.session.weak_prior_sigmas)
        self._graph.insert(frame, guess)
        session.frames.append(frame)

        if self._config.method in _OVERLAP_METHODS:
            self._timed_optimize(times)
        if vector is not None:
            self._close_loops(frame, session.session_id, vector, kld, times)
        self._timed_optimize(times)
        times.total_s = ahead + perf_counter() - start
        index = len(session.frames) - 1
        record = FrameRecord(frame, session.session_id, index, status, kld, times, source)
        self._records.append(record)
        if self._store is not None:
            self._store_frame(record, loops_before, observation.counts, vector)
        return frame

    def insert_frames(self, frames: Iterable[FrameInput]) -> Iterator[int]:
        """Insert frames into the current session in order, yielding each frame id as
        :meth:`insert_frame` returns it, while one worker thread loads the next frame and runs
        :meth:`observe` on it: ORB extraction (which releases the GIL) overlaps the rest of the
        pipeline. The map is the same as from inserting the frames one by one. The iterator
        ``frames`` is read one frame ahead of the insertions (nothing runs before the first
        ``next``).

        Raises
        ------
        TypeError, ValueError, FrameError, MapError
            As :meth:`insert_frame` (or whatever a frame's image function or ``frames``
            raises), when the failing frame's turn comes: every earlier frame is inserted, no
            later one.

        Examples
        --------
        >>> first = FrameInput(images[0], prior=(0.0, 0.0, 0.0))  # doctest: +SKIP
        >>> ids = list(slam.insert_frames([first, *map(FrameInput, images[1:])]))  # doctest: +SKIP
        """
        with ThreadPoolExecutor(1, thread_name_prefix="gtslam-observe") as worker:
            items = iter(frames)
            ahead = self._submit_observe(worker, next(items, _END))
            while ahead is not None:
                item, observed = ahead
                observation = observed.result()
                try:
                    ahead = self._submit_observe(worker, next(items, _END))
                except Exception:
                    # The next item is unusable: this frame still goes in before the error.
                    yield self.insert_frame(observation, item.prior, item.source)
                    raise
                yield self.insert_frame(observation, item.prior, item.source)

    def _submit_observe(
        self, worker: ThreadPoolExecutor, item: object
    ) -> tuple[FrameInput, Future[Observation]] | None:
        """Start observing ``item`` on ``worker`` (``None`` at the end of the input)."""
        if item is _END:
            return None
        if not isinstance(item, FrameInput):
            raise TypeError(
                f"insert_frames needs gtslam.FrameInput items, got {type(item).__name__}"
            )
        image = item.image
        return item, worker.submit(lambda: self.observe(image() if callable(image) else image))

    def _store_frame(
        self,
        record: FrameRecord,
        loops_before: int,
        histogram: NDArray[np.uint64] | None,
        vector: BowVector | None,
    ) -> None:
        from gtslam.mapstore import RecordingGraph, StoredFrame

        assert self._current is not None
        assert isinstance(self._graph, RecordingGraph)
        pose = self._graph.pose(record.frame)
        last = self._current.last_transform
        in_baseline = record.session == self._baseline_session
        stored = StoredFrame(
            record,
            self._features[record.frame],
            (pose.x(), pose.y(), pose.theta()),
            (last.x(), last.y(), last.theta()),
            tuple(self._loops[loops_before:]),
            tuple(self._graph.drain()),
            self._grays[record.frame] if self._config.method == "jih" else None,
            self._baseline.counts() if in_baseline and not math.isnan(record.kld) else None,
            histogram,
            vector,
        )
        self._store.add_frame(stored)  # type: ignore[union-attr]

    def _timed_optimize(self, times: StageTimes) -> None:
        tick = perf_counter()
        self._graph.optimize()
        times.backend_s += perf_counter() - tick

    def _kld_image(self, image: NDArray[np.uint8]) -> NDArray[np.uint8] | None:
        """The image the KLD methods score (gray for ``kld-gray``); ``None`` for the others."""
        method = self._config.method
        if method not in _KLD_METHODS:
            return None
        return _gray(image) if method == "kld-gray" else image

    def _kld(self, counts: NDArray[np.uint64] | None, session_id: int) -> float:
        """The KLD of the frame's :meth:`_kld_image` (given by its ``counts``) against the
        pooled first-session baseline (0 in that session; NaN for the methods without KLD)."""
        if counts is None:
            return math.nan
        if self._baseline_session is None:
            self._baseline_session = session_id
        if session_id == self._baseline_session:
            self._baseline.add_counts(counts)
            return 0.0
        texture = self._config.texture
        return float(
            kld_score_counts(counts, self._baseline, texture.kld_eps, texture.kld_skip_empty)
        )

    def _estimate(
        self, query: Features, train: Features, times: StageTimes
    ) -> tuple[int, RobustEstimate | None]:
        """Match ``query`` to ``train`` and estimate the pose of ``train`` in ``query``; the
        estimate is ``None`` with too few matches, a degenerate fit or an unusable Σ."""
        config = self._config
        tick = perf_counter()
        matches = match_features(query, train, config.matcher.ratio, config.matcher.method)
        times.match_s += perf_counter() - tick
        if len(matches) < config.loop.min_matches:
            return len(matches), None
        points_query, points_train = matches.points(query, train)
        tick = perf_counter()
        try:
            estimate = estimate_transform(
                points_query,
                points_train,
                loss=config.estimator.loss,
                c=config.estimator.c,
                sigma=config.estimator.sigma_m,
                init=config.estimator.init,
                ransac_threshold=config.estimator.ransac_threshold_m,
                max_iterations=config.estimator.max_iterations,
            )
        except EstimationError:
            return len(matches), None
        finally:
            times.estimate_s += perf_counter() - tick
        if not _positive_definite(estimate.cov):
            return len(matches), None
        return len(matches), estimate

    def _odometry(
        self, session: _Session, frame: int, times: StageTimes
    ) -> tuple[OdometryStatus, gtsam.Pose2]:
        """Add the odometry factor of ``frame``; returns its status and initial guess."""
        if session.frames:
            previous = session.frames[-1]
        elif self._config.session.cross_session_odometry and (frame - 1) in self._graph:
            previous = frame - 1
        else:
            return "first", gtsam.Pose2()
        _, estimate = self._estimate(self._features[previous], self._features[frame], times)
        boundary = not session.frames
        if estimate is None and boundary:
            return "boundary-skipped", gtsam.Pose2()
        if estimate is None:
            transform = session.last_transform
            cov = np.eye(3) * self._config.session.odometry_fallback_variance
            status: OdometryStatus = "fallback"
        else:
            transform = pose2(estimate.pose)
            cov = estimate.cov
            status = "boundary" if boundary else "ok"
        if not boundary:
            session.last_transform = transform
        self._graph.add_between(previous, frame, transform, cov)
        return status, self._graph.pose(previous).compose(transform)

    def _close_loops(
        self, frame: int, session_id: int, vector: BowVector, kld: float, times: StageTimes
    ) -> None:
        assert self._database is not None
        config = self._config.loop
        tick = perf_counter()
        # At most window_frames results fall inside the window, so this many always hold
        # max_candidates outside it: the same candidates as ranking every entry.
        top_k = (
            None if config.max_candidates is None else config.max_candidates + config.window_frames
        )
        results = self._database.query(vector, top_k=top_k, min_score=config.bow_min_score)
        times.place_s += perf_counter() - tick
        verified = accepted = 0
        for entry, score in results:
            candidate = self._database_frames[entry]
            if frame - candidate < config.window_frames:
                continue
            if config.max_candidates is not None and verified >= config.max_candidates:
                break
            if config.max_loops is not None and accepted >= config.max_loops:
                break
            verified += 1
            record = self._verify(frame, session_id, candidate, score, kld, times)
            accepted += record.accepted
            self._loops.append(record)

    def _verify(
        self,
        frame: int,
        session_id: int,
        candidate: int,
        score: float,
        kld: float,
        times: StageTimes,
    ) -> LoopRecord:
        """Gate one candidate; add its loop factor if it passes."""
        config = self._config
        cand_session = self._records[candidate].session
        reject = _Rejection(frame, session_id, candidate, cand_session, score)
        if config.method in _OVERLAP_METHODS and not self._overlapping(frame, candidate):
            return reject("no-overlap")
        matches, estimate = self._estimate(self._features[frame], self._features[candidate], times)
        if estimate is None:
            reason: Reason = (
                "few-matches" if matches < config.loop.min_matches else ("estimation-failed")
            )
            return reject(reason, matches)
        scale = self._cov_scale(frame, candidate, session_id, cand_session, kld)
        cov = np.asarray(estimate.cov, dtype=np.float64) * scale
        log10_lambda = float(np.log10(np.linalg.eigvalsh(cov).max()))
        accepted = log10_lambda <= config.loop.max_log10_lambda
        kernel, kernel_c = config.loop.loop_kernel, config.loop.loop_kernel_c
        if accepted and self._frozen(cand_session):
            mean, anchor_cov = anchor(self._graph.pose(candidate), estimate.pose, cov)
            self._graph.add_anchor(frame, mean, anchor_cov, kernel, kernel_c)
        elif accepted:
            self._graph.add_between(
                frame, candidate, estimate.pose, cov, kernel, kernel_c, loop=True
            )
        x, y, theta = (float(v) for v in estimate.pose)
        return LoopRecord(
            frame,
            session_id,
            candidate,
            cand_session,
            score,
            matches,
            (x, y, theta),
            cov,
            log10_lambda,
            scale,
            accepted,
            "accepted" if accepted else "covariance",
        )

    def _frozen(self, session_id: int) -> bool:
        """Whether ``session_id`` is frozen: older than the ``session.live_sessions`` most
        recent, and followed by more than ``session.live_frames`` frames, its own included."""
        settings = self._config.session
        if settings.live_sessions is None:
            return False
        assert self._current is not None
        session = self._sessions[session_id]
        if session.position > self._current.position - settings.live_sessions:
            return False
        frames_since = len(self._features) - session.frames[0]
        return settings.live_frames is None or frames_since > settings.live_frames

    def _cov_scale(
        self, frame: int, candidate: int, session_id: int, cand_session: int, kld: float
    ) -> float:
        """The method's covariance inflation (method.md §6.2)."""
        method = self._config.method
        if method in _KLD_METHODS:
            return 1.0 + kld
        if method == "jih" and session_id != cand_session:
            score = jih_score(
                _decode_gray(self._grays[frame]),
                _decode_gray(self._grays[candidate]),
                self._config.texture.jih_bins,
            )
            return 1.0 / (score + 1e-20)
        return 1.0

    def _overlapping(self, frame: int, candidate: int) -> bool:
        """Whether the current estimates' floor footprints intersect (any positive area)."""
        polygons = [self._world_footprint(self._graph.pose(key)) for key in (frame, candidate)]
        return overlap_area(polygons[0], polygons[1]) > 0.0

    def _world_footprint(self, pose: gtsam.Pose2) -> NDArray[np.float64]:
        c, s = math.cos(pose.theta()), math.sin(pose.theta())
        rotation = np.array([[c, -s], [s, c]])
        return np.asarray(self._footprint @ rotation.T + [pose.x(), pose.y()])

    # --- results ----------------------------------------------------------------------------

    @serialised
    def poses(self) -> dict[int, NDArray[np.float64]]:
        """Current estimates per session: ``{session_id: (N, 3) array of x, y, theta}`` in
        frame order (finished sessions of ``original-many`` keep their final map)."""
        out: dict[int, NDArray[np.float64]] = {}
        for session_id, session in self._sessions.items():
            if session_id in self._finished:
                out[session_id] = self._finished[session_id].copy()
            else:
                out[session_id] = self._graph.poses(session.frames)
        return out

    @serialised
    def loop_closures(self) -> list[LoopRecord]:
        """Every verified loop-closure candidate so far, in the order verified."""
        return list(self._loops)

    @serialised
    def kld_scores(self) -> dict[int, NDArray[np.float64]]:
        """Each frame's KLD score per session (0 in the baseline session; NaN for methods that
        do not use KLD)."""
        return {
            session_id: np.array([self._records[f].kld for f in session.frames], dtype=np.float64)
            for session_id, session in self._sessions.items()
        }

    @serialised
    def frames(self) -> list[FrameRecord]:
        """The record of every inserted frame, by frame id."""
        return list(self._records)

    @serialised
    def frame(self, frame: int) -> FrameRecord:
        """The record of one inserted frame (``frames()[frame]`` without copying the list)."""
        return self._records[frame]

    @serialised
    def marginal_covariance(self, frame: int) -> NDArray[np.float64]:
        """The 3x3 marginal covariance of a frame of the current map (x, y, theta)."""
        return self._graph.marginal_covariance(frame)


@dataclass(frozen=True, slots=True)
class _Rejection:
    """Builds the record of a candidate rejected before its covariance was known."""

    frame: int
    session: int
    candidate: int
    cand_session: int
    score: float

    def __call__(self, reason: Reason, matches: int = -1) -> LoopRecord:
        return LoopRecord(
            self.frame,
            self.session,
            self.candidate,
            self.cand_session,
            self.score,
            matches,
            None,
            None,
            math.nan,
            1.0,
            False,
            reason,
        )


def _check_color(image: object) -> None:
    if isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.ndim != 3:
        raise ValueError(f"the kld methods need a BGR image of shape (H, W, 3), got {image.shape}")


def _positive_definite(cov: ArrayLike) -> bool:
    matrix = np.asarray(cov, dtype=np.float64)
    if not np.isfinite(matrix).all():
        return False
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True


def _gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if image.ndim == 2:
        return image
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY))


def _encode_gray(image: NDArray[np.uint8]) -> bytes:
    """The gray image, PNG-compressed (lossless): the jih method compares full images."""
    ok, data = cv2.imencode(".png", _gray(image))
    if not ok:
        raise RuntimeError("cv2.imencode failed to compress a gray image")
    return bytes(data.tobytes())


def _decode_gray(data: bytes) -> NDArray[np.uint8]:
    return np.asarray(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE))
