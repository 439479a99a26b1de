"""Multi-session ground-texture SLAM: the :class:`Slam` facade (docs/method.md).

:class:`Slam` wires the rooms of the session core: the method's policy
(:mod:`gtslam.methods`), the map's state (:mod:`gtslam.mapstate`), odometry
(:mod:`gtslam.odometry`) and loop closing (:mod:`gtslam.loop_closing`) over a shared
registration (:mod:`gtslam.registration`), the pose graph (:mod:`gtslam.graph`) and, for a map
file, storage (:mod:`gtslam.mapstore`) behind the :class:`~gtslam.records.FrameSink` protocol.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator
from os import PathLike
from time import perf_counter

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.camera import Camera
from gtslam.config import Config
from gtslam.errors import FrameError, MapError
from gtslam.localization import Localization, Localizer, localization_inputs
from gtslam.lookahead import insert_with_lookahead
from gtslam.loop_closing import LoopCloser
from gtslam.mapstate import MapState
from gtslam.mapstore import MapStore
from gtslam.observation import Observer
from gtslam.odometry import Odometry
from gtslam.place import Vocabulary
from gtslam.place_index import PlaceIndex
from gtslam.records import (
    FrameInput,
    FrameRecord,
    FrameSink,
    LoopRecord,
    MapObserver,
    Observation,
    StageTimes,
    show_frame,
)
from gtslam.rectify import feature_camera
from gtslam.registration import Registrar
from gtslam.se2 import pose2
from gtslam.threads import serialised
from gtslam.wheels import checked_wheel_step

__all__ = ["FrameInput", "FrameRecord", "LoopRecord", "Observation", "Slam", "StageTimes"]


class Slam:
    """Multi-session ground-texture SLAM with one of the methods of :mod:`gtslam.methods`.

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
    observer : MapObserver, optional
        Shown each frame once it is inserted (:class:`~gtslam.records.FrameEvent`): a live
        view such as :class:`gtslam.view.RerunObserver`. Without one nothing is spent on it;
        one that raises is logged and detached (the frame stays inserted).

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
    other (frames fed from several threads at once enter the current session in the order
    their calls get through). :meth:`observe` reads no map state and runs concurrently.
    """

    def __init__(
        self,
        config: Config,
        camera: Camera,
        vocabulary: Vocabulary | None = None,
        observer: MapObserver | None = None,
        _sink: FrameSink | None = None,
    ) -> None:
        if not isinstance(config, Config):
            raise TypeError(f"config must be a gtslam.Config, got {type(config).__name__}")
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a gtslam.Camera, got {type(camera).__name__}")
        if vocabulary is not None and not isinstance(vocabulary, Vocabulary):
            raise TypeError(f"vocabulary must be a gtslam.Vocabulary, got {vocabulary!r}")
        self._config = config
        self._camera = camera
        self._policy = config.policy
        self._observer = Observer(config, camera)
        self._sink = _sink
        self._watcher = observer
        self._state = MapState.empty(
            config.backend,
            _sink is not None,
            PlaceIndex(config, vocabulary),
            self._policy.signal.tracker(config.texture),
        )
        registrar = Registrar(config, camera)
        self._odometry = Odometry(config, registrar)
        view = feature_camera(camera, config.ground.undistort)  # what the features cover
        self._loops = LoopCloser(config, view.footprint(config.ground.projection), registrar)
        self._localizer = Localizer(config, Registrar(config, camera, guided=False), self._observer)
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
        observer: MapObserver | None = None,
    ) -> Slam:
        """A new, empty map stored in the SQLite file ``path`` (see :class:`Slam`, also for
        ``observer``).

        ``commit_every`` frames are written per transaction (default 1: each frame is durable
        when :meth:`insert_frame` returns); with N > 1 a killed process loses at most the
        N - 1 buffered frames whose :meth:`insert_frame` had returned, plus the frame in flight.

        Raises
        ------
        MapError
            ``path`` exists (unless ``overwrite``), or another process writes it.
        TypeError, ValueError
            ``commit_every`` is not a positive integer.
        """
        store = MapStore.create(path, config, camera, vocabulary, overwrite, commit_every)
        return cls(config, camera, vocabulary, observer, _sink=store)

    @classmethod
    def open(
        cls,
        path: str | PathLike[str],
        readonly: bool = False,
        config: Config | None = None,
        camera: Camera | None = None,
        commit_every: int = 1,
        observer: MapObserver | None = None,
    ) -> Slam:
        """Reopen the map file ``path`` with its stored configuration, camera and vocabulary
        (``observer``: see :class:`Slam`; it is shown the frames inserted from now on).

        ``readonly`` only reads the map (any number of readers may run beside its writer;
        inserting raises :class:`MapError`); ``config`` and ``camera``, when given, must equal
        the map's (a map is never continued with different settings); ``commit_every`` as for
        :meth:`create` (not stored in the map).

        Raises
        ------
        MapError
            No such file, a corrupt or truncated file, another format version, a differing
            ``config`` or ``camera``, or (unless ``readonly``) another process writes the map.
        TypeError, ValueError
            ``commit_every`` is not a positive integer.
        """
        store = MapStore.open(path, readonly, commit_every)
        try:
            store.check_made_with(config, camera)
            slam = cls(store.config, store.camera, store.vocabulary, observer, _sink=store)
            slam._restored_snapshots = slam._state.replay(store.history(), store.config, store.path)
            if store.baseline is not None:
                slam._state.tracker.restore_baseline(*store.baseline)
        except BaseException:
            store.close()
            raise
        return slam

    @serialised
    def close(self) -> None:
        """Write the buffered frames (:meth:`flush`), close the map file (if any) and release
        its writer's lock (also when that write fails); the in-memory map stays readable and
        refuses every write from now on."""
        self._closed = True
        if self._sink is not None:
            sink, self._sink = self._sink, None
            sink.close()

    @serialised
    def flush(self) -> None:
        """Write the frames buffered by ``commit_every`` to the map file now, in one
        transaction (nothing to do without a map file or buffered frames)."""
        if self._sink is not None:
            self._sink.flush()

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

    def _writable(self) -> None:
        """Refuse a write (before anything changes) to a closed map, a read-only one or one
        whose file failed a write."""
        if self._closed:
            raise MapError("the map is closed; open it again to add sessions or frames")
        if self._sink is not None:
            self._sink.check_writable()

    @property
    def config(self) -> Config:
        """The configuration."""
        return self._config

    @property
    def vocabulary(self) -> Vocabulary | None:
        """The vocabulary in use (``None`` until one is trained when none was given)."""
        return self._state.places.vocabulary

    # --- sessions ---------------------------------------------------------------------------

    @serialised
    def new_session(self, session_id: int | None = None) -> int:
        """Start a new session and return its id (``None``: one more than the largest so far,
        0 for the first; ids are 64-bit signed integers). Frames inserted next belong to it."""
        state = self._state
        session_id = state.new_session_id(session_id)
        self._writable()
        had_vocabulary = state.places.vocabulary is not None
        vectors = self._state.start_session(session_id, self._config)
        if self._sink is not None:
            trained = None if had_vocabulary else state.places.vocabulary
            self._sink.add_session(session_id, trained, vectors)
        return session_id

    # --- frames -----------------------------------------------------------------------------

    def observe(self, image_bgr: NDArray[np.uint8], features_only: bool = False) -> Observation:
        """What the method computes from ``image_bgr`` alone (ORB features on the floor, the
        texture signal's data); reads no map state, so it may run on another thread while
        :meth:`insert_frame` inserts the previous frame; ``features_only``: the ORB features
        alone, the rest made where it is inserted. Errors: :meth:`insert_frame`'s."""
        return self._observer.observe(image_bgr, features_only)

    @serialised
    def insert_frame(
        self,
        image_bgr: NDArray[np.uint8] | Observation,
        prior: ArrayLike | gtsam.Pose2 | None = None,
        source: tuple[int, int] | None = None,
        wheel_odometry: ArrayLike | None = None,
        wheel_sigmas: ArrayLike | None = None,
    ) -> int:
        """Add the next image of the current session and return its global frame id.

        ``image_bgr`` is the BGR ``(H, W, 3)`` uint8 image (gray ``(H, W)`` works for methods
        without a colour signal) of the camera's size, or its :meth:`observe` result made
        ahead (its time counts in the frame's record). ``prior`` is a pose (x, y, theta) [m,
        rad] of the robot in the world, added with variance ``config.session.prior_variance``
        (the paper's driver passes the ground truth for each session's first frame); without
        one a later session floats as a fragment until loops place it (default profile).
        ``source`` holds the caller's ids of the frame (``gtslam run`` passes the dataset's
        session and frame index), kept in :meth:`frames` and in the map file.
        ``wheel_odometry`` ``(dx, dy, dtheta)`` [m, rad], the wheels' motion since the previous
        frame in its frame, with ``wheel_sigmas`` (default ``config.wheel``): docs/method.md §13.

        Raises
        ------
        TypeError
            The image is not a uint8 array.
        ValueError
            The observation was made for a different method, ORB, ground projection or camera.
        FrameError
            The image has the wrong shape or size, or the prior or wheel odometry is not valid
            (a :class:`GtslamError` and a ``ValueError``); nothing is inserted or stored.
        MapError
            The map file is read-only or cannot be written.
        """
        start = perf_counter()
        times = StageTimes()
        self._writable()
        try:
            world_from_prior = None if prior is None else pose2(prior)
            source = None if source is None else (int(source[0]), int(source[1]))
            wheel = checked_wheel_step(wheel_odometry, wheel_sigmas, self.config)
        except ValueError as error:
            raise FrameError(str(error)) from error
        ahead = image_bgr.seconds if isinstance(image_bgr, Observation) else 0.0
        observation = self._observer.take(image_bgr)
        state = self._state
        if state.current is None:
            self.new_session()
        assert state.current is not None
        session = state.current
        frame = len(state.features)
        score = state.tracker.add_frame(
            session.session_id, (observation.counts, observation.gray_png)
        )
        state.add_features(observation.features)
        state.thumbnails.append(observation.thumbnail)
        times.features_s = ahead + perf_counter() - start
        loops_before = len(state.loops)
        tick = perf_counter()
        vector = state.places.vector(observation.features)
        state.places.add(frame, observation.features, vector)
        times.place_s += perf_counter() - tick
        step = self._odometry.add(state, session, frame, world_from_prior, times, wheel)
        part = state.part[frame]
        session.frames.append(frame)

        if self._policy.overlap_gate:
            self._timed_optimize(frame, times)
        if vector is not None:
            self._loops.close(state, frame, vector, score, times)
        self._timed_optimize(frame, times)
        times.total_s = ahead + perf_counter() - start
        index = len(session.frames) - 1
        record = FrameRecord(
            frame, session.session_id, index, step.status, score, times, source, *step.verdict
        )
        state.records.append(record)
        if self._sink is not None:
            stored = state.stored_frame(record, loops_before, observation, vector, part)
            self._sink.add_frame(stored)
        if self._watcher is not None:
            event = state.frame_event(record, loops_before, observation, step.fit, self._config)
            self._watcher = show_frame(self._watcher, event)
        return frame

    def insert_frames(self, frames: Iterable[FrameInput]) -> Iterator[int]:
        """Insert frames into the current session in order, yielding each frame id as
        :meth:`insert_frame` returns it, while one worker thread loads the next frame and runs
        :meth:`observe` on it (:func:`gtslam.lookahead.insert_with_lookahead`): the map is the
        same as from inserting the frames one by one. Errors are :meth:`insert_frame`'s (or
        the image function's), raised at the failing frame's turn: every earlier frame is
        inserted, no later one."""
        return insert_with_lookahead(self.observe, self.insert_frame, frames)

    def _timed_optimize(self, frame: int, times: StageTimes) -> None:
        tick = perf_counter()
        self._state.optimize(frame)
        times.backend_s += perf_counter() - tick

    # --- results ----------------------------------------------------------------------------

    @serialised
    def poses(self) -> dict[int, NDArray[np.float64]]:
        """Current estimates per session: ``{session_id: (N, 3) array of x, y, theta}`` in
        frame order, NaN rows for frames not on the map (docs/method.md §10); finished
        sessions of ``original-many`` keep their final map."""
        return self._state.poses()

    @serialised
    def loop_closures(self) -> list[LoopRecord]:
        """Every verified loop-closure candidate so far, in the order verified."""
        return list(self._state.loops)

    @serialised
    def loop_weights(self) -> list[float | None]:
        """Each of :meth:`loop_closures`' weight in the graph (``MapState.loop_weight``)."""
        return [self._state.loop_weight(loop) for loop in self._state.loops]

    @serialised
    def kld_scores(self) -> dict[int, NDArray[np.float64]]:
        """Each frame's KLD score per session (0 in the baseline session; NaN for methods that
        do not use KLD)."""
        return self._state.kld_scores()

    @serialised
    def frames(self) -> list[FrameRecord]:
        """The record of every inserted frame, by frame id."""
        return list(self._state.records)

    @serialised
    def frame(self, frame: int) -> FrameRecord:
        """The record of one inserted frame (``frames()[frame]`` without copying the list)."""
        return self._state.records[frame]

    @serialised
    def localize(
        self,
        image_bgr: NDArray[np.uint8] | Observation,
        prior: ArrayLike | gtsam.Pose2 | None = None,
        wheel_odometry: ArrayLike | gtsam.Pose2 | None = None,
    ) -> Localization | None:
        """Where ``image_bgr`` (or its :meth:`observe` result) was taken on the map, which is
        not changed (docs/method.md §10.5): global, or tracked from ``prior`` and the
        ``wheel_odometry`` since it; ``None`` when it cannot tell. Errors: :meth:`insert_frame`."""
        start, wheel = localization_inputs(prior, wheel_odometry)
        observation = self._observer.take(image_bgr)
        return self._localizer.localize(self._state, observation, start, wheel, StageTimes())

    @serialised
    def marginal_covariance(self, frame: int) -> NDArray[np.float64]:
        """The 3x3 marginal covariance of a frame of the current map (x, y, theta)."""
        return self._state.graph.marginal_covariance(frame)
