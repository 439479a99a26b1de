"""The session driver: feeds sessions of frames to a :class:`gtslam.Slam` with their priors,
a progress bar and each session's snapshot when it ends (the paper's metric). ``gtslam run``
and ``gtslam evaluate`` use :func:`drive`; ``gtslam bench`` uses the frame sources and the
prior policy with its own timing windows.

A source of frames is any :class:`SessionSource`: a dataset session (:func:`dataset_sources`),
a video, an image folder or a bag (:mod:`gtslam.inputs`). Each :class:`SourceFrame` carries its
image (or a function that loads it), the ground-truth pose when known, a timestamp and the
source's ids.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from gtslam.config import PriorMode
from gtslam.dataset import Session
from gtslam.errors import DatasetError, MapError
from gtslam.lookahead import insert_in_order
from gtslam.records import FrameInput
from gtslam.se2 import between
from gtslam.slam import Slam

__all__ = [
    "DatasetSource",
    "PriorPolicy",
    "SessionSource",
    "SourceFrame",
    "dataset_sources",
    "drive",
    "first_frame_priors",
    "prior_policy",
    "resolve_priors",
]


@dataclass(frozen=True, slots=True, eq=False)
class SourceFrame:
    """One frame of a source: the BGR image or a function returning it, the robot's
    ground-truth ``world_from_robot`` pose (x, y, theta) [m, rad] when known, the capture time
    [ns] when known, the source's ``(session, frame index)`` ids and the robot's wheel
    odometry pose (x, y, theta in the odometry frame [m, rad]) when known."""

    image: NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]
    truth: tuple[float, float, float] | None
    timestamp_ns: int | None
    source: tuple[int, int]
    odometry: tuple[float, float, float] | None = None

    def load(self) -> NDArray[np.uint8]:
        """The image (loaded now if the source holds a loader)."""
        return self.image() if callable(self.image) else self.image


class SessionSource(Protocol):
    """One session's frames, in order."""

    @property
    def session(self) -> int:
        """The session's id."""
        ...

    def __len__(self) -> int: ...

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        """The frames from position ``start`` on."""
        ...


@dataclass(frozen=True, slots=True)
class DatasetSource:
    """A session of a dataset in the authors' layout (ground truth known, no timestamps)."""

    data: Session

    @property
    def session(self) -> int:
        return self.data.session

    def __len__(self) -> int:
        return len(self.data)

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        for position in range(start, len(self.data)):
            frame = self.data[position]
            ids = (self.data.session, frame.index)
            yield SourceFrame(frame.image, frame.pose, None, ids, frame.odometry)


def dataset_sources(sessions: Sequence[Session]) -> list[DatasetSource]:
    """The dataset sessions as frame sources."""
    return [DatasetSource(session) for session in sessions]


#: Which prior a frame gets, from its position in its session and the frame.
PriorPolicy = Callable[[int, SourceFrame], "tuple[float, float, float] | None"]


def first_frame_priors(position: int, frame: SourceFrame) -> tuple[float, float, float] | None:
    """The paper's protocol (``--priors every``): the ground truth of each session's first
    frame, nothing else.

    Raises
    ------
    DatasetError
        A session's first frame has no ground truth.
    """
    if position != 0:
        return None
    if frame.truth is None:
        raise DatasetError(
            f"--priors every needs the ground-truth pose of each session's first frame, and "
            f"session {frame.source[0]} has none: use --priors first (or none)"
        )
    return frame.truth


def resolve_priors(mode: PriorMode, sources: Sequence[SessionSource]) -> PriorMode:
    """The mode ``"auto"`` stands for with ``sources``: ``"every"`` when each session's first
    frame has a ground-truth pose, else ``"first"``; any other mode unchanged."""
    if mode != "auto":
        return mode
    return "every" if all(_first_truth_known(source) for source in sources) else "first"


def _first_truth_known(source: SessionSource) -> bool:
    """Whether the first frame of ``source`` (if any) has its ground truth."""
    frame = next(iter(source.frames()), None)
    return frame is None or frame.truth is not None


