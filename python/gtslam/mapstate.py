"""The state of a growing map that the session core's rooms share: each frame's features,
thumbnail and record, the verified loop candidates, the sessions with their frames and
odometry state, the pose graph and the floating fragments' graphs (docs/method.md §10) with
the loops that link them, the place index and the texture signal's tracker."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import gtsam
import numpy as np
from numpy.typing import NDArray

from gtslam.config import BackendConfig, Config
from gtslam.errors import MapError
from gtslam.features import Features
from gtslam.fragments import Fragment, Link
from gtslam.graph import PoseGraph
from gtslam.photometric import Thumbnail
from gtslam.place import BowVector
from gtslam.place_index import PlaceIndex
from gtslam.records import (
    MAP_GRAPH,
    FrameEvent,
    FrameRecord,
    GraphOp,
    LoopRecord,
    Observation,
    StoredFrame,
)
from gtslam.registration import Registration, View, fit_inliers
from gtslam.se2 import as_array, pose2
from gtslam.signals import SignalTracker

__all__ = ["MapState", "SessionTrack"]


@dataclass(slots=True)
class SessionTrack:
    """One session: its id, its position among the map's sessions (0 for the first started),
    its frames and its odometry state: the last verified step ``last_transform``
    (``previous_from_current`` per frame; ``has_step`` says whether there is one to predict
    from), the ``verified`` frame the next frame is registered to, the ``pending`` frame
    (the last one, when it could not be verified: tried next as well; -1 without one) and
    the number of ``fragments`` the session has started. ``wheel_from_verified`` is the wheel
    odometry from the ``verified`` frame to the last frame, with its covariance (``None``
    while a step since then had none, and after a map is reopened: it is not stored);
    ``last_bridge`` the session's last frame joined by its wheel odometry alone (-1: none)."""

    session_id: int
    position: int
    frames: list[int] = field(default_factory=list)
    last_transform: gtsam.Pose2 = field(default_factory=gtsam.Pose2)
    verified: int = -1
    pending: int = -1
    has_step: bool = False
    fragments: int = 0
    wheel_from_verified: tuple[gtsam.Pose2, NDArray[np.float64]] | None = None
    last_bridge: int = -1


