"""Pictures of a long run (PNG, Matplotlib's object API): frame time and stages against frame
index, resident memory, the profile comparison and accuracy per session."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gtslam.evaluation.plots import DPI

__all__ = ["comparison_figure", "long_run_figure"]


def _new(rows: int, columns: int, width_in: float, height_in: float) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    return figure, figure.subplots(rows, columns, squeeze=False).ravel().tolist()


def _centres(rows: Sequence[Mapping[str, float]]) -> np.ndarray:
    return np.array([(r["first_frame"] + r["last_frame"]) / 2 for r in rows])


def long_run_figure(
    frames: np.ndarray,
    total_ms: np.ndarray,
    rows: Sequence[Mapping[str, float]],
    session_rmse_mm: Mapping[int, float],
    title: str,
    path: Path,
) -> None:
    """Four panels: every frame's time with the window median, p95 and bare ORB median; the
    main thread's stages' window medians stacked, with the worker's features beside them;
    resident memory; and each session's position RMSE."""
    figure, (times, stages, memory, accuracy) = _new(2, 2, 13, 8.5)
    centres = _centres(rows)
    times.plot(frames, total_ms, ",", color="0.6", label="each frame")
    for key, style, name in (
        ("median_ms", "-", "window median"),
        ("p95_ms", "--", "window p95"),
        ("orb_median_ms", ":", "bare ORB (median)"),
    ):
        times.plot(centres, [r[key] for r in rows], style, linewidth=2, label=name)
    times.set_ylim(0, 3 * max(r["p95_ms"] for r in rows))
    times.set(xlabel="frame index", ylabel="time per frame [ms]", title="Frame time")
    # The features run on the worker thread beside the other stages, so they are a line of
    # their own next to the main thread's stages stacked.
    names = ("match", "place", "estimate", "backend")
    stages.stackplot(
        centres, [[r[f"{n}_median_ms"] for r in rows] for n in names], labels=names, alpha=0.8
    )
    stages.plot(centres, [r["features_median_ms"] for r in rows], "k-", label="features (worker)")
    stages.set(
        xlabel="frame index",
        ylabel="median time [ms]",
        title="Stages (window medians): main thread stacked, features beside",
    )
    memory.plot(centres, [r["rss_mb"] for r in rows], ".-")
    memory.set(xlabel="frame index", ylabel="resident memory [MB]", title="Process memory")
    from matplotlib.ticker import MaxNLocator

    sessions = sorted(session_rmse_mm)
    accuracy.bar(sessions, [session_rmse_mm[s] for s in sessions])
    accuracy.xaxis.set_major_locator(MaxNLocator(integer=True))
    accuracy.set(
        xlabel="session", ylabel="position RMSE [mm]", title="Accuracy (end-of-session estimates)"
    )
    for axes in (times, stages, memory, accuracy):
        axes.grid(True, alpha=0.3)
    times.legend(loc="upper left", fontsize="small")
    stages.legend(loc="upper left", fontsize="small")
    figure.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)


def comparison_figure(
    curves: Mapping[str, np.ndarray], orb_ms: np.ndarray, title: str, path: Path
) -> None:
    """Time per frame outside ORB (frame time minus the bare ORB time on that frame; rolling
    median over 25 frames) against frames in the map, one line per profile, log scale."""
    figure, (axes,) = _new(1, 1, 8, 5)
    for name, total_ms in curves.items():
        outside = np.asarray(total_ms) - orb_ms
        smooth = [np.median(outside[max(0, k - 24) : k + 1]) for k in range(len(outside))]
        axes.plot(np.arange(1, len(outside) + 1), smooth, label=name)
    axes.set_yscale("log")
    axes.set(xlabel="frames in the map", ylabel="time outside ORB per frame [ms]", title=title)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(loc="upper left")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
