"""Loop closing (docs/method.md §6.1, §10): candidates from the place index, the gates
(window, overlap, registration with its checks, the method's covariance scaling and the
covariance gate), and the factor of an accepted loop: a between factor, or an exact anchor
when the candidate's session is frozen. A loop between two parts not joined yet (a floating
fragment and the map, or two fragments) is held as a link; once enough links agree on where
one part lies in the other, the younger part joins the older with them as its loop factors.
Every verified candidate is recorded with its reason."""

from __future__ import annotations

from time import perf_counter

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Config
from gtslam.fragments import Link, agreeing_links, part_from_part
from gtslam.geometry import overlap_area
from gtslam.graph import anchor
from gtslam.mapstate import MapState
from gtslam.place import BowVector
from gtslam.records import MAP_GRAPH, LoopRecord, Reason, StageTimes
from gtslam.registration import Registrar
from gtslam.se2 import as_array, between, inverse, pose2, transform_points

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
    registrar : Registrar
        Registration with the configuration's checks.
    """

    def __init__(
        self, config: Config, footprint: NDArray[np.float64], registrar: Registrar
    ) -> None:
        self._config = config
        self._footprint = footprint
        self._registrar = registrar
        #: The frame and candidate of the latest accepted loop (guides the next frame's).
        self._latest: tuple[int, int] | None = None

    def close(
        self, state: MapState, frame: int, vector: BowVector, kld: float, times: StageTimes
    ) -> None:
        """Verify the best candidates of ``frame`` (of the current session) in score order,
        within the caps of ``config.loop``, recording each in ``state.loops``; candidates of
        the same graph inside ``loop.window_frames`` only up to the session's last frame
        joined by wheel odometry alone (docs/method.md §13), which no visual step links. A
        frame of a floating fragment gathers links: it verifies up to ``checks.attach_loops``
        times as many candidates and does not stop at ``loop.max_loops`` until its fragment
        attaches; links (loops to another part) never count towards ``loop.max_loops``."""
        settings = self._config.loop
        widen = 1 if state.located(frame) else self._config.checks.attach_loops
        most = None if settings.max_candidates is None else settings.max_candidates * widen
        tick = perf_counter()
        # At most window_frames results fall inside the window, so this many always hold
        # max_candidates outside it: the same candidates as ranking every entry.
        top_k = None if most is None else most + settings.window_frames
        results = state.places.query(vector, top_k=top_k, min_score=settings.bow_min_score)
        times.place_s += perf_counter() - tick
        verified = accepted = 0
        session = state.current
        bridge = -1 if session is None else session.last_bridge
        for candidate, score in results:
            joined = state.part[candidate] == state.part[frame]
            # Within the window odometry links the frames already, unless only the wheels do.
            across = candidate < bridge or candidate == bridge != frame
            if joined and frame - candidate < settings.window_frames and not across:
                continue
            if state.part[candidate] < MAP_GRAPH:  # dropped with its session's map
                continue
            if most is not None and verified >= most:
                break
            enough = widen == 1 or state.located(frame)
            if enough and settings.max_loops is not None and accepted >= settings.max_loops:
                break
            verified += 1
            record = self._verify(state, frame, candidate, score, kld, times)
            if record.reason == "accepted":
                self._latest = (frame, candidate)
            accepted += record.reason == "accepted"  # links do not end the search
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
        joined = state.part[candidate] == state.part[frame]
        if joined and config.policy.overlap_gate and not self._overlapping(state, frame, candidate):
            return LoopRecord.rejected(*where, "no-overlap")
        guess = self._guess(state, frame, candidate)
        fit = self._registrar.register(state.view(frame), state.view(candidate), times, guess=guess)
        if fit.estimate is None:
            return LoopRecord.rejected(*where, fit.reason, fit.matches)
        estimate = fit.estimate
        scale = state.tracker.cov_scale(frame, session, candidate, cand_session, kld)
        cov = np.asarray(estimate.cov, dtype=np.float64) * scale
        log10_lambda = float(np.log10(np.linalg.eigvalsh(cov).max()))
        accepted = bool(covariance_gate(log10_lambda, config.loop.max_log10_lambda))
        x, y, theta = (float(v) for v in estimate.pose)
        reason: Reason = "accepted" if accepted else "covariance"
        if accepted and joined:
            self._add_factor(state, Link(frame, candidate, (x, y, theta), cov))
        elif accepted:
            reason = "link"
            state.links.append(Link(frame, candidate, (x, y, theta), cov))
            self._attach(state, state.part[frame], state.part[candidate])
        return LoopRecord(
            *where,
            fit.matches,
            (x, y, theta),
            cov,
            log10_lambda,
            scale,
            accepted,
            reason,
        )

    def _guess(
        self, state: MapState, frame: int, candidate: int
    ) -> tuple[float, float, float] | None:
        """``frame_from_candidate`` from the graph when the previous frame closed a loop to a
        frame at most ``matcher.guided_neighbours`` frames from ``candidate`` and the four lie
        in one part: that loop has just put both neighbourhoods in place (docs/method.md
        §15); ``None`` otherwise."""
        reach = self._config.matcher.guided_neighbours
        if self._latest is None or reach == 0:
            return None
        previous, neighbour = self._latest
        if previous != frame - 1 or abs(neighbour - candidate) > reach:
            return None
        if len({state.part[key] for key in (previous, neighbour, frame, candidate)}) != 1:
            return None
        graph = state.graph_of(frame)
        x, y, theta = (
            float(v) for v in between(as_array(graph.pose(frame)), as_array(graph.pose(candidate)))
        )
        return x, y, theta

    def _add_factor(self, state: MapState, loop: Link, anchors: bool = True) -> None:
        """The loop factor of ``loop`` in its (one) part's graph: with ``anchors``, an anchor
        when the candidate lies in a frozen session of the map; a between factor otherwise."""
        kernel, kernel_c = self._config.loop.loop_kernel, self._config.loop.loop_kernel_c
        graph = state.graph_of(loop.frame)
        cand_session = state.records[loop.candidate].session
        frozen = anchors and state.located(loop.candidate) and self._frozen(state, cand_session)
        if frozen:
            mean, anchor_cov = anchor(graph.pose(loop.candidate), loop.pose, loop.cov)
            graph.add_anchor(loop.frame, mean, anchor_cov, kernel, kernel_c, loop.candidate)
        else:
            graph.add_between(
                loop.frame, loop.candidate, loop.pose, loop.cov, kernel, kernel_c, loop=True
            )

    def _attach(self, state: MapState, part_a: int, part_b: int) -> None:
        """Join parts ``part_a`` and ``part_b`` when ``checks.attach_loops`` of the links
        between them agree on where one lies in the other: the younger (a fragment joins the
        map, or the older of two fragments) takes the agreeing links as loop factors."""
        checks = self._config.checks
        links, transforms = [], []
        for link in state.links:
            ends = (state.part[link.frame], state.part[link.candidate])
            if ends not in ((part_a, part_b), (part_b, part_a)):
                continue
            a_from_b = part_from_part(
                link,
                as_array(state.graph_of(link.frame).pose(link.frame)),
                as_array(state.graph_of(link.candidate).pose(link.candidate)),
            )
            links.append(link)
            transforms.append(a_from_b if ends[0] == part_a else inverse(a_from_b))
        agreeing = agreeing_links(
            transforms, checks.attach_tolerance_m, checks.attach_tolerance_rad
        )
        if len(agreeing) < checks.attach_loops:
            return
        target, source = sorted((part_a, part_b))  # the map (-1) first, then the oldest fragment
        target_from_source = transforms[agreeing[0]]
        if target != part_a:
            target_from_source = inverse(target_from_source)
        # A frozen frame's anchor would hold a frame to a pose that was just guessed.
        anchors = [state.part[links[index].candidate] != source for index in agreeing]
        state.merge(source, target, pose2(target_from_source))
        state.dissolve(source, target)
        for index, may_anchor in zip(agreeing, anchors, strict=True):
            self._add_factor(state, links[index], may_anchor)
        state.graph_by_id(target).optimize()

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
            transform_points(as_array(state.graph_of(key).pose(key)), self._footprint)
            for key in (frame, candidate)
        ]
        return overlap_area(polygons[0], polygons[1]) > 0.0
