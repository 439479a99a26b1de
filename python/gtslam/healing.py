"""Healing a pose graph (docs/method.md §10.3): which factors of a graph to distrust once loops
contradict it.

:func:`rejected_factors` solves the graph with graduated non-convexity (GTSAM's
``GncLMOptimizer``, truncated least squares: a factor counts while its Mahalanobis distance
stays within its bound, priors are known inliers) from the current estimate and returns the
slots it rejects. The caller makes rejecting an odometry factor cost :data:`ODOMETRY_COST`
loops, so that where rejecting one odometry factor or one loop explains the graph alike, the
loop goes: a step was checked against the motion, a loop on a floor that repeats was not.
Between the last frame a loop or prior holds and the next, the graph
cannot tell which odometry factor of the run is wrong: rejecting any one of them explains the
loops alike. :func:`least_plausible_step` then names the one whose step is farthest from the
run's median step, as a wrong fit's is.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

import gtsam
import numpy as np

__all__ = [
    "ODOMETRY_COST",
    "gaussian_noise",
    "least_plausible_step",
    "loop_free_run",
    "rejected_factors",
]

#: What rejecting an odometry factor costs in truncated least squares, in loops.
ODOMETRY_COST = 2
#: The spread below which steps count as equal (m, m, rad per frame).
_STEP_FLOOR = np.array([1e-3, 1e-3, 1e-3])


def gaussian_noise(noise: Any) -> Any:
    """A factor's noise model (a GTSAM ``noiseModel``) without its robust kernel."""
    return noise.noise() if isinstance(noise, gtsam.noiseModel.Robust) else noise


def rejected_factors(
    graph: gtsam.NonlinearFactorGraph,
    estimate: gtsam.Values,
    known_inliers: Collection[int],
    max_mahalanobis: float,
    costs: Sequence[int],
    params: gtsam.LevenbergMarquardtParams,
) -> tuple[set[int], gtsam.Values]:
    """The slots of ``graph`` that truncated-least-squares GNC from ``estimate`` rejects, and
    its solution. Each factor is taken without its kernel, an inlier within
    ``max_mahalanobis``; slot i enters as ``costs[i]`` copies with ``costs[i]`` times its
    covariance (the same least squares; rejecting it costs ``costs[i]`` times as much, and it
    is an inlier within ``sqrt(costs[i])`` times the bound), rejected when its copies' mean
    weight is under one half."""
    gaussian = gtsam.NonlinearFactorGraph()
    owners: list[int] = []
    inliers: list[int] = []
    for slot in range(graph.size()):
        factor: Any = graph.at(slot)  # its own class: GTSAM's bindings downcast
        noise = gaussian_noise(factor.noiseModel())
        copies = int(costs[slot])
        if copies > 1:
            noise = gtsam.noiseModel.Gaussian.Covariance(noise.covariance() * copies)
        for _ in range(copies):
            if slot in known_inliers:
                inliers.append(len(owners))
            gaussian.add(factor.cloneWithNewNoiseModel(noise))
            owners.append(slot)
    gnc_params = gtsam.GncLMParams(params)
    gnc_params.setLossType(gtsam.GncLossType.TLS)
    gnc_params.setKnownInliers(inliers)
    optimizer = gtsam.GncLMOptimizer(gaussian, estimate, gnc_params)
    optimizer.setInlierCostThresholds(0.5 * max_mahalanobis**2)
    solution = optimizer.optimize()
    sums = np.bincount(owners, np.asarray(optimizer.getWeights(), dtype=np.float64))
    weights = sums / np.bincount(owners)
    return {int(slot) for slot in np.flatnonzero(weights < 0.5)}, solution


def loop_free_run(
    slot: int,
    ends: Mapping[int, tuple[int, int]],
    into: Mapping[int, int],
    out_of: Mapping[int, list[int]],
    held: Collection[int],
) -> list[int]:
    """The odometry slots of the run through odometry slot ``slot`` whose inner frames no loop
    or prior holds: ``ends`` gives each odometry slot's (source, frame), ``into`` the slot
    that joins a frame, ``out_of`` the slots that leave one, ``held`` the frames held."""
    run = [slot]
    frame = ends[slot][0]
    while frame not in held and frame in into:
        run.insert(0, into[frame])
        frame = ends[into[frame]][0]
    frame = ends[slot][1]
    while frame not in held and len(out_of.get(frame, ())) == 1:
        run.append(out_of[frame][0])
        frame = ends[out_of[frame][0]][1]
    return run


def least_plausible_step(steps: Sequence[gtsam.Pose2], gaps: Sequence[int]) -> int | None:
    """The index of the step (``source_from_frame`` over ``gaps`` frames) farthest from the
    steps' median per-frame motion in units of their spread (median absolute deviation);
    ``None`` unless one stands out alone (fewer than three steps, or a tie)."""
    if len(steps) < 3:
        return None
    per_frame = np.array(
        [np.asarray(gtsam.Pose2.Logmap(step)) / gap for step, gap in zip(steps, gaps, strict=True)]
    )
    median = np.median(per_frame, axis=0)
    spread = 1.4826 * np.median(np.abs(per_frame - median), axis=0)
    scores = (np.abs(per_frame - median) / np.maximum(spread, _STEP_FLOOR)).max(axis=1)
    order = np.argsort(scores)
    if scores[order[-1]] <= scores[order[-2]]:
        return None
    return int(order[-1])
