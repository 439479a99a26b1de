"""Loop-closure candidates judged by ground truth (docs/method.md §7.3).

A candidate is a true loop when the ground-truth floor outlines of its two frames overlap
(any positive area; the exact outline, non-convex through a distorted lens); its error compares
the estimated pose of the candidate in the current frame with the ground-truth one,
``GT_cur⁻¹ ∘ GT_cand``. Confusion matrices count candidates by truth (rows: no loop, loop) and
decision (columns: rejected, accepted), as scikit-learn's ``confusion_matrix(labels=[False,
True])`` does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gtslam._deprecation import alias_getattr
from gtslam.camera import Camera
from gtslam.evaluation.rundata import Columns
from gtslam.geometry import overlap_area, simple_overlap_area
from gtslam.loop_closing import covariance_gate
from gtslam.runner import LOOP_COLUMNS, write_csv
from gtslam.se2 import between, transform_points

__all__ = [
    "FALSE_LOOP_ERROR",
    "LABEL_COLUMNS",
    "authors_confusion",
    "confusion_matrix",
    "false_loops",
    "kept_and_removed_errors",
    "label_loops",
    "session_matrix",
    "write_labelled_loops",
]

#: Columns :func:`label_loops` adds to a run's ``loops.csv``.
LABEL_COLUMNS = ("true_overlap_m2", "true_loop", "err_m", "err_deg")
#: A loop estimate further than this from the truth is false (position [m], heading [deg]).
FALSE_LOOP_ERROR = (0.05, 2.0)

Poses = Mapping[int, NDArray[np.float64]]


def label_loops(loops: Columns, truth: Poses, camera: Camera) -> Columns:
    """``loops`` plus :data:`LABEL_COLUMNS`: the ground-truth overlap [m²] of the two frames'
    exact floor outlines (:meth:`Camera.outline`, the four corners of a rectified image),
    whether it is positive, and the estimate's position [m] and heading [deg] error (NaN for
    candidates rejected before estimation)."""
    outline = camera.outline("exact")
    overlap_of = overlap_area if camera.distortion is None else simple_overlap_area
    count = len(loops["session"])
    overlap = np.zeros(count)
    err_m = np.full(count, math.nan)
    err_deg = np.full(count, math.nan)
    for row in range(count):
        current = truth[int(loops["session"][row])][int(loops["frame"][row])]
        candidate = truth[int(loops["cand_session"][row])][int(loops["cand_frame"][row])]
        overlap[row] = overlap_of(
            transform_points(current, outline), transform_points(candidate, outline)
        )
        estimate = np.array([loops[k][row] for k in ("x", "y", "theta")])
        if np.isfinite(estimate).all():
            true = between(current, candidate)
            err_m[row] = math.hypot(*(estimate[:2] - true[:2]))
            delta = estimate[2] - true[2]
            err_deg[row] = abs(math.degrees(math.atan2(math.sin(delta), math.cos(delta))))
    return {
        **loops,
        "true_overlap_m2": overlap,
        "true_loop": (overlap > 0).astype(np.int64),
        "err_m": err_m,
        "err_deg": err_deg,
    }


def false_loops(labelled: Columns) -> NDArray[np.bool_]:
    """Which labelled candidates would be false loop closures: footprints that never
    overlapped, or an estimate more than :data:`FALSE_LOOP_ERROR` off (candidates without an
    estimate are judged by overlap alone)."""
    max_m, max_deg = FALSE_LOOP_ERROR
    with np.errstate(invalid="ignore"):
        off = (labelled["err_m"] > max_m) | (labelled["err_deg"] > max_deg)
    return np.asarray((labelled["true_loop"] == 0) | off)


def write_labelled_loops(path: Path, labelled: Columns) -> None:
    """Write the labelled candidates: the run's ``loops.csv`` columns, then the labels."""
    columns = (*LOOP_COLUMNS, *LABEL_COLUMNS)

    def cell(value: object) -> object:
        if isinstance(value, float | np.floating):
            return "" if math.isnan(value) else repr(float(value))
        return value.item() if isinstance(value, np.generic) else value

    rows = zip(*(labelled[c] for c in columns), strict=True)
    write_csv(path, columns, ([cell(v) for v in row] for row in rows))


def confusion_matrix(truth: NDArray[np.bool_], accepted: NDArray[np.bool_]) -> NDArray[np.int64]:
    """2x2 counts: rows truth (no loop, loop), columns decision (rejected, accepted)."""
    truth = np.asarray(truth, dtype=bool)
    accepted = np.asarray(accepted, dtype=bool)
    if truth.shape != accepted.shape:
        raise ValueError(f"truth {truth.shape} and decisions {accepted.shape} differ in shape")
    matrix = np.zeros((2, 2), dtype=np.int64)
    np.add.at(matrix, (truth.astype(np.int64), accepted.astype(np.int64)), 1)
    return matrix


def _estimated(labelled: Columns) -> NDArray[np.bool_]:
    """Candidates that passed window, score, matches and estimation (a covariance exists)."""
    return np.asarray(np.isfinite(labelled["log10_lambda_max"]))


def authors_confusion(labelled: Columns, max_log10_lambda: float) -> dict[str, NDArray[np.int64]]:
    """The authors' pair of matrices from one KLD run: every estimated candidate classified by
    the covariance gate on the scaled Σ (``"kld"``) and on the unscaled Σ = Σ_scaled /
    cov_scale (``"original"``)."""
    rows = _estimated(labelled)
    truth = labelled["true_loop"][rows].astype(bool)
    scaled = labelled["log10_lambda_max"][rows]
    unscaled = scaled - np.log10(labelled["cov_scale"][rows])
    return {
        "original": confusion_matrix(truth, covariance_gate(unscaled, max_log10_lambda)),
        "kld": confusion_matrix(truth, covariance_gate(scaled, max_log10_lambda)),
    }


def kept_and_removed_errors(
    labelled: Columns, max_log10_lambda: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position errors [m] of the true loops the unscaled gate accepts, split into those the
    KLD-scaled gate keeps and those it removes (the authors' box plot)."""
    rows = _estimated(labelled) & labelled["true_loop"].astype(bool)
    scaled = labelled["log10_lambda_max"]
    original_ok = rows & covariance_gate(scaled - np.log10(labelled["cov_scale"]), max_log10_lambda)
    kept = original_ok & covariance_gate(scaled, max_log10_lambda)
    errors = labelled["err_m"]
    return errors[kept], errors[original_ok & ~kept]


def session_matrix(labelled: Columns, sessions: Sequence[int]) -> NDArray[np.int64]:
    """Accepted loops counted by (current session, candidate session), in ``sessions`` order."""
    position = {session: i for i, session in enumerate(sessions)}
    matrix = np.zeros((len(sessions), len(sessions)), dtype=np.int64)
    accepted = labelled["accepted"].astype(bool)
    for current, candidate in zip(
        labelled["session"][accepted], labelled["cand_session"][accepted], strict=True
    ):
        matrix[position[int(current)], position[int(candidate)]] += 1
    return matrix


__getattr__ = alias_getattr(
    "gtslam.evaluation.loops",
    {
        "relative_pose": ("gtslam.se2.between", lambda: between),
        "world_footprint": (
            "gtslam.se2.transform_points (arguments swapped)",
            lambda: lambda footprint, pose: transform_points(pose, footprint),
        ),
    },
)
