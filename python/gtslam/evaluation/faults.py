"""Faults put into a run on purpose, past every check (docs/method.md §10.3): the way to show
that the pose graph heals when a wrong factor gets through.

:func:`wrong_odometry` replaces the odometry factor that joins one frame by its measurement
composed with an error, and moves the frame's initial guess with it (as a wrong fit would);
:func:`false_loop` adds a loop factor between two frames that do not see the same floor, with
the covariance and kernel of a real loop and a record in :meth:`gtslam.Slam.loop_closures`.
Both patch the session core for the duration of a ``with`` block, for every run in the
process: use them in tests and benchmarks only.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any
from unittest import mock

import gtsam
import numpy as np
from numpy.typing import ArrayLike

from gtslam.fragments import Link
from gtslam.graph import PoseGraph
from gtslam.loop_closing import LoopCloser
from gtslam.mapstate import MapState
from gtslam.place import BowVector
from gtslam.records import LoopRecord, StageTimes
from gtslam.se2 import pose2

__all__ = ["false_loop", "wrong_odometry"]


@contextmanager
def wrong_odometry(frame: int, error: ArrayLike) -> Iterator[list[int]]:
    """Within the block, the odometry factor ending at global frame ``frame`` measures
    ``step ∘ error`` (``error`` = x [m], y [m], theta [rad] in the frame) instead of the fitted
    step, and the frame's initial guess follows it. Yields a list that holds ``frame`` once
    the fault has been injected."""
    wrong = pose2(error)
    injected: list[int] = []
    guess: dict[PoseGraph, tuple[int, gtsam.Pose2]] = {}
    add_between, insert = PoseGraph.add_between, PoseGraph.insert

    def faulty_between(
        graph: PoseGraph, key_a: int, key_b: int, a_from_b: Any, *args: Any, **kwargs: Any
    ) -> None:
        if key_b == frame and not kwargs.get("loop", False) and not injected:
            a_from_b = pose2(a_from_b).compose(wrong)
            injected.append(frame)
            guess[graph] = (key_a, a_from_b)
        add_between(graph, key_a, key_b, a_from_b, *args, **kwargs)

    def faulty_insert(graph: PoseGraph, key: int, initial: Any) -> None:
        if key == frame and graph in guess:
            source, source_from_frame = guess.pop(graph)
            initial = graph.pose(source).compose(source_from_frame)
        insert(graph, key, initial)

    with (
        mock.patch.object(PoseGraph, "add_between", faulty_between),
        mock.patch.object(PoseGraph, "insert", faulty_insert),
    ):
        yield injected


@contextmanager
def false_loop(
    frame: int, candidate: int, frame_from_candidate: ArrayLike, sigma: float = 1e-3
) -> Iterator[list[LoopRecord]]:
    """Within the block, once global frame ``frame`` has closed its loops, a loop to the
    earlier ``candidate`` measuring ``frame_from_candidate`` (x, y, theta) is accepted as if
    it had been verified: the factor a real loop gets (the configured kernel, an anchor when
    the candidate is frozen) with an isotropic covariance of ``sigma`` (m and rad; a
    typical fit's), and a record with reason ``accepted``. Yields the list that holds the
    record once injected."""
    x, y, theta = (float(v) for v in np.asarray(frame_from_candidate, dtype=np.float64))
    cov = np.eye(3) * sigma**2
    injected: list[LoopRecord] = []
    close = LoopCloser.close

    def faulty_close(
        closer: LoopCloser,
        state: MapState,
        key: int,
        vector: BowVector,
        kld: float,
        times: StageTimes,
    ) -> None:
        close(closer, state, key, vector, kld, times)
        if key != frame or injected:
            return
        if state.part[candidate] != state.part[frame]:
            raise ValueError(f"frames {frame} and {candidate} are not in one graph")
        assert state.current is not None
        link = Link(frame, candidate, (x, y, theta), cov)
        closer._add_factor(state, link)
        record = LoopRecord(
            frame,
            state.current.session_id,
            candidate,
            state.records[candidate].session,
            0.0,
            -1,
            link.pose,
            cov,
            float(np.log10(sigma**2)),
            1.0,
            True,
            "accepted",
        )
        state.loops.append(record)
        injected.append(record)

    with mock.patch.object(LoopCloser, "close", faulty_close):
        yield injected
