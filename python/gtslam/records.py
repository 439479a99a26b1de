"""What a map is made of, as plain records: frames and their stage times, verified loop
candidates, an image's observation, the pose-graph operations a frame added, and the protocol
through which the core hands a finished frame to storage (:class:`FrameSink`).

Storage (:mod:`gtslam.mapstore`) depends on this module and never on the session core.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Kernel
from gtslam.features import Features
from gtslam.place import BowVector, Vocabulary

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "FrameInput",
    "FrameRecord",
    "FrameSink",
    "GraphOp",
    "LoopRecord",
    "Observation",
    "OdometryStatus",
    "OpKind",
    "Reason",
    "StageTimes",
    "StoredFrame",
]

#: Odometry outcome of a frame: ``"first"`` (first frame of a session, no odometry),
#: ``"ok"``, ``"fallback"`` (matching or estimation failed: the previous transform with the
#: fallback covariance), ``"boundary"`` (the paper profile's odometry factor from the previous
#: session's last frame) or ``"boundary-skipped"`` (that cross-session match failed; no factor).
OdometryStatus = Literal["first", "ok", "fallback", "boundary", "boundary-skipped"]
#: Why a fit (odometry or loop candidate) was accepted or rejected.
Reason = Literal["accepted", "no-overlap", "few-matches", "estimation-failed", "covariance"]
#: Kinds of :class:`GraphOp`.
OpKind = Literal["prior", "between", "anchor", "guess", "update"]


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

    @classmethod
    def rejected(
        cls,
        frame: int,
        session: int,
        cand_frame: int,
        cand_session: int,
        bow_score: float,
        reason: Reason,
        matches: int = -1,
    ) -> LoopRecord:
        """The record of a candidate rejected before its covariance was known."""
        return cls(
            frame,
            session,
            cand_frame,
            cand_session,
            bow_score,
            matches,
            None,
            None,
            math.nan,
            1.0,
            False,
            reason,
        )


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """What one image yields before it meets the map (:meth:`gtslam.Slam.observe`): its ORB
    features, the per-channel intensity counts the KLD methods score (``None`` for the
    others), the PNG-compressed gray image the JIH method compares (``None`` for the others)
    and the seconds it took. ``maker`` identifies the settings it was made with."""

    features: Features
    counts: NDArray[np.uint64] | None
    gray_png: bytes | None
    seconds: float
    maker: tuple[object, ...] = field(repr=False)


@dataclass(frozen=True, slots=True, eq=False)
class FrameInput:
    """One frame for :meth:`gtslam.Slam.insert_frames`: the BGR image, or a function that
    returns it (called on the worker thread, so loading overlaps too), and the ``prior`` and
    ``source`` of :meth:`gtslam.Slam.insert_frame`."""

    image: NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]
    prior: ArrayLike | gtsam.Pose2 | None = None
    source: tuple[int, int] | None = None


@dataclass(frozen=True, slots=True)
class GraphOp:
    """One pose-graph operation as the graph's log saw it; :meth:`gtslam.graph.PoseGraph.apply`
    performs it again.

    ``measurement`` is the pose (x, y, theta) of a prior, between factor, anchor or guess;
    ``covariance`` the prior's sigmas (3) or the between factor's or anchor's row-major
    covariance (9).
    """

    kind: OpKind
    key_a: int = -1
    key_b: int = -1
    measurement: tuple[float, ...] = ()
    covariance: tuple[float, ...] = ()
    kernel: Kernel = "none"
    kernel_c: float = 1.0
    loop: bool = False


@dataclass(frozen=True, slots=True, eq=False)
class StoredFrame:
    """Everything one frame added to a map (what :meth:`FrameSink.add_frame` writes).

    ``pose`` is the frame's estimate right after its insertion, ``last_transform`` its
    session's odometry state, ``baseline`` the KLD baseline's counts after the frame when the
    frame joined the baseline (written only; :attr:`gtslam.mapstore.MapStore.baseline` holds
    the latest as ``(session, counts)`` after its history is read), ``gray`` the PNG gray image
    for ``jih``, ``histogram`` the frame's own ``(C, 256)`` counts (KLD methods) and ``bow`` its
    bag-of-words vector (``None`` when it had none at insertion and none was stored when its
    session ended; a replay then transforms its descriptors).
    """

    record: FrameRecord
    features: Features
    pose: tuple[float, float, float]
    last_transform: tuple[float, float, float]
    loops: tuple[LoopRecord, ...]
    ops: tuple[GraphOp, ...]
    gray: bytes | None = None
    baseline: NDArray[np.uint64] | None = None
    histogram: NDArray[np.uint64] | None = None
    bow: BowVector | None = None


class FrameSink(Protocol):
    """Where the core writes a map as it grows (:class:`gtslam.mapstore.MapStore`)."""

    @property
    def path(self) -> object: ...
    def check_writable(self) -> None:
        """Raise :class:`gtslam.MapError` unless frames and sessions may be written."""
        ...

    def add_session(
        self, session: int, vocabulary: Vocabulary | None, vectors: Mapping[int, BowVector]
    ) -> None: ...
    def add_frame(self, frame: StoredFrame) -> None: ...
    def flush(self) -> None: ...
    def close(self) -> None: ...
