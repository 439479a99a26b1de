"""Per-run analysis written into the report: trajectory maps, labelled loops with their
confusion matrices and session matrix, and (for KLD runs) the authors' loop insights and the
wear maps."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.evaluation import paths, plots
from gtslam.evaluation.loops import (
    authors_confusion,
    confusion_matrix,
    kept_and_removed_errors,
    label_loops,
    session_matrix,
    write_labelled_loops,
)
from gtslam.evaluation.names import label
from gtslam.evaluation.rundata import RunData
from gtslam.evaluation.wear import image_centres, wear_grid
from gtslam.methods import METHODS

__all__ = ["analyse_loops", "analyse_wear", "draw_maps"]

Poses = Mapping[int, NDArray[np.float64]]


def draw_maps(run: RunData, truth: Poses, out: Path) -> None:
    """The run's end-of-session estimates against the ground truth, a panel per session."""
    plots.trajectory_maps(label(run.name), run.snapshots, truth, out / paths.maps_png(run.name))


def _matrix(matrix: NDArray[np.int64]) -> list[list[int]]:
    return [[int(v) for v in row] for row in matrix]


def analyse_loops(run: RunData, truth: Poses, camera: Camera, out: Path) -> dict[str, Any]:
    """Label the run's candidates (rewriting ``<name>/loops.csv`` with the label columns), draw
    its session matrix and, for KLD methods, the authors' confusion pair and box plot.

    Returns the run's entry of ``loops.json``: counts (with the accepted loops that are false,
    docs/method.md §10.3, and how many of those weigh under 0.1 in the final graph), the
    confusion matrix of its own decisions (rows truth no loop / loop, columns rejected /
    accepted), the accepted true loops' median error, and for KLD methods the authors'
    ``original`` / ``kld`` matrices."""
    labelled = label_loops(run.loops, truth, camera)
    write_labelled_loops(out / run.name / "loops.csv", labelled)
    accepted = labelled["accepted"].astype(bool)
    true_loop = labelled["true_loop"].astype(bool)
    sessions = sorted(truth)
    matrix = session_matrix(labelled, sessions)
    good = labelled["err_m"][accepted & true_loop]
    # False as docs/method.md §10.3 counts them: footprints apart, or off by > 1 cm or 1°.
    false = accepted & (~true_loop | (labelled["err_m"] > 0.01) | (labelled["err_deg"] > 1.0))
    weights = labelled["weight"][false] if "weight" in labelled else np.full(false.sum(), np.nan)
    summary: dict[str, Any] = {
        "candidates": len(accepted),
        "accepted": int(accepted.sum()),
        "true_loops": int(true_loop.sum()),
        "false_accepted": int(false.sum()),
        "false_accepted_weight_under_0.1": int((weights < 0.1).sum()),
        "confusion": _matrix(confusion_matrix(true_loop, accepted)),
        "sessions": sessions,
        "session_matrix": _matrix(matrix),
        "accepted_true_median_err_m": float(np.median(good)) if good.size else None,
    }
    policy = METHODS[run.method]
    if not policy.closes_loops:
        return summary
    plots.session_matrix_figure(
        matrix,
        sessions,
        f"{label(run.name)}: accepted loops",
        out / paths.session_loops_png(run.name),
    )
    if policy.signal.scores_frames:
        gate = run.config.loop.max_log10_lambda
        pair = authors_confusion(labelled, gate)
        summary["authors"] = {key: _matrix(value) for key, value in pair.items()}
        plots.confusion_figure(
            {"unscaled covariance (Original)": pair["original"], "KLD-scaled": pair["kld"]},
            f"{label(run.name)} run: estimated candidates, gate log10 λmax ≤ {gate:g}",
            out / paths.kld_vs_original_png(run.name),
        )
        kept, removed = kept_and_removed_errors(labelled, gate)
        plots.error_boxplot(
            kept,
            removed,
            f"{label(run.name)} run: true loops the unscaled gate accepts",
            out / paths.position_error_png(run.name),
        )
    return summary


def analyse_wear(
    run: RunData, truth: Poses, camera: Camera, out: Path, cell_m: float
) -> dict[str, Any]:
    """The KLD heat map (image centres from the run's end-of-session estimates) and the floor
    wear map over the sessions after the first (``<name>/floor_wear.png`` and ``.csv``)."""
    sessions: Sequence[int] = sorted(truth)
    centres = {s: image_centres(run.snapshots[s], camera) for s in sessions}
    plots.kld_heatmaps(
        centres,
        run.kld,
        list(truth.values()),
        f"{label(run.name)}: KLD of each frame at its image centre",
        out / paths.kld_heatmap_png(run.name),
    )
    later = sessions[1:]
    grid = wear_grid({s: centres[s] for s in later}, {s: run.kld[s] for s in later}, cell_m)
    grid.write_csv(out / paths.floor_wear_csv(run.name))
    plots.wear_map(
        grid,
        f"Floor wear: mean KLD per {cell_m:g} m cell\n"
        f"(sessions {', '.join(map(str, later))} against session {sessions[0]})",
        out / paths.floor_wear_png(run.name),
    )
    visited = grid.frames > 0
    worst = np.unravel_index(np.nanargmax(grid.mean_kld), grid.mean_kld.shape)
    x, y = grid.edges()
    return {
        "cell_m": cell_m,
        "cells": int(visited.sum()),
        "worst_cell_m": [float(x[worst[1]]), float(y[worst[0]])],
        "worst_mean_kld": float(grid.mean_kld[worst]),
    }
