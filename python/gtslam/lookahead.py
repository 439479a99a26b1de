"""Pipelined insertion (:meth:`gtslam.Slam.insert_frames`): one worker thread loads the next
frame and observes it (ORB, which releases the GIL) while the current one is inserted."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.records import FrameInput, Observation

if TYPE_CHECKING:
    import gtsam

__all__ = ["insert_in_order", "insert_with_lookahead"]

#: Marks the end of the input.
_END = object()

Observe: TypeAlias = "Callable[[NDArray[np.uint8]], Observation]"
Insert: TypeAlias = (
    "Callable[[Observation, ArrayLike | gtsam.Pose2 | None, tuple[int, int] | None, "
    "ArrayLike | None, ArrayLike | None], int]"
)


def insert_with_lookahead(
    observe: Observe, insert: Insert, frames: Iterable[FrameInput]
) -> Iterator[int]:
    """Yield ``insert(observation, prior, source, wheel_odometry, wheel_sigmas)`` (the fields
    of each of ``frames``) in order, with the next frame's ``observe`` running on a worker
    thread meanwhile. ``frames`` is read one frame ahead of the insertions (nothing runs before
    the first ``next``); when the next item is unusable or the input raises, the current frame
    is still inserted before the error."""
    with ThreadPoolExecutor(1, thread_name_prefix="gtslam-observe") as worker:
        items = iter(frames)
        ahead = _submit(worker, observe, next(items, _END))
        while ahead is not None:
            item, observed = ahead
            observation = observed.result()
            try:
                ahead = _submit(worker, observe, next(items, _END))
            except Exception:
                yield _insert(insert, observation, item)
                raise
            yield _insert(insert, observation, item)


def insert_in_order(
    observe: Observe, insert: Insert, frames: Iterable[FrameInput]
) -> Iterator[int]:
    """:func:`insert_with_lookahead` on one thread: each frame observed, then inserted (the
    same map, on one core)."""
    for item in frames:
        image = _checked(item).image
        yield _insert(insert, observe(image() if callable(image) else image), item)


def _checked(item: object) -> FrameInput:
    if not isinstance(item, FrameInput):
        raise TypeError(f"insert_frames needs gtslam.FrameInput items, got {type(item).__name__}")
    return item


def _submit(
    worker: ThreadPoolExecutor, observe: Observe, item: object
) -> tuple[FrameInput, Future[Observation]] | None:
    """Start observing ``item`` on ``worker`` (``None`` at the end of the input)."""
    if item is _END:
        return None
    checked = _checked(item)
    image = checked.image
    return checked, worker.submit(lambda: observe(image() if callable(image) else image))


def _insert(insert: Insert, observation: Observation, item: FrameInput) -> int:
    return insert(observation, item.prior, item.source, item.wheel_odometry, item.wheel_sigmas)
