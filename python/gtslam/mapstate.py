"""The state of a growing map that the session core's rooms share: each frame's features and
record, the verified loop candidates, the sessions with their frames and odometry state, the
pose graph, the place index and the texture signal's tracker."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import gtsam
import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.errors import MapError
from gtslam.features import Features
from gtslam.graph import PoseGraph
from gtslam.place import BowVector
from gtslam.place_index import PlaceIndex
from gtslam.records import FrameRecord, LoopRecord, Observation, StoredFrame
from gtslam.se2 import pose2
from gtslam.signals import SignalTracker

__all__ = ["MapState", "SessionTrack"]


@dataclass(slots=True)
class SessionTrack:
    """One session: its id, its position among the map's sessions (0 for the first started),
    its frames and its odometry state (the last verified ``previous_from_current``)."""

    session_id: int
    position: int
    frames: list[int] = field(default_factory=list)
    last_transform: gtsam.Pose2 = field(default_factory=gtsam.Pose2)


@dataclass(slots=True, eq=False)
class MapState:
    """Everything a map holds; frame ids index ``features`` and ``records``."""

    graph: PoseGraph
    places: PlaceIndex
    tracker: SignalTracker
    features: list[Features] = field(default_factory=list)
    records: list[FrameRecord] = field(default_factory=list)
    loops: list[LoopRecord] = field(default_factory=list)
    sessions: dict[int, SessionTrack] = field(default_factory=dict)
    current: SessionTrack | None = None
    #: Sessions whose map was closed for good (``loop_scope == "many"``): their final poses.
    finished: dict[int, NDArray[np.float64]] = field(default_factory=dict)

    def start_session(self, session_id: int, config: Config, log: bool) -> dict[int, BowVector]:
        """Finish the current session and make ``session_id`` current; returns the
        bag-of-words vectors of the finished session's frames when a vocabulary trained now
        added them to the index (they had none at insertion). A method with a fresh map per
        session starts a new graph (logged with ``log``) and index."""
        finished = self.current
        vectors: dict[int, BowVector] = {}
        if finished is not None and finished.frames:
            fresh_maps = config.policy.loop_scope == "many"
            every_frame = range(len(self.features))  # frame ids are 0, 1, ... in order
            vectors = self.places.train(every_frame, self.features, not fresh_maps)
            if fresh_maps:
                self.finished[finished.session_id] = self.graph.poses(finished.frames)
                self.graph = PoseGraph(config.backend, log=log)
                self.places.reset()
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
            self.start_session(item, config, log=True)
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
        self.features.append(stored.features)
        self.places.add(record.frame, stored.features, stored.bow)
        for op in stored.ops:
            self.graph.apply(op)
        self.graph.drain()
        session.frames.append(record.frame)
        session.last_transform = pose2(stored.last_transform)
        self.records.append(record)
        self.loops.extend(stored.loops)

    def stored_frame(
        self,
        record: FrameRecord,
        loops_before: int,
        observation: Observation,
        vector: BowVector | None,
    ) -> StoredFrame:
        """What a map file keeps of the frame just inserted (``record``), whose loop
        candidates start at ``loops[loops_before]``."""
        assert self.current is not None
        pose = self.graph.pose(record.frame)
        last = self.current.last_transform
        return StoredFrame(
            record,
            observation.features,
            (pose.x(), pose.y(), pose.theta()),
            (last.x(), last.y(), last.theta()),
            tuple(self.loops[loops_before:]),
            tuple(self.graph.drain()),
            observation.gray_png,
            self.tracker.baseline_to_store(record.session),
            observation.counts,
            vector,
        )

    def poses(self) -> dict[int, NDArray[np.float64]]:
        """Current estimates per session: ``{session_id: (N, 3) x, y, theta}``."""
        out: dict[int, NDArray[np.float64]] = {}
        for session_id, session in self.sessions.items():
            if session_id in self.finished:
                out[session_id] = self.finished[session_id].copy()
            else:
                out[session_id] = self.graph.poses(session.frames)
        return out
