"""Odometry: where a session's new frame joins the map (docs/method.md §6.1, §10).

With the checks on (the default profile) a frame is joined only by a verified step: from
the session's last verified frame (its motion judged against the constant-velocity
prediction), else from the previous frame when that one could not be verified. When neither
verifies, the frame starts a new fragment of the session: no factor with a made-up motion.
A session's first frame joins the map at its prior, or at the origin as the map's very first
frame, and otherwise starts a floating fragment (``original-many``'s fresh map of a later
session is no world to place it in).

With the checks off (the paper profile) a failed step reuses the previous transform with an
inflated covariance, a session's first frame without a pose is held by a weak prior, and the
authors' odometry factor crosses the session boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gtsam
import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config, WheelConfig
from gtslam.graph import PoseGraph
from gtslam.mapstate import MapState, SessionTrack
from gtslam.records import MAP_GRAPH, OdometryStatus, Reason, StageTimes
from gtslam.registration import MotionPrior, Registrar, Registration
from gtslam.se2 import as_array, pose2
from gtslam.wheels import WheelCalibration, WheelStep

__all__ = ["Odometry", "Step"]


@dataclass(frozen=True, slots=True)
class Step:
    """How a frame joined its session: the odometry ``status``, the ``reason`` of the last fit
    tried with its ``inliers`` and ``matches`` (-1 when none was tried), and the accepted step
    (``source`` frame and ``pose`` of the frame in it; -1 and ``None`` without one); the
    ``fragment`` of its session the frame belongs to (0 for the session's first); ``fit``, the
    accepted step's registration (``source``'s features to the frame's), ``None`` without one."""

    status: OdometryStatus
    reason: Reason = "accepted"
    inliers: int = -1
    matches: int = -1
    source: int = -1
    pose: tuple[float, float, float] | None = None
    fragment: int = 0
    fit: Registration | None = field(default=None, compare=False, repr=False)

    @property
    def verdict(self) -> tuple[Reason, int, int, int, tuple[float, float, float] | None, int]:
        """The fields of :class:`~gtslam.records.FrameRecord` after ``source``: reason,
        inliers, matches, the step's source frame and pose, and the fragment."""
        return (self.reason, self.inliers, self.matches, self.source, self.pose, self.fragment)

    @classmethod
    def of(
        cls, status: OdometryStatus, fit: Registration, source: int = -1, fragment: int = 0
    ) -> Step:
        """The step of ``fit`` (its pose when it was usable and ``source`` is given)."""
        pose, accepted = None, None
        if fit.estimate is not None and source >= 0:
            x, y, theta = (float(v) for v in fit.estimate.pose)
            pose, accepted = (x, y, theta), fit
        return cls(status, fit.reason, fit.inliers, fit.matches, source, pose, fragment, accepted)


class Odometry:
    """Adds each new frame of a session to the map's graphs.

    Parameters
    ----------
    config : Config
        The session and check settings.
    registrar : Registrar
        Registration with the configuration's checks.
    """

    def __init__(self, config: Config, registrar: Registrar) -> None:
        self._config = config
        self._registrar = registrar
        self._calibration = WheelCalibration()

    def add(
        self,
        state: MapState,
        session: SessionTrack,
        frame: int,
        world_from_prior: gtsam.Pose2 | None,
        times: StageTimes,
        wheel: WheelStep | None = None,
    ) -> Step:
        """Add ``frame`` (not yet in ``session.frames``) to a graph with its initial guess,
        its odometry factor and its prior (``world_from_prior``, the caller's pose of it);
        ``wheel``, the wheel odometry since the session's previous frame (the checks'
        profile only, docs/method.md §13)."""
        if self._config.checks.enabled:
            step = self._verified(state, session, frame, world_from_prior, times, wheel)
            if world_from_prior is not None and step.status != "first":
                self._anchor(state, frame, world_from_prior)
            return step
        step, guess = self._paper(state, session, frame, times)
        graph = state.graph
        if world_from_prior is not None:
            self._prior(graph, frame, world_from_prior)
            guess = world_from_prior
        elif step.status in ("first", "boundary-skipped"):
            graph.add_prior(frame, guess, self._config.session.weak_prior_sigmas)
        graph.insert(frame, guess)
        return step

    def _prior(self, graph: PoseGraph, frame: int, pose: gtsam.Pose2) -> None:
        """A prior on ``frame`` at ``pose`` with variance ``session.prior_variance``."""
        sigma = math.sqrt(self._config.session.prior_variance)
        graph.add_prior(frame, pose, (sigma, sigma, sigma))

    # --- the default profile ----------------------------------------------------------------

    def _verified(
        self,
        state: MapState,
        session: SessionTrack,
        frame: int,
        world_from_prior: gtsam.Pose2 | None,
        times: StageTimes,
        wheel: WheelStep | None,
    ) -> Step:
        if not session.frames:
            session.verified, session.pending, session.has_step = frame, -1, False
            session.wheel_from_verified = (gtsam.Pose2(), np.zeros((3, 3)))
            self._calibration = WheelCalibration()  # tyres and loads change between sessions
            if world_from_prior is None and frame > 0:  # (a fresh map per session too)
                self._start_fragment(state, session, frame)  # the session's first part: 0
                return Step("first")
            # At its prior, or the map's very first frame: the map's origin.
            origin = gtsam.Pose2() if world_from_prior is None else world_from_prior
            state.add_to_part(frame, MAP_GRAPH)
            self._prior(state.graph, frame, origin)
            state.graph.insert(frame, origin)
            return Step("first")
        verified, previous = session.verified, session.frames[-1]
        raw = wheel
        if wheel is not None and self._config.wheel.calibrate:
            wheel = self._calibration.corrected(wheel)
        wheels = _accumulated(session.wheel_from_verified, wheel)
        session.wheel_from_verified = wheels
        prediction = self._prediction(session, frame)
        if wheels is not None:
            prediction = _wheel_prior(wheels, prediction, self._config.wheel)
        skip = frame - verified > 1
        fit = self._registrar.register(
            state.view(verified), state.view(frame), times, prediction, skip, loose=True
        )
        if fit.usable:
            step = self._join(state, session, verified, frame, fit)
        elif (
            session.pending >= 0
            and (
                retry := self._registrar.register(
                    state.view(session.pending), state.view(frame), times, loose=True
                )
            ).usable
        ):
            step = self._join(state, session, session.pending, frame, retry)
        elif wheel is not None:
            return self._wheel_join(state, session, previous, frame, wheel, fit)
        else:
            session.fragments += 1
            self._start_fragment(state, session, frame)
            session.pending = frame
            return Step.of("fragment", fit, fragment=session.fragments)
        if wheel is None or raw is None or step.reason == "slip":
            return step
        if step.source == previous and step.pose is not None:
            self._calibration.observe(raw, step.pose)
        if state.part[previous] == state.part[frame]:
            self._add_wheel_factor(state.graph_of(frame), previous, frame, wheel)
        return step

    def _add_wheel_factor(
        self, graph: PoseGraph, previous: int, frame: int, wheel: WheelStep
    ) -> None:
        """The wheel step as a between factor with the Cauchy kernel of ``wheel.kernel_c``
        (wheels slip: a verified loop that disagrees outweighs it)."""
        c = self._config.wheel.kernel_c
        graph.add_between(previous, frame, pose2(wheel.pose), wheel.cov, "cauchy", c)

    def _wheel_join(
        self,
        state: MapState,
        session: SessionTrack,
        previous: int,
        frame: int,
        wheel: WheelStep,
        fit: Registration,
    ) -> Step:
        """Add ``frame`` to ``previous``'s graph by the wheel step alone (no visual step
        verified): the session stays in one piece; the next frame is registered to this one as
        well (``pending``)."""
        part = state.part[previous]
        graph = state.graph_by_id(part)
        previous_from_frame = pose2(wheel.pose)
        state.add_to_part(frame, part)
        self._add_wheel_factor(graph, previous, frame, wheel)
        graph.insert(frame, graph.pose(previous).compose(previous_from_frame))
        session.pending, session.last_bridge = frame, frame
        return Step(
            "wheel",
            fit.reason,
            fit.inliers,
            fit.matches,
            previous,
            wheel.pose,
            state.records[previous].fragment,
        )

    def _prediction(self, session: SessionTrack, frame: int) -> MotionPrior | None:
        """The constant-velocity prediction of ``session.verified``-to-``frame``."""
        if not session.has_step:
            return None
        gap = frame - session.verified
        per_frame = gtsam.Pose2.Logmap(session.last_transform)
        predicted = as_array(gtsam.Pose2.Expmap(per_frame * gap))
        x, y, theta = (float(v) for v in predicted)
        sx, sy, st = (gap * s for s in self._config.checks.motion_sigmas)
        return MotionPrior((x, y, theta), (sx, sy, st))

    def _join(
        self, state: MapState, session: SessionTrack, source: int, frame: int, fit: Registration
    ) -> Step:
        """Add ``frame`` to ``source``'s graph by the verified ``fit`` (``source_from_frame``)."""
        assert fit.estimate is not None
        part = state.part[source]
        graph = state.graph_by_id(part)
        source_from_frame = pose2(fit.estimate.pose)
        state.add_to_part(frame, part)
        graph.add_between(source, frame, source_from_frame, fit.estimate.cov)
        graph.insert(frame, graph.pose(source).compose(source_from_frame))
        gap = frame - source
        session.last_transform = gtsam.Pose2.Expmap(gtsam.Pose2.Logmap(source_from_frame) / gap)
        session.has_step = True
        session.verified, session.pending = frame, -1
        session.wheel_from_verified = (gtsam.Pose2(), np.zeros((3, 3)))
        return Step.of("ok", fit, source, state.records[source].fragment)

    def _start_fragment(self, state: MapState, session: SessionTrack, frame: int) -> None:
        """Start a floating fragment of ``session`` at ``frame`` (its origin)."""
        fragment = state.new_fragment(session.session_id, frame)
        state.add_to_part(frame, fragment.fragment_id)
        self._prior(fragment.graph, frame, gtsam.Pose2())
        fragment.graph.insert(frame, gtsam.Pose2())

    def _anchor(self, state: MapState, frame: int, world_from_prior: gtsam.Pose2) -> None:
        """Add the prior of a frame joined by odometry; a frame of a floating fragment takes
        its fragment onto the map there."""
        part = state.part[frame]
        if part != MAP_GRAPH:
            fragment_from_frame = state.graph_of(frame).pose(frame)
            state.merge(part, MAP_GRAPH, world_from_prior.compose(fragment_from_frame.inverse()))
            state.dissolve(part, MAP_GRAPH)
        self._prior(state.graph, frame, world_from_prior)

    # --- the paper profile ------------------------------------------------------------------

    def _paper(
        self, state: MapState, session: SessionTrack, frame: int, times: StageTimes
    ) -> tuple[Step, gtsam.Pose2]:
        """The authors' odometry factor (the fallback and the cross-session factor); returns
        the step and the frame's initial guess."""
        graph = state.graph
        state.add_to_part(frame, MAP_GRAPH)
        if session.frames:
            previous = session.frames[-1]
        elif self._config.session.cross_session_odometry and (frame - 1) in graph:
            previous = frame - 1
        else:
            return Step("first"), gtsam.Pose2()
        fit = self._registrar.register(state.view(previous), state.view(frame), times)
        boundary = not session.frames
        if fit.estimate is None and boundary:
            return Step.of("boundary-skipped", fit), gtsam.Pose2()
        if fit.estimate is None:
            previous_from_frame = session.last_transform
            cov = np.eye(3) * self._config.session.odometry_fallback_variance
            status: OdometryStatus = "fallback"
        else:
            previous_from_frame = pose2(fit.estimate.pose)
            cov = fit.estimate.cov
            status = "boundary" if boundary else "ok"
        if not boundary:
            session.last_transform = previous_from_frame
        graph.add_between(previous, frame, previous_from_frame, cov)
        step = Step.of(status, fit, previous if fit.estimate is not None else -1)
        return step, graph.pose(previous).compose(previous_from_frame)


def _accumulated(
    so_far: tuple[gtsam.Pose2, NDArray[np.float64]] | None, wheel: WheelStep | None
) -> tuple[gtsam.Pose2, NDArray[np.float64]] | None:
    """The wheel odometry from the verified frame to this one: ``so_far`` (to the previous
    frame) composed with ``wheel``, the covariance carried into the new frame; ``None`` when
    either is unknown."""
    if so_far is None or wheel is None:
        return None
    pose, cov = so_far
    step = pose2(wheel.pose)
    back = step.inverse().AdjointMap()
    return pose.compose(step), back @ cov @ back.T + wheel.cov


def _wheel_prior(
    wheels: tuple[gtsam.Pose2, NDArray[np.float64]],
    constant_velocity: MotionPrior | None,
    settings: WheelConfig,
) -> MotionPrior:
    """The motion prior of the wheels since the verified frame (standard deviations at least
    the gate's floor), the constant-velocity prediction behind it."""
    pose, cov = wheels
    x, y, theta = (float(v) for v in as_array(pose))
    floor = (settings.gate_floor_m, settings.gate_floor_m, settings.gate_floor_rad)
    sx, sy, st = (max(float(v), f) for v, f in zip(np.sqrt(np.diag(cov)), floor, strict=True))
    return MotionPrior((x, y, theta), (sx, sy, st), constant_velocity)
