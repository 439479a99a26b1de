"""Trajectory accuracy as the paper scores it (docs/method.md §7.1).

No alignment: every session is anchored to the ground truth by its first-frame prior. Errors
are pooled over all frames of all sessions: position RMSE [m] over the x-y distances and
orientation RMSE [deg] over the heading differences wrapped to (-pi, pi].
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["orientation_rmse_deg", "position_rmse_m", "trajectory_errors"]


def _pooled(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stack the sessions' ``(N, 3)`` poses in session order, checking they correspond."""
    if set(estimates) != set(truth):
        raise ValueError(
            f"estimates cover sessions {sorted(estimates)} but the ground truth {sorted(truth)}"
        )
    if not estimates:
        raise ValueError("no sessions to score")
    est_rows, gt_rows = [], []
    for session in sorted(truth):
        est = np.asarray(estimates[session], dtype=np.float64).reshape(-1, 3)
        gt = np.asarray(truth[session], dtype=np.float64).reshape(-1, 3)
        if est.shape != gt.shape:
            raise ValueError(
                f"session {session}: {len(est)} estimates for {len(gt)} ground-truth poses"
            )
        if len(gt) == 0:
            raise ValueError(f"session {session} has no poses")
        est_rows.append(est)
        gt_rows.append(gt)
    return np.vstack(est_rows), np.vstack(gt_rows)


def trajectory_errors(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-frame position error [m] and wrapped heading error [rad], pooled over sessions.

    ``estimates`` and ``truth`` map each session to an ``(N, 3)`` array of x, y, theta with
    the same N per session.
    """
    est, gt = _pooled(estimates, truth)
    position = np.hypot(*(gt[:, :2] - est[:, :2]).T)
    delta = gt[:, 2] - est[:, 2]
    heading = np.arctan2(np.sin(delta), np.cos(delta))
    return position, heading


def position_rmse_m(estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]) -> float:
    """Pooled position RMSE in metres, no alignment."""
    position, _ = trajectory_errors(estimates, truth)
    return float(np.sqrt(np.mean(position**2)))


def orientation_rmse_deg(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> float:
    """Pooled orientation RMSE in degrees, headings wrapped to (-pi, pi], no alignment."""
    _, heading = trajectory_errors(estimates, truth)
    return float(np.rad2deg(np.sqrt(np.mean(heading**2))))