@dataclass(slots=True, eq=False)
class MapState:
    """Everything a map holds; frame ids index ``features``, ``thumbnails``, ``records`` and
    ``part`` (each frame's graph: :data:`MAP_GRAPH` or a floating fragment's number). A
    frame's features are kept without their pixel keypoints (:meth:`add_features`): only the
    map file needs those, and it gets them with the frame."""

    graph: PoseGraph
    places: PlaceIndex
    tracker: SignalTracker
    backend: BackendConfig
    #: The operations of every graph of the map, in order (``None``: not kept).
    log: list[GraphOp] | None = None
    features: list[Features] = field(default_factory=list)
    thumbnails: list[Thumbnail | None] = field(default_factory=list)
    records: list[FrameRecord] = field(default_factory=list)
    loops: list[LoopRecord] = field(default_factory=list)
    sessions: dict[int, SessionTrack] = field(default_factory=dict)
    current: SessionTrack | None = None
    part: list[int] = field(default_factory=list)
    fragments: dict[int, Fragment] = field(default_factory=dict)
    #: Verified loops between two parts not joined yet (docs/method.md §10).
    links: list[Link] = field(default_factory=list)
    next_fragment: int = 0
    #: Sessions whose map was closed for good (``loop_scope == "many"``): their final poses.
    finished: dict[int, NDArray[np.float64]] = field(default_factory=dict)

    @classmethod
    def empty(
        cls, backend: BackendConfig, log: bool, places: PlaceIndex, tracker: SignalTracker
    ) -> MapState:
        """A map without frames whose graphs keep their operations when ``log``."""
        shared: list[GraphOp] | None = [] if log else None
        graph = PoseGraph(backend, log=False if shared is None else shared)
        return cls(graph, places, tracker, backend, shared)

    def _new_graph(self, graph_id: int = MAP_GRAPH) -> PoseGraph:
        """A graph of this map, logging into the map's log (if kept)."""
        return PoseGraph(self.backend, log=False if self.log is None else self.log, graph=graph_id)

    def drain(self) -> list[GraphOp]:
        """The operations of every graph logged since the last call (empty when not kept)."""
        return self.graph.drain()

    def _prune_links(self) -> None:
        """Keep the links between two parts only (a link inside one part has served)."""
        self.links = [
            link for link in self.links if self.part[link.frame] != self.part[link.candidate]
        ]

    # --- parts ------------------------------------------------------------------------------

    def graph_of(self, frame: int) -> PoseGraph:
        """The graph that holds ``frame``."""
        return self.graph_by_id(self.part[frame])

    def graph_by_id(self, part: int) -> PoseGraph:
        """The map's graph (:data:`MAP_GRAPH`) or a floating fragment's."""
        return self.graph if part == MAP_GRAPH else self.fragments[part].graph

    def located(self, frame: int) -> bool:
        """Whether ``frame`` is on the map (not in a floating fragment)."""
        return self.part[frame] == MAP_GRAPH

    def add_features(self, features: Features) -> None:
        """Keep the next frame's floor points and descriptors (16 bytes per feature less than
        its :class:`Features` with the pixel keypoints, which nothing reads again)."""
        self.features.append(Features(features.points_m, features.descriptors, _NO_PIXELS))

    def view(self, frame: int) -> View:
        """What registration needs of ``frame``."""
        return View(self.features[frame], self.thumbnails[frame])

    def new_fragment(self, session: int, first: int) -> Fragment:
        """Start a floating fragment of ``session`` whose first frame will be ``first``."""
        fragment_id = self.next_fragment
        self.next_fragment += 1
        graph = self._new_graph(fragment_id)
        fragment = self.fragments[fragment_id] = Fragment(fragment_id, session, graph)
        if self.log is not None:
            self.log.append(GraphOp("fragment", fragment_id, first))
        return fragment

    def merge(self, source: int, target: int, target_from_source: gtsam.Pose2) -> None:
        """Add fragment ``source``'s frames (at their poses moved by ``target_from_source``)
        and factors to graph ``target``; :meth:`dissolve` ends the fragment afterwards."""
        fragment, graph = self.fragments[source], self.graph_by_id(target)
        for frame in fragment.frames:
            graph.insert(frame, target_from_source.compose(fragment.graph.pose(frame)))
        for op in fragment.graph.betweens:
            graph.apply(op)

    def dissolve(self, source: int, target: int) -> None:
        """End fragment ``source`` after :meth:`merge` into ``target``: its frames are
        ``target``'s now, and links inside one part are dropped."""
        fragment = self.fragments.pop(source)
        for frame in fragment.frames:
            self.part[frame] = target
        if target != MAP_GRAPH:
            self.fragments[target].frames.extend(fragment.frames)
        self._prune_links()
        if self.log is not None:
            self.log.append(GraphOp("attach", source, target))

    def add_to_part(self, frame: int, part: int) -> None:
        """Record that the new ``frame`` belongs to ``part``."""
        self.part.append(part)
        if part != MAP_GRAPH:
            self.fragments[part].frames.append(frame)

    def optimize(self, frame: int) -> None:
        """Run the back end of the map's graph and of ``frame``'s fragment, if any."""
        self.graph.optimize()
        if not self.located(frame):
            self.graph_of(frame).optimize()

    def apply(self, op: GraphOp) -> None:
        """Perform a logged operation again (a map file's replay)."""
        if op.kind == "fragment":
            assert self.current is not None
            fragment = self.new_fragment(self.current.session_id, op.key_b)
            if fragment.fragment_id != op.key_a:
                raise ValueError(f"fragment {op.key_a} is out of order")
        elif op.kind == "attach":
            self.dissolve(op.key_a, op.key_b)
        else:
            self.graph_by_id(op.graph).apply(op)

    # --- sessions ---------------------------------------------------------------------------

    def new_session_id(self, session_id: object) -> int:
        """``session_id`` checked for a new session (``None``: one more than the largest so
        far, 0 for the first): ``TypeError`` unless an integer, ``ValueError`` unless a 64-bit
        signed one not taken yet."""
        if session_id is None:
            return max(self.sessions, default=-1) + 1
        if isinstance(session_id, bool) or not isinstance(session_id, int | np.integer):
            raise TypeError(f"session_id must be an integer, got {session_id!r}")
        number = int(session_id)
        if not -(2**63) <= number < 2**63:
            raise ValueError(f"session_id must be a 64-bit signed integer, got {number}")
        if number in self.sessions:
            raise ValueError(f"session {number} already exists")
        return number

    def start_session(self, session_id: int, config: Config) -> dict[int, BowVector]:
        """Finish the current session and make ``session_id`` current; returns the
        bag-of-words vectors of the finished session's frames when a vocabulary trained now
        added them to the index (they had none at insertion). A method with a fresh map per
        session starts a new graph and index, and drops the finished session's floating
        fragments."""
        finished = self.current
        vectors: dict[int, BowVector] = {}
        if finished is not None and finished.frames:
            fresh_maps = config.policy.loop_scope == "many"
            every_frame = range(len(self.features))  # frame ids are 0, 1, ... in order
            vectors = self.places.train(every_frame, self.features, not fresh_maps)
            if fresh_maps:
                self.finished[finished.session_id] = self.session_poses(finished)
                self.graph = self._new_graph()
                self.places.reset()
                for fragment in self.fragments.values():
                    for frame in fragment.frames:
                        self.part[frame] = _GONE
                self.fragments.clear()
                self.links.clear()
        self.current = self.sessions[session_id] = SessionTrack(session_id, len(self.sessions))
        return vectors

    def replay(
        self, history: Iterable[int | StoredFrame], config: Config, where: object
    ) -> dict[int, NDArray[np.float64]]:
        """Rebuild a reopened map (named ``where`` in errors) from its stored history (session
        ids and frames) through the same back-end updates; returns each session's snapshot
        after its last stored frame. Stored data that cannot be replayed raises
        :class:`MapError` naming the frame."""
        snapshots: dict[int, NDArray[np.float64]] = {}
        for item in history:
            if isinstance(item, StoredFrame):
                try:
                    self.restore_frame(item)
                except (ValueError, KeyError, RuntimeError) as error:  # the data, not a bug
                    raise MapError(
                        f"{where}: frame {item.record.frame} cannot be replayed: {error}"
                    ) from error
                continue
            if self.current is not None:
                snapshots[self.current.session_id] = self.poses()[self.current.session_id]
            self.start_session(item, config)
        if self.current is not None:
            snapshots[self.current.session_id] = self.poses()[self.current.session_id]
        return snapshots

    def restore_frame(self, stored: StoredFrame) -> None:
        """Take back a frame of a reopened map (``ValueError``, ``KeyError`` or ``RuntimeError``
        when the stored data is inconsistent)."""
        record, session = stored.record, self.current
        if session is None or session.session_id != record.session:
            raise ValueError(f"frame {record.frame} is not in the current session")
        if record.frame != len(self.features):
            raise ValueError(f"frame {record.frame} is out of order")
        self.tracker.restore_frame(stored.gray)
        self.add_features(stored.features)
        self.thumbnails.append(stored.thumbnail)
        self.places.add(record.frame, stored.features, stored.bow)
        ops = list(stored.ops)
        while ops and ops[0].kind == "fragment":  # the frame's own fragment comes first
            self.apply(ops.pop(0))
        if stored.part != MAP_GRAPH and stored.part not in self.fragments:
            raise ValueError(f"frame {record.frame} belongs to an unknown fragment")
        self.add_to_part(record.frame, stored.part)
        for op in ops:
            self.apply(op)
        session.frames.append(record.frame)
        session.last_transform = pose2(stored.last_transform)
        session.verified, session.pending = stored.verified, stored.pending
        session.has_step, session.fragments = stored.has_step, stored.fragments
        if record.odometry == "wheel":
            session.last_bridge = record.frame
        self.records.append(record)
        self.loops.extend(stored.loops)
        self.links.extend(
            Link(loop.frame, loop.cand_frame, loop.pose, loop.cov)
            for loop in stored.loops
            if loop.reason == "link" and loop.pose is not None and loop.cov is not None
        )
        self._prune_links()
        self.drain()  # replayed, not new

    def stored_frame(
        self,
        record: FrameRecord,
        loops_before: int,
        observation: Observation,
        vector: BowVector | None,
        part: int,
    ) -> StoredFrame:
        """What a map file keeps of the frame just inserted (``record``, into ``part``), whose
        loop candidates start at ``loops[loops_before]``."""
        assert self.current is not None
        track = self.current
        pose = as_array(self.graph.pose(record.frame)) if self.located(record.frame) else None
        last = track.last_transform
        ops = self.drain()
        return StoredFrame(
            record,
            observation.features,
            (math.nan,) * 3 if pose is None else (pose[0], pose[1], pose[2]),
            (last.x(), last.y(), last.theta()),
            tuple(self.loops[loops_before:]),
            tuple(ops),
            observation.gray_png,
            self.tracker.baseline_to_store(record.session),
            observation.counts,
            vector,
            track.verified,
            track.pending,
            track.has_step,
            track.fragments,
            observation.thumbnail,
            part,
        )

    def frame_event(
        self,
        record: FrameRecord,
        loops_before: int,
        observation: Observation,
        odometry: Registration | None,
        config: Config,
    ) -> FrameEvent:
        """What a :class:`~gtslam.records.MapObserver` is shown of the frame just inserted
        (``record``), whose loop candidates start at ``loops[loops_before]`` and whose accepted
        odometry step (``record.odometry_from``'s features to its own) is ``odometry``; its inliers
        are the matches within ``config.estimator.ransac_threshold_m``."""
        frame = record.frame
        inliers = np.empty(0, dtype=np.intp)
        if odometry is not None:
            source = self.features[record.odometry_from]
            threshold = config.estimator.ransac_threshold_m
            inliers = fit_inliers(odometry, source, observation.features, threshold)[1]
        pose = as_array(self.graph.pose(frame)) if self.located(frame) else np.full(3, math.nan)
        return FrameEvent(
            record,
            observation.image,
            observation.features,
            inliers,
            tuple(self.loops[loops_before:]),
            (float(pose[0]), float(pose[1]), float(pose[2])),
            self.part[frame],
            tuple(self.fragments),
            self.poses,
        )

    # --- results ----------------------------------------------------------------------------

    def session_poses(self, session: SessionTrack) -> NDArray[np.float64]:
        """``(N, 3)`` x, y, theta of the session's frames; NaN rows for frames not on the map."""
        rows = [row for row, frame in enumerate(session.frames) if self.located(frame)]
        if len(rows) == len(session.frames):
            return self.graph.poses(session.frames)
        out = np.full((len(session.frames), 3), np.nan)
        out[rows] = self.graph.poses([session.frames[row] for row in rows])
        return out

    def kld_scores(self) -> dict[int, NDArray[np.float64]]:
        """Each frame's KLD score per session (see :meth:`gtslam.Slam.kld_scores`)."""
        return {
            session_id: np.array([self.records[f].kld for f in session.frames], dtype=np.float64)
            for session_id, session in self.sessions.items()
        }

    def loop_weight(self, loop: LoopRecord) -> float | None:
        """The weight of ``loop``'s factor in its graph now (:meth:`PoseGraph.loop_weight`: 0
        when healing rejected it, else its kernel's weight); ``None`` without one (a rejected
        candidate, a link not attached yet, a finished session of ``original-many``)."""
        if loop.reason != "accepted" or self.part[loop.frame] < MAP_GRAPH:
            return None
        return self.graph_of(loop.frame).loop_weight(loop.frame, loop.cand_frame)

    def poses(self) -> dict[int, NDArray[np.float64]]:
        """Current estimates per session: ``{session_id: (N, 3) x, y, theta}`` (NaN rows for
        frames not on the map)."""
        out: dict[int, NDArray[np.float64]] = {}
        for session_id, session in self.sessions.items():
            if session_id in self.finished:
                out[session_id] = self.finished[session_id].copy()
            else:
                out[session_id] = self.session_poses(session)
        return out


#: The pixel keypoints of a kept frame's features: none (:meth:`MapState.add_features`).
_NO_PIXELS = np.empty((0, 2), dtype=np.float64)
_NO_PIXELS.setflags(write=False)

#: The part of a frame whose fragment was dropped with its session's map (``original-many``).
_GONE = -2
