"""Odometry: the between factor from a session's previous frame to its new one
(docs/method.md §6.1), from a verified registration; the paper profile's fallback
(the previous transform with an inflated covariance) when registration fails, and its
odometry factor across a session boundary."""

from __future__ import annotations

import gtsam
import numpy as np

from gtslam.config import Config
from gtslam.mapstate import MapState, SessionTrack
from gtslam.records import OdometryStatus, StageTimes
from gtslam.registration import register
from gtslam.se2 import pose2

__all__ = ["add_odometry"]


def add_odometry(
    state: MapState, session: SessionTrack, frame: int, config: Config, times: StageTimes
) -> tuple[OdometryStatus, gtsam.Pose2]:
    """Add the odometry factor of ``frame`` (not yet in ``session.frames``); returns its status
    and the frame's initial guess ``world_from_frame``."""
    graph = state.graph
    if session.frames:
        previous = session.frames[-1]
    elif config.session.cross_session_odometry and (frame - 1) in graph:
        previous = frame - 1
    else:
        return "first", gtsam.Pose2()
    fit = register(state.features[previous], state.features[frame], config, times).estimate
    boundary = not session.frames
    if fit is None and boundary:
        return "boundary-skipped", gtsam.Pose2()
    if fit is None:
        previous_from_frame = session.last_transform
        cov = np.eye(3) * config.session.odometry_fallback_variance
        status: OdometryStatus = "fallback"
    else:
        previous_from_frame = pose2(fit.pose)
        cov = fit.cov
        status = "boundary" if boundary else "ok"
    if not boundary:
        session.last_transform = previous_from_frame
    graph.add_between(previous, frame, previous_from_frame, cov)
    return status, graph.pose(previous).compose(previous_from_frame)