def prior_policy(mode: PriorMode, first_session: int | None) -> PriorPolicy:
    """The priors of ``mode`` (not ``"auto"``, see :func:`resolve_priors`): ``"every"``
    session's first frame at its ground truth (:func:`first_frame_priors`); with ``"first"``
    only the first frame of ``first_session`` (the session that starts an empty map; ``None``
    when the map has frames already), at its ground truth or, without one, at the origin;
    with ``"none"``, no prior (the map's first frame is its origin)."""
    if mode == "auto":
        raise ValueError("resolve the 'auto' prior mode first (resolve_priors)")
    if mode == "every":
        return first_frame_priors

    def first_only(position: int, frame: SourceFrame) -> tuple[float, float, float] | None:
        if mode == "none" or position != 0 or frame.source[0] != first_session:
            return None
        return frame.truth if frame.truth is not None else (0.0, 0.0, 0.0)

    return first_only


def drive(
    slam: Slam,
    sources: Sequence[SessionSource],
    priors: PriorMode | PriorPolicy = "every",
    progress: bool = True,
    label: str = "frames",
    where: object = None,
    lookahead: bool = True,
) -> dict[int, NDArray[np.float64]]:
    """Feed ``sources`` to ``slam`` in order and return every session's snapshot.

    ``priors`` is a mode (:func:`prior_policy`; ``"auto"`` as :func:`resolve_priors` says) or
    a policy of one's own.

    A map reopened from a file (named ``where`` in messages) continues: a session it holds
    completely is refused, and its last session, when fed again first, resumes from its first
    unstored frame (after a crash); the returned snapshots then cover every session the map
    holds. Frames are inserted with
    :meth:`Slam.insert_frames` (the next one observed on a worker thread), or without
    ``lookahead`` one after the other on this thread (the same map, on one core).

    Raises
    ------
    MapError
        A source names a session the map already holds completely.
    """
    from tqdm import tqdm

    snapshots = slam.restored_snapshots
    stored = {key: len(value) for key, value in slam.poses().items()}
    last = next(reversed(stored), None)
    for position, source in enumerate(sources):
        if source.session in stored and (source.session != last or position > 0):
            held = ", ".join(f"{k} ({n} frames)" for k, n in stored.items())
            raise MapError(
                f"session {source.session} is already in "
                f"{'the map' if where is None else f'map {where}'}, which holds sessions "
                f"{held}; feed sessions it does not hold (the last one, {last}, may be "
                "continued first)"
            )
    if isinstance(priors, str):
        first = sources[0].session if sources and not stored else None
        priors = prior_policy(resolve_priors(priors, sources), first)
    total = sum(len(s) - stored.get(s.session, 0) for s in sources)
    with tqdm(total=total, desc=label, unit="frame", disable=not progress) as bar:
        for source in sources:
            start = stored.get(source.session, 0)
            if source.session not in stored:
                slam.new_session(source.session)
            inputs = (
                FrameInput(frame.image, priors(position, frame), frame.source, wheel)
                for position, frame, wheel in _with_wheel_steps(source.frames(start), start)
            )
            inserted = (
                slam.insert_frames(inputs)
                if lookahead
                else insert_in_order(slam.observe, slam.insert_frame, inputs)
            )
            for _ in inserted:
                bar.update()
            snapshots[source.session] = slam.poses()[source.session]
    return snapshots


def _with_wheel_steps(
    frames: Iterator[SourceFrame], start: int
) -> Iterator[tuple[int, SourceFrame, tuple[float, float, float] | None]]:
    """Each frame with its position and its wheel step from the frame before it (``None``
    for the first, and where either frame's odometry pose is unknown)."""
    previous: SourceFrame | None = None
    for position, frame in enumerate(frames, start):
        step = None
        if previous is not None and previous.odometry is not None and frame.odometry is not None:
            x, y, theta = (float(v) for v in between(previous.odometry, frame.odometry))
            step = (x, y, theta)
        yield position, frame, step
        previous = frame
