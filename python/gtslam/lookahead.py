"""Pipelined insertion (:meth:`gtslam.Slam.insert_frames`): one worker thread loads the next
frame and finds its features (ORB, which releases the GIL) while the current one is inserted;
the rest of its observation (the texture signal's data, the thumbnail) is made where it is
inserted, so the worker's share, the longer one, is as short as it can be."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.records import FrameInput, Observation

if TYPE_CHECKING:
    import gtsam

__all__ = ["SWITCH_INTERVAL_S", "insert_in_order", "insert_with_lookahead", "quick_switching"]

#: Marks the end of the input.
_END = object()
#: The interpreter's thread switch interval while frames are pipelined [s]. Between its
#: OpenCV calls the worker needs the GIL, and while the inserting thread runs Python it waits
#: for the switch interval, 5 ms by default, each time: 1.06x bare ORB's wall time per frame
#: at 1 200 frames against 1.01x with this (benches/RESULTS.md, "Issue 24").
SWITCH_INTERVAL_S = 0.0005


class _SwitchInterval:
    """The pipelines running now and the interval before the first of them began."""

    lock = threading.Lock()
    users = 0
    before = 0.0


@contextmanager
def quick_switching() -> Iterator[None]:
    """Lower the interpreter's switch interval (``sys.setswitchinterval``, process-wide) to at
    most :data:`SWITCH_INTERVAL_S` while the block runs; the previous interval is restored
    when the last of overlapping blocks ends."""
    state = _SwitchInterval
    with state.lock:
        if state.users == 0:
            state.before = sys.getswitchinterval()
            sys.setswitchinterval(min(state.before, SWITCH_INTERVAL_S))
        state.users += 1
    try:
        yield
    finally:
        with state.lock:
            state.users -= 1
            if state.users == 0:
                sys.setswitchinterval(state.before)


Observe: TypeAlias = "Callable[[NDArray[np.uint8], bool], Observation]"
Insert: TypeAlias = (
    "Callable[[Observation, ArrayLike | gtsam.Pose2 | None, tuple[int, int] | None, "
    "ArrayLike | None, ArrayLike | None], int]"
)


def insert_with_lookahead(
    observe: Observe, insert: Insert, frames: Iterable[FrameInput]
) -> Iterator[int]:
    """Yield ``insert(observation, prior, source, wheel_odometry, wheel_sigmas)`` (the fields
    of each of ``frames``) in order, with the next frame's ``observe(image, True)`` (features
    only) running on a worker thread meanwhile. ``frames`` is read one frame ahead of the
    insertions (nothing runs before the first ``next``); when the next item is unusable or the
    input raises, the current frame is still inserted before the error. The switch interval
    is lowered meanwhile (:func:`quick_switching`), until the generator ends or is closed."""
    with quick_switching(), ThreadPoolExecutor(1, thread_name_prefix="gtslam-observe") as worker:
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
        yield _insert(insert, observe(image() if callable(image) else image, False), item)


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
    return checked, worker.submit(lambda: observe(image() if callable(image) else image, True))


def _insert(insert: Insert, observation: Observation, item: FrameInput) -> int:
    return insert(observation, item.prior, item.source, item.wheel_odometry, item.wheel_sigmas)
