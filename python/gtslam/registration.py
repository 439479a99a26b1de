"""Registration of two frames: descriptor matching, the robust SE(2) estimate and the checks
that decide whether the fit is usable (docs/method.md §4, §6.1, §10). Odometry and loop
verification share it.

With ``config.checks.enabled`` (the default profile) a fit must pass, besides the paper's
gates (enough matches, a positive-definite covariance), the checks of docs/method.md §10:
*support* (inliers and inlier fraction), *motion* (odometry only: close to the
constant-velocity prediction), *ambiguous* (the best distinct RANSAC hypothesis is not nearly as
good, unless the images agree strictly) and *photometric* (the thumbnails agree in the shared
footprint). The verdict names the first check that failed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from time import perf_counter

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.camera import Camera
from gtslam.config import Config, EstimatorConfig
from gtslam.errors import EstimationError
from gtslam.estimate import RobustEstimate, estimate_transform
from gtslam.features import Features
from gtslam.matching import Matches, match_features, match_guided
from gtslam.photometric import Thumbnail, photometric_agreement
from gtslam.records import Reason, StageTimes
from gtslam.se2 import between, positive_definite, transform_points

__all__ = [
    "MotionPrior",
    "Registrar",
    "Registration",
    "View",
    "explained",
    "fit_inliers",
    "robust_fit",
]


@dataclass(frozen=True, slots=True, eq=False)
class View:
    """What registration needs of one frame: its features and, for the photometric check,
    its thumbnail (``None`` when the checks are off)."""

    features: Features
    thumbnail: Thumbnail | None = None


@dataclass(frozen=True, slots=True)
class MotionPrior:
    """The predicted ``query_from_train`` of an odometry step (x, y, theta) and the standard
    deviations (x [m], y [m], theta [rad]) of the prediction; ``fallback``, a second
    prediction a fit may agree with instead (the constant-velocity one behind the wheels': a
    fit that agrees only with it is a ``"slip"`` of the wheels and must agree photometrically
    as a step over an unverified frame must)."""

    pose: tuple[float, float, float]
    sigmas: tuple[float, float, float]
    fallback: MotionPrior | None = None

    def distance(self, pose: ArrayLike) -> float:
        """The Mahalanobis distance of ``pose`` from the prediction (the error's components
        in the predicted frame, angle wrapped, over the sigmas)."""
        error = between(np.asarray(self.pose, dtype=np.float64), pose)
        return float(np.linalg.norm(error / np.asarray(self.sigmas, dtype=np.float64)))


@dataclass(frozen=True, slots=True, eq=False)
class Registration:
    """The outcome of registering ``train`` to ``query``: the number of ratio-test ``matches``
    and, when the fit is usable, ``estimate`` (the pose of ``train`` in ``query``, i.e.
    ``query_from_train``, with its covariance); otherwise ``estimate`` is ``None`` and
    ``reason`` says why. ``inliers`` is the fit's inlier count (-1 without a fit) and ``ncc``
    its photometric agreement (NaN when not judged); ``matched``, the matches a usable fit was
    made from (:func:`fit_inliers`)."""

    matches: int
    estimate: RobustEstimate | None
    reason: Reason
    inliers: int = -1
    ncc: float = math.nan
    matched: Matches | None = None

    @property
    def usable(self) -> bool:
        """Whether the fit passed every check."""
        return self.estimate is not None


class Registrar:
    """Registers frames with one configuration's matching, estimation and checks.

    Parameters
    ----------
    config : Config
        The matcher, estimator, loop-gate and check settings.
    camera : Camera
        The camera of every frame (the photometric check's homography).
    guided : bool
        Whether to match near a prediction first when ``config.matcher.guided`` (docs/method.md
        §15); localisation does not, since on a floor that repeats a sampled fit of a place
        the map never saw can lock onto a look-alike that guided matches then confirm.
    """

    def __init__(self, config: Config, camera: Camera, guided: bool = True) -> None:
        self._config = config
        self._camera = camera
        self._guided = guided and config.matcher.guided
        #: The distance limit of the latest sample, for guesses (which have no sample).
        self._limit = config.matcher.guided_max_distance
        self._lever = float(np.linalg.norm(camera.footprint(), axis=1).max())

    def register(
        self,
        query: View,
        train: View,
        times: StageTimes,
        motion: MotionPrior | None = None,
        skip: bool = False,
        loose: bool = False,
        guess: tuple[float, float, float] | None = None,
    ) -> Registration:
        """Match ``query`` to ``train``, estimate ``query_from_train`` and judge the fit: too
        few matches (``"few-matches"``), a degenerate fit or covariance
        (``"estimation-failed"``), then, with the checks on, ``"support"``, ``"ambiguous"``,
        ``"motion"`` (only with a ``motion`` prior) and ``"photometric"`` (at
        ``checks.strict_min_ncc`` for a ``skip``: an odometry step over an unverified frame).
        With ``loose`` (odometry), when the ratio test leaves too few matches or too little
        support, the frames are matched again at ``checks.loose_ratio``, and a fit from those
        matches must agree photometrically as an ambiguous fit must. ``guess``, a close
        ``query_from_train`` known already (a loop next to the previous frame's), guides the
        matches as a tight prior would, without a motion gate. Matching and estimation time go
        to ``times``, the checks' to ``times.estimate_s``."""
        config = self._config
        checks = config.checks
        ratio = config.matcher.ratio
        verdict = self._register(query, train, times, ratio, motion, skip, False, guess)
        loose = loose and checks.enabled and checks.loose_ratio > config.matcher.ratio
        if verdict.usable or not loose or verdict.reason not in ("few-matches", "support"):
            return verdict
        second = self._register(query, train, times, checks.loose_ratio, motion, skip, True, guess)
        return second if second.usable else verdict

    def _register(
        self,
        query: View,
        train: View,
        times: StageTimes,
        ratio: float,
        motion: MotionPrior | None,
        skip: bool,
        contested: bool,
        guess: tuple[float, float, float] | None,
    ) -> Registration:
        """:meth:`register` with matches at the ratio test's ``ratio``; ``contested`` holds
        every fit to the ambiguous fits' photometric bar."""
        prediction = self._prediction(query, train, times, ratio, motion, guess)
        if prediction is not None:
            pose, rival, radius, limit = prediction
            tick = perf_counter()
            guided = match_guided(query.features, train.features, pose, radius, ratio, limit)
            times.match_s += perf_counter() - tick
            times.guided += 1
            verdict = self._judge(query, train, times, guided, motion, skip, contested, rival)
            if verdict.usable:
                return verdict
            times.guided_fallbacks += 1
        tick = perf_counter()
        matches = match_features(query.features, train.features, ratio, self._config.matcher.method)
        times.match_s += perf_counter() - tick
        return self._judge(query, train, times, matches, motion, skip, contested)

    def _prior_spread(self, motion: MotionPrior) -> float | None:
        """How far a floor point may lie from where ``motion`` puts it, at the motion gate
        (``checks.max_motion_mahalanobis`` sigmas over the camera's footprint); ``None`` when
        that exceeds ``matcher.guided_prior_radius_m``: too loose a prior to guide by."""
        gate = self._config.checks.max_motion_mahalanobis
        sx, sy, st = motion.sigmas
        spread = gate * (math.hypot(sx, sy) + st * self._lever)
        return spread if spread <= self._config.matcher.guided_prior_radius_m else None

    def _prediction(
        self,
        query: View,
        train: View,
        times: StageTimes,
        ratio: float,
        motion: MotionPrior | None,
        guess: tuple[float, float, float] | None,
    ) -> tuple[tuple[float, float, float], float, float, int] | None:
        """Where guided matching looks (``query_from_train``), the share of a rival motion seen
        there, the search radius and the distance limit (docs/method.md §15): the caller's
        ``guess`` or a tight ``motion`` prior (no rival seen; the radius at least the prior's
        spread), else the fit of a sample of the query's features matched against all of the
        train's when it is well supported and its runner-up has less than
        ``checks.ambiguous_runner_up_ratio`` of its inliers (the limit then at most the
        sample's farthest match); ``None``: match exhaustively (guiding off, the checks off,
        or no clear prediction). Guided matches see no rival far from the prediction: the
        sample's runner-up stands in for it in the checks."""
        config = self._config
        matcher, checks = config.matcher, config.checks
        if not (self._guided and checks.enabled) or matcher.method != "bruteforce":
            return None
        radius, limit = matcher.guided_radius_m, matcher.guided_max_distance
        if guess is not None:
            return guess, 0.0, radius, self._limit
        if motion is not None and (spread := self._prior_spread(motion)) is not None:
            return motion.pose, 0.0, max(radius, spread), limit
        rows = len(query.features)
        if rows <= matcher.guided_sample or len(train.features) < 2:
            return None
        tick = perf_counter()
        sample = _sample_rows(rows, matcher.guided_sample)
        descriptors = query.features.descriptors[sample]
        matches = match_features(descriptors, train.features, ratio)
        times.match_s += perf_counter() - tick
        if len(matches) < max(config.loop.min_matches, checks.min_inliers):
            return None
        tick = perf_counter()
        try:
            coarse = robust_fit(
                query.features.points_m[sample[matches.query_idx]],
                train.features.points_m[matches.train_idx],
                config.estimator,
                checks.runner_up_search,
            )
        except EstimationError:
            return None
        finally:
            times.estimate_s += perf_counter() - tick
        if coarse.inliers < checks.min_inliers:
            return None
        rival = coarse.runner_up_inliers / coarse.inliers
        if rival >= checks.ambiguous_runner_up_ratio:
            return None
        x, y, theta = (float(v) for v in coarse.pose)
        # No guided match farther than the farthest the ratio test let through in the sample.
        self._limit = min(limit, int(matches.distances.max()))
        return (x, y, theta), rival, radius, self._limit

    def _judge(
        self,
        query: View,
        train: View,
        times: StageTimes,
        matches: Matches,
        motion: MotionPrior | None,
        skip: bool,
        contested: bool,
        rival: float = 0.0,
    ) -> Registration:
        """Estimate and check the fit of ``matches``; ``rival``, the share of a rival motion
        seen before guided matching (the checks take the larger of it and the fit's)."""
        config = self._config
        count = len(matches)
        if count < config.loop.min_matches:
            return Registration(count, None, "few-matches")
        points_query, points_train = matches.points(query.features, train.features)
        checks = config.checks
        tick = perf_counter()
        try:
            if not checks.enabled:
                estimate = robust_fit(points_query, points_train, config.estimator)
                usable = positive_definite(estimate.cov)
                reason: Reason = "accepted" if usable else "estimation-failed"
                verdict = Registration(
                    count, estimate if usable else None, reason, estimate.inliers
                )
            else:
                verdict = self._hypotheses(
                    query, train, points_query, points_train, motion, skip, contested, rival
                )
        except EstimationError:
            return Registration(count, None, "estimation-failed")
        finally:
            times.estimate_s += perf_counter() - tick
        return replace(verdict, matched=matches) if verdict.usable else verdict

    def _hypotheses(
        self,
        query: View,
        train: View,
        points_query: NDArray[np.float64],
        points_train: NDArray[np.float64],
        motion: MotionPrior | None,
        skip: bool,
        contested: bool,
        rival: float,
    ) -> Registration:
        """Fit and check up to ``checks.hypotheses`` motions: when a fit fails a check other
        than support, the next is fitted to the matches it does not explain (on a floor that
        repeats, the true motion is most often the runner-up) and must then agree
        photometrically as an ambiguous fit must."""
        config = self._config
        checks = config.checks
        count = len(points_query)
        first: Registration | None = None
        for attempt in range(checks.hypotheses):
            estimate = robust_fit(
                points_query, points_train, config.estimator, checks.runner_up_search
            )
            if not positive_definite(estimate.cov):
                verdict = Registration(count, None, "estimation-failed", estimate.inliers)
                return first or verdict
            reason, ncc = self._check(
                query,
                train,
                estimate,
                len(points_query),
                motion,
                skip,
                contested or attempt > 0,
                rival,
            )
            if reason in ("accepted", "slip"):
                return Registration(count, estimate, reason, estimate.inliers, ncc)
            first = first or Registration(count, None, reason, estimate.inliers, ncc)
            if reason == "support":
                break
            threshold = config.estimator.ransac_threshold_m
            rest = ~_within(points_query, points_train, estimate.pose, threshold)
            if np.count_nonzero(rest) < max(config.loop.min_matches, checks.min_inliers):
                break
            points_query, points_train = points_query[rest], points_train[rest]
        assert first is not None
        return first

    def _check(
        self,
        query: View,
        train: View,
        estimate: RobustEstimate,
        matches: int,
        motion: MotionPrior | None,
        skip: bool,
        contested: bool,
        rival: float = 0.0,
    ) -> tuple[Reason, float]:
        """The first check ``estimate`` fails (``"accepted"`` if none, ``"slip"`` if it passed
        against the motion prior's fallback only) and its NCC; ``contested``: a
        better-supported motion was rejected before it. A fit whose runner-up
        has more than ``max_runner_up_ratio`` of its inliers is ambiguous unless the images
        agree at ``strict_min_ncc``: geometry cannot choose between the two, the pixels can. A
        *clear* fit (no distinct runner-up, ``clear_inlier_fraction`` of the matches explained,
        neither a skip nor contested) needs no photometric check. ``rival``: the share of a rival
        motion seen before guided matching, which stands in for the runner-up when larger."""
        checks = self._config.checks
        inliers = estimate.inliers
        if inliers < checks.min_inliers or inliers < checks.min_inlier_fraction * matches:
            return "support", math.nan
        passed: Reason = "accepted"
        if motion is not None and motion.distance(estimate.pose) > checks.max_motion_mahalanobis:
            fallback = motion.fallback
            if fallback is None or fallback.distance(estimate.pose) > checks.max_motion_mahalanobis:
                return "motion", math.nan
            passed, skip = "slip", True  # the wheels disagree: the pixels must agree strictly
        clear = (
            estimate.runner_up_inliers == 0
            and rival == 0.0
            and inliers >= checks.clear_inlier_fraction * matches
            and not (skip or contested)
        )
        ncc = math.nan
        if clear:  # no rival motion and (nearly) every match explained: no pixels needed
            return passed, ncc
        if query.thumbnail is not None and train.thumbnail is not None:
            ncc = photometric_agreement(
                query.thumbnail,
                train.thumbnail,
                estimate.pose,
                self._camera,
                detail_sigma_px=checks.ncc_detail_px,
            ).ncc
        runner_up = max(estimate.runner_up_inliers / inliers, rival)
        if runner_up > checks.max_runner_up_ratio and not ncc >= checks.strict_min_ncc:
            return "ambiguous", ncc
        needed = checks.min_ncc
        if contested or runner_up >= checks.ambiguous_runner_up_ratio:
            needed = max(needed, checks.ambiguous_min_ncc)
        if skip:
            needed = max(needed, checks.strict_min_ncc)
        return ("photometric" if ncc < needed else passed), ncc


def fit_inliers(
    fit: Registration, query: Features, train: Features, threshold_m: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The rows of ``query`` and ``train`` (the features ``fit`` registered) of the matches the
    usable ``fit`` explains (:func:`explained`); empty without a usable fit."""
    if fit.estimate is None or fit.matched is None:
        empty = np.empty(0, dtype=np.intp)
        return empty, empty
    return explained(fit.matched, query, train, fit.estimate.pose, threshold_m)


def explained(
    matches: Matches,
    query: Features,
    train: Features,
    query_from_train: ArrayLike,
    threshold_m: float,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The rows of ``query`` and ``train`` of the ``matches`` that the motion
    ``query_from_train`` explains within ``threshold_m`` [m] (the estimator's inlier
    threshold)."""
    keep = _within(*matches.points(query, train), query_from_train, threshold_m)
    return matches.query_idx[keep], matches.train_idx[keep]


def _within(
    points_query: NDArray[np.float64],
    points_train: NDArray[np.float64],
    query_from_train: ArrayLike,
    threshold_m: float,
) -> NDArray[np.bool_]:
    """Which point pairs the motion ``query_from_train`` explains within ``threshold_m``."""
    residual = np.linalg.norm(
        points_query - transform_points(query_from_train, points_train), axis=1
    )
    return np.asarray(residual < threshold_m)


def robust_fit(
    points_query: ArrayLike,
    points_train: ArrayLike,
    settings: EstimatorConfig,
    runner_up_search: float = 0.0,
) -> RobustEstimate:
    """:func:`gtslam.estimate_transform` of matched floor points with the estimator settings
    of a configuration: ``query_from_train`` (``EstimationError`` for degenerate geometry);
    ``runner_up_search`` is its ``ransac_runner_up_ratio``."""
    return estimate_transform(
        points_query,
        points_train,
        loss=settings.loss,
        c=settings.c,
        sigma_m=settings.sigma_m,
        init=settings.init,
        ransac_threshold_m=settings.ransac_threshold_m,
        max_iterations=settings.max_iterations,
        ransac_runner_up_ratio=runner_up_search,
    )


@lru_cache(maxsize=64)
def _sample_rows(rows: int, count: int) -> NDArray[np.intp]:
    """``count`` rows spread evenly over ``rows`` (read-only; the same for every frame)."""
    sample = np.linspace(0, rows - 1, count).astype(np.intp)
    sample.flags.writeable = False
    return sample
