"""Odometry steps against the ground truth (docs/method.md §10): how many accepted steps are
wrong and how many of the true steps were accepted, from a run's ``frames.csv``; the frames
joined by wheel odometry alone (docs/method.md §13) are counted apart.

A step is *wrong* when the accepted pose of a frame in the frame it starts from is more than
:data:`WRONG_M` or :data:`WRONG_DEG` from the true one; a *true step* is a pair of successive
frames of a session, and it counts as accepted when the later frame's accepted step starts
from the earlier and is right.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.evaluation.rundata import RunData
from gtslam.se2 import between

__all__ = ["WRONG_DEG", "WRONG_M", "odometry_steps", "step_rows"]

#: A step farther than this from the true one is wrong (the issue's definition).
WRONG_M, WRONG_DEG = 0.01, 1.0


def odometry_steps(run: RunData, truth: Mapping[int, NDArray[np.float64]]) -> dict[str, Any]:
    """``steps`` (successive pairs), ``accepted`` (visual steps with a pose, from any earlier
    frame), ``wrong`` (of those), ``true_accepted`` (successive pairs accepted and right) and
    its fraction of ``steps``; ``wheel`` (frames joined by their wheel odometry alone) and
    ``wheel_wrong`` (of those, farther than a wrong visual step from the truth)."""
    frames = run.frames
    steps = accepted = wrong = right_successive = wheel = wheel_wrong = 0
    for row in range(len(frames["frame"])):
        session, index = int(frames["session"][row]), int(frames["frame"][row])
        source = int(frames["step_from"][row])
        steps += index > 0
        if source < 0 or not math.isfinite(float(frames["step_x"][row])):
            continue
        poses = truth[session]
        true = between(poses[source], poses[index])
        estimate = np.array([frames[k][row] for k in ("step_x", "step_y", "step_theta")])
        error = between(true, estimate)
        off = math.hypot(error[0], error[1]) > WRONG_M or abs(math.degrees(error[2])) > WRONG_DEG
        if str(frames["odometry"][row]) == "wheel":
            wheel += 1
            wheel_wrong += off
            continue
        accepted += 1
        wrong += off
        right_successive += (not off) and source == index - 1
    return {
        "steps": steps,
        "accepted": accepted,
        "wrong": wrong,
        "true_accepted": right_successive,
        "true_accepted_fraction": right_successive / steps if steps else math.nan,
        "wheel": wheel,
        "wheel_wrong": wheel_wrong,
    }


def step_rows(names: Mapping[str, str], counts: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The Markdown table of :func:`odometry_steps` per run (``names``: run to label)."""
    lines = [
        "| Method | successive steps | accepted steps | wrong accepted | true steps accepted |",
        "|---|---|---|---|---|",
    ]
    for run, label in names.items():
        c = counts[run]
        lines.append(
            f"| {label} | {c['steps']} | {c['accepted']} | {c['wrong']} | "
            f"{c['true_accepted']} ({100 * c['true_accepted_fraction']:.1f} %) |"
        )
    return lines
