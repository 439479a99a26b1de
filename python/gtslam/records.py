"""What a map is made of, as plain records: frames and their stage times, verified loop
candidates, an image's observation, the pose-graph operations a frame added, and the protocol
through which the core hands a finished frame to storage (:class:`FrameSink`).

Storage (:mod:`gtslam.mapstore`) depends on this module and never on the session core.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Kernel
from gtslam.features import Features
from gtslam.photometric import Thumbnail
from gtslam.place import BowVector, Vocabulary

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "MAP_GRAPH",
    "FrameEvent",
    "FrameInput",
    "FrameRecord",
    "FrameSink",
    "GraphOp",
    "LoopRecord",
    "MapObserver",
    "Observation",
    "OdometryStatus",
    "OpKind",
    "Reason",
    "StageTimes",
    "StoredFrame",
    "show_frame",
]

#: Odometry outcome of a frame: ``"first"`` (first frame of a session, no odometry),
#: ``"ok"`` (a verified step from the session's last verified frame, or from the frame before
#: it when that one could not be verified), ``"fragment"`` (no step could be verified: the
#: frame starts a new fragment of its session, docs/method.md §10), ``"fallback"`` (the paper
#: profile: matching or estimation failed, so the previous transform with the fallback
#: covariance), ``"boundary"`` (the paper profile's odometry factor from the previous
#: session's last frame), ``"boundary-skipped"`` (that cross-session match failed; no factor)
#: or ``"wheel"`` (no step could be verified and the frame joined its session by its wheel
#: odometry alone, docs/method.md §13).
OdometryStatus = Literal[
    "first", "ok", "fragment", "fallback", "boundary", "boundary-skipped", "wheel"
]
#: Why a fit (odometry or loop candidate) was accepted or rejected: the gates of
#: docs/method.md §6.1 and the checks of §10 (``"support"``, ``"ambiguous"``, ``"motion"``,
#: ``"photometric"``); ``"link"`` is a verified loop between two parts of the map that are not
#: joined yet (a fragment and the map): it becomes a factor when they join; ``"slip"`` an
#: odometry step accepted against the wheel odometry, which slipped (docs/method.md §13).
Reason = Literal[
    "accepted",
    "slip",
    "no-overlap",
    "few-matches",
    "estimation-failed",
    "covariance",
    "support",
    "ambiguous",
    "motion",
    "photometric",
    "link",
]
#: Kinds of :class:`GraphOp`.
OpKind = Literal["prior", "between", "anchor", "guess", "update", "fragment", "attach"]
#: The :attr:`GraphOp.graph` of the map's own graph (fragments are numbered 0, 1, ...).
MAP_GRAPH = -1


@dataclass(slots=True)
class StageTimes:
    """Seconds spent on one frame per stage; ``total_s`` is all the work of the frame. Also
    the frame's ``guided`` matches (docs/method.md §15) and how many of their fits failed and
    were matched exhaustively again (``guided_fallbacks``)."""

    features_s: float = 0.0
    match_s: float = 0.0
    place_s: float = 0.0
    estimate_s: float = 0.0
    backend_s: float = 0.0
    total_s: float = 0.0
    guided: int = 0
    guided_fallbacks: int = 0


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """One inserted frame: global id, session, index in the session, odometry outcome, KLD
    score (NaN for methods that do not compute it), stage timings and the caller's
    ``source`` ids of the frame (e.g. the dataset's session and frame index) if given.

    The odometry fit behind the outcome: ``reason`` (why the last fit tried was accepted or
    rejected), its ``inliers`` and ``matches`` (-1 when none was tried), ``odometry_from``
    (the frame the accepted step starts from, -1 without one) and ``step``, that step's pose
    of this frame in that one (x, y, theta; ``None`` without one). ``fragment`` numbers the
    fragments of the session (0 for its first, docs/method.md §10).
    """

    frame: int
    session: int
    index: int
    odometry: OdometryStatus
    kld: float
    times: StageTimes
    source: tuple[int, int] | None = None
    reason: Reason = "accepted"
    inliers: int = -1
    matches: int = -1
    odometry_from: int = -1
    step: tuple[float, float, float] | None = None
    fragment: int = 0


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
    and the seconds it took. ``maker`` identifies the settings it was made with;
    ``thumbnail`` is the gray thumbnail the photometric check compares (``None`` when the
    checks are off). One made with ``features_only=True`` is not :attr:`complete`: its
    signal data and thumbnail are made when it is inserted (or localised)."""

    features: Features
    counts: NDArray[np.uint64] | None
    gray_png: bytes | None
    seconds: float
    maker: tuple[object, ...] = field(repr=False)
    thumbnail: Thumbnail | None = None
    #: The image observed (a reference, not a copy), for a :class:`MapObserver`.
    image: NDArray[np.uint8] | None = field(default=None, repr=False)
    #: The image the features were found in, kept only until the observation is completed.
    feature_gray: NDArray[np.uint8] | None = field(default=None, repr=False)

    @property
    def complete(self) -> bool:
        """Whether the signal data and the thumbnail are made (not ``features_only``)."""
        return self.feature_gray is None


@dataclass(frozen=True, slots=True, eq=False)
class FrameInput:
    """One frame for :meth:`gtslam.Slam.insert_frames`: the BGR image, or a function that
    returns it (called on the worker thread, so loading overlaps too), and the ``prior``,
    ``source``, ``wheel_odometry`` and ``wheel_sigmas`` of :meth:`gtslam.Slam.insert_frame`."""

    image: NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]
    prior: ArrayLike | gtsam.Pose2 | None = None
    source: tuple[int, int] | None = None
    wheel_odometry: ArrayLike | None = None
    wheel_sigmas: ArrayLike | None = None


