"""Loop closing (docs/method.md §6.1): candidates from the place index, the gates
(window, overlap, registration, the method's covariance scaling and the covariance gate), and
the factor of an accepted loop: a between factor, or an exact anchor when the candidate's
session is frozen. Every verified candidate is recorded with its reason."""

from __future__ import annotations

from time import perf_counter

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Config
from gtslam.geometry import overlap_area
from gtslam.graph import anchor
from gtslam.mapstate import MapState
from gtslam.place import BowVector
from gtslam.records import LoopRecord, StageTimes
from gtslam.registration import register
from gtslam.se2 import as_array, transform_points

__all__ = ["LoopCloser", "covariance_gate"]


def covariance_gate(log10_lambda_max: ArrayLike, max_log10_lambda: float) -> NDArray[np.bool_]:
    """The loop acceptance gate: log10 of the (scaled) covariance's largest eigenvalue at most
    ``max_log10_lambda`` (elementwise; NaN, a candidate without covariance, fails)."""
    return np.asarray(np.asarray(log10_lambda_max, dtype=np.float64) <= max_log10_lambda)


class LoopCloser:
    """Closes the loops of new frames in one map.

    Parameters
    ----------
    config : Config
        The method and its loop settings.
    footprint : ndarray, shape (M, 2)
        The camera's floor polygon in the robot frame [m] (the overlap gate).
    """

    def __init__(self, config: Config, footprint: NDArray[np.float64]) -> None:
        self._config = config
        self._footprint = footprint

    def close(
        self, state: MapState, frame: int, vector: BowVector, kld: float, times: StageTimes
    ) -> None:
        """Verify the best candidates of ``frame`` (of the current session) in score order,
        within the caps of ``config.loop``, recording each in ``state.loops``."""
        settings = self._config.loop
        tick = perf_counter()
        # At most window_frames results fall inside the window, so this many always hold
        # max_candidates outside it: the same candidates as ranking every entry.
        top_k = (
            None
            if settings.max_candidates is None
            else settings.max_candidates + settings.window_frames
        )
        results = state.places.query(vector, top_k=top_k, min_score=settings.bow_min_score)
        times.place_s += perf_counter() - tick
        verified = accepted = 0
        for candidate, score in results:
            if frame - candidate < settings.window_frames:
                continue
            if settings.max_candidates is not None and verified >= settings.max_candidates:
                break
            if settings.max_loops is not None and accepted >= settings.max_loops:
                break
            verified += 1
            record = self._verify(state, frame, candidate, score, kld, times)
            accepted += record.accepted
            state.loops.append(record)

    def _verify(
        self,
        state: MapState,
        frame: int,
        candidate: int,
        score: float,
        kld: float,
        times: StageTimes,
    ) -> LoopRecord:
        """Gate one candidate; add its loop factor if it passes."""
        config = self._config
        assert state.current is not None
        session = state.current.session_id
        cand_session = state.records[candidate].session
        where = (frame, session, candidate, cand_session, score)
        if config.policy.overlap_gate and not self._overlapping(state, frame, candidate):
            return LoopRecord.rejected(*where, "no-overlap")
        fit = register(state.features[frame], state.features[candidate], config, times)
        if fit.estimate is None:
            return LoopRecord.rejected(*where, fit.reason, fit.matches)
        estimate = fit.estimate
        scale = state.tracker.cov_scale(frame, session, candidate, cand_session, kld)
        cov = np.asarray(estimate.cov, dtype=np.float64) * scale
        log10_lambda = float(np.log10(np.linalg.eigvalsh(cov).max()))
        accepted = bool(covariance_gate(log10_lambda, config.loop.max_log10_lambda))
        kernel, kernel_c = config.loop.loop_kernel, config.loop.loop_kernel_c
        if accepted and self._frozen(state, cand_session):
            mean, anchor_cov = anchor(state.graph.pose(candidate), estimate.pose, cov)
            state.graph.add_anchor(frame, mean, anchor_cov, kernel, kernel_c)
        elif accepted:
            state.graph.add_between(
                frame, candidate, estimate.pose, cov, kernel, kernel_c, loop=True
            )
        x, y, theta = (float(v) for v in estimate.pose)
        return LoopRecord(
            *where,
            fit.matches,
            (x, y, theta),
            cov,
            log10_lambda,
            scale,
            accepted,
            "accepted" if accepted else "covariance",
        )

    def _frozen(self, state: MapState, session_id: int) -> bool:
        """Whether ``session_id`` is frozen: older than the ``session.live_sessions`` most
        recent, and followed by more than ``session.live_frames`` frames, its own included."""
        settings = self._config.session
        if settings.live_sessions is None:
            return False
        assert state.current is not None
        session = state.sessions[session_id]
        if session.position > state.current.position - settings.live_sessions:
            return False
        frames_since = len(state.features) - session.frames[0]
        return settings.live_frames is None or frames_since > settings.live_frames

    def _overlapping(self, state: MapState, frame: int, candidate: int) -> bool:
        """Whether the current estimates' floor footprints intersect (any positive area)."""
        polygons = [
            transform_points(as_array(state.graph.pose(key)), self._footprint)
            for key in (frame, candidate)
        ]
        return overlap_area(polygons[0], polygons[1]) > 0.0
