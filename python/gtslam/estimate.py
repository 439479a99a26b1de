"""Robust SE(2) transform estimation from matched floor points (docs/method.md §4).

The authors' ``TransformEstimator`` minimises the robust cost ``Σ ρ(‖T⁻¹ p_aᵢ − p_bᵢ‖ / σ)``
with GTSAM's Levenberg–Marquardt from the identity. :func:`estimate_transform` reaches the
same stationary point by iteratively reweighted least squares with closed-form weighted Kabsch
steps, from a RANSAC, Kabsch or identity start, in Rust, and returns the covariance GTSAM's
``Marginals`` gives for that problem.
"""

from __future__ import annotations

import warnings
from typing import Any, Literal

from gtslam import _core
from gtslam._arrays import as_float64
from gtslam._core import RUNNER_UP_DISTINCT_THRESHOLDS, RobustEstimate

__all__ = ["DISTINCT_THRESHOLDS", "RobustEstimate", "estimate_transform"]

#: A RANSAC hypothesis is distinct from the winner when it moves the winner's inliers by more
#: than this many ``ransac_threshold`` s, root mean square (see
#: :attr:`RobustEstimate.runner_up_inliers`).
DISTINCT_THRESHOLDS: float = RUNNER_UP_DISTINCT_THRESHOLDS

Loss = Literal["huber", "cauchy", "geman_mcclure", "none"]
Init = Literal["ransac", "kabsch", "identity"]


