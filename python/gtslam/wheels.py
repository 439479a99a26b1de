"""Wheel odometry steps and their calibration against vision (docs/method.md §13).

Wheel odometry errs systematically: a wheel radius or track width a little off scales every
distance and every turn by the same 1-2 %. Each verified visual step of a single frame measures
that scale: :class:`WheelCalibration` keeps the ratios of the visual step's distance and turn to
the wheels' (steps long or sharp enough to tell), and corrects later wheel steps by their
medians, so a frame the wheels bridge is off by the wheels' noise only, not by their scale.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Config
from gtslam.se2 import as_array, pose2

__all__ = ["WheelCalibration", "WheelStep", "checked_wheel_step"]


@dataclass(frozen=True, slots=True)
class WheelStep:
    """The robot's motion since the session's previous frame from its wheels: ``pose``
    ``previous_from_current`` (x, y, theta) [m, rad] and its standard deviations."""

    pose: tuple[float, float, float]
    sigmas: tuple[float, float, float]

    @property
    def cov(self) -> NDArray[np.float64]:
        """The step's 3x3 covariance."""
        return np.diag(np.square(self.sigmas))


def checked_wheel_step(
    wheel_odometry: ArrayLike | None, wheel_sigmas: ArrayLike | None, config: Config
) -> WheelStep | None:
    """The wheel step of :meth:`gtslam.Slam.insert_frame` (sigmas by default from
    ``config.wheel``); ``None`` without one, or when ``config`` ignores wheel odometry (the
    checks off, or ``wheel.enabled`` false). ``ValueError`` naming what is wrong: a step that
    is not three finite numbers, sigmas that are not three positive finite numbers, sigmas
    without a step."""
    if wheel_odometry is None:
        if wheel_sigmas is not None:
            raise ValueError("wheel_sigmas without wheel_odometry")
        return None
    x, y, theta = (float(v) for v in as_array(pose2(wheel_odometry)))
    step = (x, y, theta)
    if wheel_sigmas is None:
        sigmas = config.wheel.sigmas(step)
    else:
        sigmas = _three_finite("wheel_sigmas", wheel_sigmas)
        if min(sigmas) <= 0.0:
            raise ValueError(f"wheel_sigmas must be positive, got {sigmas}")
    if not (config.wheel.enabled and config.checks.enabled):
        return None
    return WheelStep(step, sigmas)


def _three_finite(name: str, values: ArrayLike) -> tuple[float, float, float]:
    """``values`` as three finite floats; ``ValueError`` naming ``name`` otherwise."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers (x, y, theta), got {values!r}") from None
    if array.shape != (3,) or not np.isfinite(array).all():
        raise ValueError(f"{name} must be three finite numbers (x, y, theta), got {values!r}")
    x, y, theta = (float(v) for v in array)
    return (x, y, theta)


class WheelCalibration:
    """The wheels' distance and turn scales against vision: the medians of the last
    ``window`` ratios of a verified visual step to the wheel step of the same frame, counted
    for steps of at least ``min_distance_m`` (distance) or ``min_turn_rad`` (turn) whose
    ratio lies within ``bounds`` (a wilder one is a slip or a wrong fit); 1 until
    ``min_samples`` ratios are known."""

    def __init__(
        self,
        window: int = 200,
        min_samples: int = 5,
        min_distance_m: float = 0.05,
        min_turn_rad: float = 0.05,
        bounds: tuple[float, float] = (0.8, 1.25),
    ) -> None:
        self._distance: deque[float] = deque(maxlen=window)
        self._turn: deque[float] = deque(maxlen=window)
        self._min_samples = min_samples
        self._min_distance_m = min_distance_m
        self._min_turn_rad = min_turn_rad
        self._bounds = bounds

    @property
    def distance_scale(self) -> float:
        """The factor that corrects the wheels' distances."""
        return self._scale(self._distance)

    @property
    def turn_scale(self) -> float:
        """The factor that corrects the wheels' turns."""
        return self._scale(self._turn)

    def observe(self, wheel: WheelStep, visual: tuple[float, float, float]) -> None:
        """Count a verified visual step (``previous_from_current``) against the raw wheel
        step of the same frame."""
        wheel_distance = math.hypot(wheel.pose[0], wheel.pose[1])
        if wheel_distance >= self._min_distance_m:
            self._add(self._distance, math.hypot(visual[0], visual[1]) / wheel_distance)
        if abs(wheel.pose[2]) >= self._min_turn_rad:
            self._add(self._turn, visual[2] / wheel.pose[2])

    def corrected(self, wheel: WheelStep) -> WheelStep:
        """``wheel`` with its distance and turn scaled by the calibration."""
        distance, turn = self.distance_scale, self.turn_scale
        x, y, theta = wheel.pose
        return WheelStep((x * distance, y * distance, theta * turn), wheel.sigmas)

    def _add(self, ratios: deque[float], ratio: float) -> None:
        low, high = self._bounds
        if low <= ratio <= high:
            ratios.append(ratio)

    def _scale(self, ratios: deque[float]) -> float:
        return statistics.median(ratios) if len(ratios) >= self._min_samples else 1.0
