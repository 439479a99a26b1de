"""The state of a growing map that the session core's rooms share: each frame's features and
record, the verified loop candidates, the sessions with their frames and odometry state, the
pose graph, the place index and the texture signal's tracker."""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np
from numpy.typing import NDArray

from gtslam.features import Features
from gtslam.graph import PoseGraph
from gtslam.place_index import PlaceIndex
from gtslam.records import FrameRecord, LoopRecord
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

    def poses(self) -> dict[int, NDArray[np.float64]]:
        """Current estimates per session: ``{session_id: (N, 3) x, y, theta}``."""
        out: dict[int, NDArray[np.float64]] = {}
        for session_id, session in self.sessions.items():
            if session_id in self.finished:
                out[session_id] = self.finished[session_id].copy()
            else:
                out[session_id] = self.graph.poses(session.frames)
        return out