def estimate_transform(
    points_a: Any,
    points_b: Any,
    loss: Loss = "geman_mcclure",
    c: float = 0.354,
    sigma_m: float = 1.0,
    init: Init = "ransac",
    ransac_threshold_m: float = 0.005,
    ransac_confidence: float = 0.999,
    ransac_max_iterations: int = 1000,
    seed: int = 0,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    ransac_runner_up_ratio: float = 0.0,
    *,
    sigma: float | None = None,
    ransac_threshold: float | None = None,
) -> RobustEstimate:
    """Estimate the pose of frame b in frame a from point correspondences.

    Finds ``T = (x, y, theta)`` with ``points_a ≈ R(theta) @ points_b + (x, y)``, i.e. the
    ``T`` of GTSAM's ``p_a = T · p_b``, which ``BetweenFactorPose2(frame_a, frame_b, T)``
    expects. The residual of match ``i`` is ``r_i = T⁻¹ p_a_i − p_b_i`` and its whitened norm
    ``e_i = ‖r_i‖ / sigma = ‖p_a_i − R p_b_i − t‖ / sigma``. The estimate is a stationary point
    of ``Σ ρ(e_i)`` found by IRLS: each step solves the weighted problem in closed form
    (weighted 2-D Kabsch) with the weights ``w(e_i)`` of the current pose, until the step
    ``‖(Δx, Δy, Δtheta)‖`` is below ``tolerance`` or after ``max_iterations`` steps.

    Parameters
    ----------
    points_a, points_b
        ``(N, 2)`` float64 arrays of matched points in metres (``points_a[i]`` in frame a
        matches ``points_b[i]`` in frame b); equal ``N``, finite. Integer arrays are converted.
    loss
        Robust kernel on ``e`` with constant ``c`` (GTSAM's definitions): ``"huber"``
        (``w = 1`` if ``e <= c`` else ``c / e``), ``"cauchy"`` (``w = c² / (c² + e²)``),
        ``"geman_mcclure"`` (``w = c⁴ / (c² + e²)²``) or ``"none"`` (``w = 1``).
    c
        Kernel constant, > 0. The paper uses Geman–McClure with ``c = 0.354``.
    sigma_m
        Isotropic point noise in metres, > 0. The paper's ``sigma = 1`` makes the kernel almost
        quadratic at floor-image scales (docs/method.md §8.1 item 4); a few millimetres rejects
        false matches.
    init
        Start of IRLS. ``"ransac"``: seeded, deterministic two-point RANSAC (inlier when
        ``‖p_a − R p_b − t‖ < ransac_threshold_m``, sample count adapted to the inlier ratio and
        ``ransac_confidence``, at most ``ransac_max_iterations``; pairs with coincident points
        are skipped), its best hypothesis refined by Kabsch over its inliers, then IRLS over
        all points. ``"kabsch"``: closed-form Kabsch over all points. ``"identity"``: the
        identity pose, as the authors' Levenberg–Marquardt starts.
    ransac_threshold_m
        Inlier threshold in metres, > 0; also defines :attr:`RobustEstimate.inliers`.
    ransac_confidence
        In (0, 1): probability of drawing at least one all-inlier pair.
    ransac_max_iterations
        Cap on RANSAC samples, >= 1.
    seed
        Non-negative seed of the RANSAC sampler; the same seed gives the same result.
    max_iterations
        Cap on IRLS steps, >= 1.
    tolerance
        IRLS stops when a step is shorter than this (metres and radians), > 0.
    ransac_runner_up_ratio
        In [0, 1]. When > 0, RANSAC keeps sampling until a hypothesis with this fraction of
        the winner's inliers would have been drawn with ``ransac_confidence`` (at most
        ``ransac_max_iterations`` samples), so that :attr:`RobustEstimate.runner_up_inliers`
        finds any runner-up that strong; 0 samples for the winner alone (the fastest).
    sigma, ransac_threshold
        Deprecated names of ``sigma_m`` and ``ransac_threshold_m`` (a ``DeprecationWarning``).

    Returns
    -------
    RobustEstimate
        Frozen result: ``.pose`` ``(x, y, theta)`` in metres and radians, theta in (−π, π];
        ``.cov`` the 3×3 covariance in GTSAM Pose2 tangent order (x, y, theta), body frame of
        ``T``: ``sigma² (Σ w_i J_iᵀ J_i)⁻¹`` with ``J_i = [[−1, 0, q_iy], [0, −1, −q_ix]]``,
        ``q_i = T⁻¹ p_a_i`` and the final weights, which equals
        ``gtsam.Marginals(...).marginalCovariance`` of the robust problem; ``.weights``
        ``(N,)`` final IRLS weights in [0, 1]; ``.inliers`` the number of matches with ``‖p_a −
        R p_b − t‖ < ransac_threshold_m`` at the solution (whatever ``init``);
        ``.runner_up_inliers`` the support of the best RANSAC hypothesis *distinct* from the
        winner (the start of IRLS): among the drawn hypotheses that move the winner's inliers
        (points of b) by more than :data:`DISTINCT_THRESHOLDS` (3) thresholds root mean square,
        the most matches it explains (within ``ransac_threshold_m``) that the winner does not; 0
        when none was distinct or ``init`` is not ``"ransac"``. On a floor that repeats, a wrong
        winner tends to have the true motion close behind it (``runner_up_inliers`` near
        ``inliers``); a true winner on a clean floor has next to none (the winner's own motion
        turned by sample noise explains hardly a match the winner does not). See
        ``ransac_runner_up_ratio`` for how hard it is searched; ``.iterations`` IRLS steps
        taken; ``.converged`` whether the last step was below ``tolerance``. ``pose, cov =
        estimate_transform(...)`` unpacks it. The arrays are read-only.

    Raises
    ------
    TypeError
        If the points are not real-valued 2-D arrays.
    ValueError
        For a number of columns other than 2, unequal lengths, NaN or infinite coordinates, an
        unknown ``loss`` or ``init``, or a parameter out of range.
    gtslam.EstimationError
        For degenerate geometry: fewer than 2 matches, all points of either set coincident, or
        final weights that leave fewer than two effectively distinct points (every weight ≈ 0
        but one), which makes the information matrix singular.

    Notes
    -----
    Collinear points are *not* degenerate for a rigid 2-D fit: two distinct correspondences
    already fix the rotation (the angle between the two difference vectors) and the
    translation, and the information matrix of collinear points has determinant
    ``W² · Σ w ‖q − q̄‖² > 0`` (``W = Σ w``, ``q̄`` the weighted centroid). So collinear matches
    give the exact pose and a finite covariance, whose largest variance is the rotation's when
    the line is short.

    Examples
    --------
    >>> import numpy as np
    >>> b = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.2], [0.3, 0.1]])
    >>> a = b @ np.array([[0.0, 1.0], [-1.0, 0.0]]) + [0.5, -0.2]  # theta = pi/2
    >>> pose, cov = estimate_transform(a, b, sigma_m=0.01)
    >>> np.round(pose, 9).tolist()
    [0.5, -0.2, 1.570796327]
    """
    if sigma is not None:
        sigma_m = _renamed("sigma", "sigma_m", sigma)
    if ransac_threshold is not None:
        ransac_threshold_m = _renamed("ransac_threshold", "ransac_threshold_m", ransac_threshold)
    return _core.estimate_transform(
        as_float64(points_a, "points_a"),
        as_float64(points_b, "points_b"),
        loss=loss,
        c=c,
        sigma=sigma_m,
        init=init,
        ransac_threshold=ransac_threshold_m,
        ransac_confidence=ransac_confidence,
        ransac_max_iterations=ransac_max_iterations,
        seed=seed,
        max_iterations=max_iterations,
        tolerance=tolerance,
        ransac_runner_up_ratio=ransac_runner_up_ratio,
    )


def _renamed(old: str, new: str, value: float) -> float:
    warnings.warn(
        f"estimate_transform's {old}= is deprecated; use {new}=", DeprecationWarning, stacklevel=3
    )
    return value
