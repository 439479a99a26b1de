"""Wheel odometry as a robot's encoders give it, from a session's true path.

Each step's true motion (``previous_from_current``) is measured with a per-session scale error
(wheel radius and track width off by 1-2 %), Gaussian noise that grows with the distance and
the turn, and now and then a slip: the wheels turn further than the robot moves (2-5 cm more
along the step). The measured steps are integrated from the origin into the poses a
``path{K}_odometry.txt`` (or a ``nav_msgs/Odometry`` topic) holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gtslam.se2 import between, compose

__all__ = ["WheelModel", "wheel_odometry"]


@dataclass(frozen=True, slots=True)
class WheelModel:
    """How wheel odometry errs: per step, noise of standard deviation ``noise_m +
    noise_per_m * distance`` along each axis and ``noise_rad + noise_per_rad * |turn|`` in
    heading; per session, a distance scale error and a turn scale error of magnitude drawn
    from ``scale_error`` (random sign each); with probability ``slip_probability`` a step
    slips: ``slip_m`` (a range) more distance along its direction."""

    noise_m: float = 0.0005
    noise_per_m: float = 0.005
    noise_rad: float = 0.0005
    noise_per_rad: float = 0.01
    scale_error: tuple[float, float] = (0.01, 0.02)
    slip_probability: float = 0.02
    slip_m: tuple[float, float] = (0.02, 0.05)


def wheel_odometry(
    poses: NDArray[np.float64], rng: np.random.Generator, model: WheelModel | None = None
) -> tuple[NDArray[np.float64], list[int]]:
    """The wheel odometry poses ``(N, 3)`` (x, y, theta from the origin) of the true path
    ``poses`` (``(N, 3)``), and the steps that slipped (the index of the frame each ends at)."""
    model = model or WheelModel()
    poses = np.asarray(poses, dtype=np.float64)
    scale = 1.0 + rng.choice((-1.0, 1.0)) * rng.uniform(*model.scale_error)
    turn_scale = 1.0 + rng.choice((-1.0, 1.0)) * rng.uniform(*model.scale_error)
    odometry = np.zeros_like(poses)
    slips = []
    for index in range(1, len(poses)):
        dx, dy, dtheta = between(poses[index - 1], poses[index])
        distance = math.hypot(dx, dy)
        linear = model.noise_m + model.noise_per_m * distance
        angular = model.noise_rad + model.noise_per_rad * abs(dtheta)
        measured = np.array(
            [
                scale * dx + rng.normal(0.0, linear),
                scale * dy + rng.normal(0.0, linear),
                turn_scale * dtheta + rng.normal(0.0, angular),
            ]
        )
        if rng.random() < model.slip_probability and distance > 0.0:
            measured[:2] += rng.uniform(*model.slip_m) * np.array([dx, dy]) / distance
            slips.append(index)
        odometry[index] = compose(odometry[index - 1], measured)
    return odometry, slips
