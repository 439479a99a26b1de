"""Accuracy of the runs (docs/method.md §7.1): ``metrics.json`` and the Table I-shaped table.

Each session is scored with its end-of-session estimates (the paper's metric), pooled over the
located frames of all sessions with no alignment (:mod:`gtslam.metrics`), except for runs
with no ground-truth prior (``--priors none``): those after one SE(2) alignment of the whole
map (:func:`gtslam.metrics.aligned`), as the table's Priors column says. The share of frames
located, per-session RMSE and the RMSE of the final graph (after the last session,
docs/method.md §8.1 item 3) are extra columns.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.evaluation.names import label
from gtslam.evaluation.rundata import RunData
from gtslam.evaluation.steps import odometry_steps
from gtslam.metrics import aligned, located_fraction, orientation_rmse_deg, position_rmse_m

__all__ = ["ORIENTATION_DIGITS", "POSITION_DIGITS", "markdown_table", "metrics", "rmse"]

#: Decimals of the Markdown table: position [m] and orientation [deg].
POSITION_DIGITS = 4
ORIENTATION_DIGITS = 3

Poses = Mapping[int, NDArray[np.float64]]


def rmse(estimates: Poses, truth: Poses) -> dict[str, float]:
    """Pooled position RMSE [m] and orientation RMSE [deg] of the located frames of
    ``estimates`` against ``truth``, and the fraction located (``located``).

    Raises
    ------
    ValueError
        A session of ``truth`` has no estimates or a different number of them.
    """
    return {
        "position_rmse_m": position_rmse_m(estimates, truth),
        "orientation_rmse_deg": orientation_rmse_deg(estimates, truth),
        "located": located_fraction(estimates, truth),
    }


def metrics(runs: Sequence[RunData], truth: Poses) -> dict[str, Any]:
    """The ``metrics.json`` document: each run's prior mode, pooled snapshot RMSE, the share of
    frames on the final map, per-session snapshot RMSE (keyed by the session number as text),
    final-graph RMSE and the odometry steps against the truth (:func:`odometry_steps`)."""
    document: dict[str, Any] = {
        "priors": {},
        "position_rmse_m": {},
        "orientation_rmse_deg": {},
        "located": {},
        "per_session": {},
        "final_graph": {},
        "odometry_steps": {},
    }
    for run in runs:
        priors = run.config.session.priors
        document["priors"][run.name] = priors
        snapshots, final_poses = run.snapshots, run.final
        if priors == "none":  # no ground truth: scored in the frame that fits best
            snapshots, final_poses = aligned(snapshots, truth), aligned(final_poses, truth)
        pooled = rmse(snapshots, truth)
        document["position_rmse_m"][run.name] = pooled["position_rmse_m"]
        document["orientation_rmse_deg"][run.name] = pooled["orientation_rmse_deg"]
        document["per_session"][run.name] = {
            str(s): rmse({s: snapshots.get(s, np.empty((0, 3)))}, {s: truth[s]})
            for s in sorted(truth)
        }
        final = rmse(final_poses, truth)
        document["final_graph"][run.name] = final
        document["located"][run.name] = final["located"]
        document["odometry_steps"][run.name] = odometry_steps(run, truth)
    return document


def _pair(scores: Mapping[str, float]) -> str:
    position = scores["position_rmse_m"]
    orientation = scores["orientation_rmse_deg"]
    return f"{position:.{POSITION_DIGITS}f} / {orientation:.{ORIENTATION_DIGITS}f}"


def _priors_cell(mode: str) -> str:
    return "none (aligned: one SE(2))" if mode == "none" else mode


def markdown_table(document: Mapping[str, Any]) -> str:
    """The accuracy table: one row per run, the paper's two columns, the share of frames on
    the final map, the prior mode (``none`` scored after one SE(2) alignment), then
    per-session and final-graph ``position / orientation`` pairs."""
    names = list(document["position_rmse_m"])
    sessions = list(next(iter(document["per_session"].values()), {}))
    header = ["Method", "Position RMSE [m]", "Orientation RMSE [deg]", "Located [%]", "Priors"]
    header += [f"Session {s} [m / deg]" for s in sessions] + ["Final graph [m / deg]"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    for name in names:
        cells = [
            label(name, table=True),
            f"{document['position_rmse_m'][name]:.{POSITION_DIGITS}f}",
            f"{document['orientation_rmse_deg'][name]:.{ORIENTATION_DIGITS}f}",
            f"{100 * document['located'][name]:.1f}",
            _priors_cell(document.get("priors", {}).get(name, "every")),
        ]
        cells += [_pair(document["per_session"][name][s]) for s in sessions]
        cells.append(_pair(document["final_graph"][name]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