@dataclass(frozen=True, slots=True)
class GraphOp:
    """One pose-graph operation as the graph's log saw it; :meth:`gtslam.graph.PoseGraph.apply`
    performs it again.

    ``key_b`` of an anchor is the loop's candidate frame (-1 in maps written before
    issue 15: its loop then has no weight, :meth:`gtslam.graph.PoseGraph.loop_weight`).
    ``measurement`` is the pose (x, y, theta) of a prior, between factor, anchor or guess;
    ``covariance`` the prior's sigmas (3) or the between factor's or anchor's row-major
    covariance (9). ``graph`` is the graph it acts on: :data:`MAP_GRAPH` or a fragment's
    number. Two kinds act on the map's fragments rather than on one graph: ``"fragment"``
    starts fragment ``key_a`` (its first frame ``key_b``) and ``"attach"`` dissolves fragment
    ``key_a`` into graph ``key_b`` after its frames and factors were added there.
    """

    kind: OpKind
    key_a: int = -1
    key_b: int = -1
    measurement: tuple[float, ...] = ()
    covariance: tuple[float, ...] = ()
    kernel: Kernel = "none"
    kernel_c: float = 1.0
    loop: bool = False
    graph: int = MAP_GRAPH


@dataclass(frozen=True, slots=True, eq=False)
class StoredFrame:
    """Everything one frame added to a map (what :meth:`FrameSink.add_frame` writes).

    ``pose`` is the frame's estimate right after its insertion (NaN while it is not on the map),
    ``last_transform``, ``verified``, ``pending``, ``has_step`` and ``fragments`` its session's
    odometry state after it (:class:`gtslam.mapstate.SessionTrack`), ``baseline`` the KLD
    baseline's counts after the frame when the frame joined the baseline (written only;
    :attr:`gtslam.mapstore.MapStore.baseline` holds the latest as ``(session, counts)`` after
    its history is read), ``gray`` the PNG gray image for ``jih``, ``histogram`` the frame's own
    ``(C, 256)`` counts (KLD methods) and ``bow`` its bag-of-words vector (``None`` when it had
    none at insertion and none was stored when its session ended; a replay then transforms its
    descriptors) and ``thumbnail`` the photometric check's thumbnail (``None`` when the checks
    are off); ``part`` the graph the frame joined (:data:`MAP_GRAPH` or a fragment's number).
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
    verified: int = -1
    pending: int = -1
    has_step: bool = False
    fragments: int = 1
    thumbnail: Thumbnail | None = None
    part: int = MAP_GRAPH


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


@dataclass(frozen=True, slots=True, eq=False)
class FrameEvent:
    """What a :class:`MapObserver` is shown of a frame just inserted.

    ``record`` is the frame's :class:`FrameRecord`; ``image`` the image as given (``None``
    when an :class:`Observation` made without one was inserted); ``features`` its ORB
    features with their pixel keypoints; ``odometry_inliers`` the rows of ``features`` of the
    matches that the accepted odometry step explains (one per inlier, so a row matched twice
    appears twice; empty without a step); ``loops`` the loop candidates
    verified for it; ``pose`` its estimate now (NaN while it is not on the map); ``part`` the
    graph it joined (:data:`MAP_GRAPH` or a floating fragment's number) and ``floating`` the
    numbers of the fragments floating now. ``poses`` returns every session's current
    estimates (:meth:`gtslam.Slam.poses`), computed only when called.
    """

    record: FrameRecord
    image: NDArray[np.uint8] | None
    features: Features
    odometry_inliers: NDArray[np.intp]
    loops: tuple[LoopRecord, ...]
    pose: tuple[float, float, float]
    part: int
    floating: tuple[int, ...]
    poses: Callable[[], dict[int, NDArray[np.float64]]] = field(repr=False)


class MapObserver(Protocol):
    """Watches a map grow (the ``observer`` of :class:`gtslam.Slam`; a live view is
    :class:`gtslam.view.RerunObserver`): called on the inserting thread after each frame, so
    it must not call back into the :class:`~gtslam.Slam` other than through the event."""

    def frame_inserted(self, event: FrameEvent) -> None:
        """Take in one inserted frame."""
        ...


def show_frame(observer: MapObserver, event: FrameEvent) -> MapObserver | None:
    """Show ``event`` to ``observer``; returns the observer, or ``None`` when it raised (the
    error is logged and the map goes on without it: a live view that fails, e.g. a viewer
    closed under it, never stops the mapping or loses a frame)."""
    try:
        observer.frame_inserted(event)
    except Exception as error:  # whatever a view raises, the map goes on
        logging.getLogger("gtslam").warning(
            "the map observer %r failed on frame %d and is detached: %s: %s",
            observer,
            event.record.frame,
            type(error).__name__,
            error,
        )
        return None
    return observer
