"""Trajectory accuracy as the paper scores it (docs/method.md §7.1).

No alignment: every session is anchored to the ground truth by its first-frame prior (or the
first session is, and the others are placed on its map). A run with no ground truth at all
(``--priors none``) is scored after :func:`aligned`: one SE(2) transform of the whole map
that fits it best to the truth. Errors
are pooled over the located frames of all sessions: position RMSE [m] over the x-y distances
and orientation RMSE [deg] over the heading differences wrapped to (-pi, pi]. A frame that is
not on the map (a NaN estimate: a floating fragment, docs/method.md §10) is not scored, and
:func:`located_fraction` says how many were.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "aligned",
    "located_fraction",
    "orientation_rmse_deg",
    "position_rmse_m",
    "trajectory_errors",
]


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


def aligned(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> dict[int, NDArray[np.float64]]:
    """``estimates`` moved by the one SE(2) transform (rotation and translation, no scale)
    that minimises the squared position errors of the located frames of all sessions against
    ``truth`` (the 2-D Kabsch solution); unchanged without two located frames."""
    est, gt = _pooled(estimates, truth)
    located = np.isfinite(est).all(axis=1)
    out = {s: np.asarray(estimates[s], dtype=np.float64).reshape(-1, 3).copy() for s in truth}
    if located.sum() < 2:
        return out
    source, target = est[located, :2], gt[located, :2]
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    a, b = (source - source_mean).T, (target - target_mean).T
    angle = float(np.arctan2((a[0] * b[1] - a[1] * b[0]).sum(), (a * b).sum()))
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    for poses in out.values():
        poses[:, :2] = (poses[:, :2] - source_mean) @ rotation.T + target_mean
        poses[:, 2] = np.arctan2(np.sin(poses[:, 2] + angle), np.cos(poses[:, 2] + angle))
    return out


def trajectory_errors(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-frame position error [m] and wrapped heading error [rad] of the located frames
    (finite estimates), pooled over sessions.

    ``estimates`` and ``truth`` map each session to an ``(N, 3)`` array of x, y, theta with
    the same N per session.
    """
    est, gt = _pooled(estimates, truth)
    located = np.isfinite(est).all(axis=1)
    est, gt = est[located], gt[located]
    position = np.hypot(*(gt[:, :2] - est[:, :2]).T)
    delta = gt[:, 2] - est[:, 2]
    heading = np.arctan2(np.sin(delta), np.cos(delta))
    return position, heading


def located_fraction(estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]) -> float:
    """The fraction of frames with a (finite) estimate."""
    est, _ = _pooled(estimates, truth)
    return float(np.isfinite(est).all(axis=1).mean())


def _root_mean_square(values: NDArray[np.float64]) -> float:
    """NaN when no frame is located."""
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def position_rmse_m(estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]) -> float:
    """Pooled position RMSE in metres over the located frames, no alignment (NaN without
    one)."""
    position, _ = trajectory_errors(estimates, truth)
    return _root_mean_square(position)


def orientation_rmse_deg(
    estimates: Mapping[int, ArrayLike], truth: Mapping[int, ArrayLike]
) -> float:
    """Pooled orientation RMSE in degrees over the located frames, headings wrapped to
    (-pi, pi], no alignment (NaN without one)."""
    _, heading = trajectory_errors(estimates, truth)
    return float(np.rad2deg(_root_mean_square(heading)))
