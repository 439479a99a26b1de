"""Registration of two frames: descriptor matching, the robust SE(2) estimate and the checks
that decide whether the fit is usable (docs/method.md §4, §6.1). Odometry and loop
verification share it.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter

import numpy as np
from numpy.typing import ArrayLike

from gtslam.config import Config, EstimatorConfig
from gtslam.errors import EstimationError
from gtslam.estimate import RobustEstimate, estimate_transform
from gtslam.features import Features
from gtslam.matching import match_features
from gtslam.records import Reason, StageTimes

__all__ = ["Registration", "register", "robust_fit"]


@dataclass(frozen=True, slots=True, eq=False)
class Registration:
    """The outcome of registering ``train`` to ``query``: the number of ratio-test ``matches``
    and, when the fit is usable, ``estimate`` (the pose of ``train`` in ``query``, i.e.
    ``query_from_train``, with its covariance); otherwise ``estimate`` is ``None`` and
    ``reason`` says why."""

    matches: int
    estimate: RobustEstimate | None
    reason: Reason

    @property
    def usable(self) -> bool:
        """Whether the fit passed every check."""
        return self.estimate is not None


def register(query: Features, train: Features, config: Config, times: StageTimes) -> Registration:
    """Match ``query`` to ``train`` and estimate ``query_from_train``; the fit is refused with
    too few matches (``"few-matches"``) or a degenerate fit or covariance
    (``"estimation-failed"``). Matching and estimation time go to ``times``."""
    tick = perf_counter()
    matches = match_features(query, train, config.matcher.ratio, config.matcher.method)
    times.match_s += perf_counter() - tick
    count = len(matches)
    if count < config.loop.min_matches:
        return Registration(count, None, "few-matches")
    points_query, points_train = matches.points(query, train)
    tick = perf_counter()
    try:
        estimate = robust_fit(points_query, points_train, config.estimator)
    except EstimationError:
        return Registration(count, None, "estimation-failed")
    finally:
        times.estimate_s += perf_counter() - tick
    if not _positive_definite(estimate.cov):
        return Registration(count, None, "estimation-failed")
    return Registration(count, estimate, "accepted")


def robust_fit(
    points_query: ArrayLike, points_train: ArrayLike, settings: EstimatorConfig
) -> RobustEstimate:
    """:func:`gtslam.estimate_transform` of matched floor points with the estimator settings
    of a configuration: ``query_from_train`` (``EstimationError`` for degenerate geometry)."""
    return estimate_transform(
        points_query,
        points_train,
        loss=settings.loss,
        c=settings.c,
        sigma_m=settings.sigma_m,
        init=settings.init,
        ransac_threshold_m=settings.ransac_threshold_m,
        max_iterations=settings.max_iterations,
    )


def _positive_definite(cov: ArrayLike) -> bool:
    matrix = np.asarray(cov, dtype=np.float64)
    if not np.isfinite(matrix).all():
        return False
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True
