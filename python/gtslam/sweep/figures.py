"""A sweep's figures: accuracy and false loop closures against each swept parameter, one line
per method (and per value of the other swept parameters, while they make few lines), with the
spread over the seeds (and over whatever else is swept)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gtslam.evaluation.names import label
from gtslam.evaluation.plots import new_figure, save_figure

__all__ = ["MAX_LINES", "sweep_figures"]

#: What each figure's panels show: column, axis label, scale to the axis' unit.
PANELS = (
    ("position_rmse_m", "position RMSE [mm]", 1000.0),
    ("loops_false", "false loop closures", 1.0),
)
#: The most lines a panel gets by splitting on other swept parameters.
MAX_LINES = 6


def sweep_figures(rows: Sequence[dict[str, Any]], swept: Sequence[str], out: Path) -> list[Path]:
    """Draw ``out/<parameter>.png`` for each of ``swept`` but ``method`` (``method.png`` when
    only the method is swept) from the finished ``rows``; returns the files written."""
    done = [row for row in rows if row.get("status") == "ok"]
    parameters = [p for p in swept if p != "method"] or ["method"]
    if not done:
        return []
    figures = []
    for parameter in parameters:
        split = _split(done, swept, parameter)
        folded = ["seeds" if p == "seed" else p for p in swept if p not in (parameter, *split)]
        path = out / f"{parameter}.png"
        figures.append(_parameter_figure(done, parameter, split, folded, path))
    return figures


def _split(rows: Sequence[dict[str, Any]], swept: Sequence[str], parameter: str) -> list[str]:
    """The columns whose values make separate lines against ``parameter``: the method, then
    each other swept parameter but the seed while the lines stay at most :data:`MAX_LINES`."""
    columns = ["method"] if parameter != "method" else []
    for other in swept:
        if other in (parameter, "seed", *columns):
            continue
        if len(_series(rows, [*columns, other])) <= MAX_LINES:
            columns.append(other)
    return columns


def _series(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> list[tuple[Any, ...]]:
    return list(dict.fromkeys(tuple(_key(row[c]) for c in columns) for row in rows))


def _name(columns: Sequence[str], values: tuple[Any, ...]) -> str:
    parts = [
        label(v) if c == "method" else f"{c} = {v}" for c, v in zip(columns, values, strict=True)
    ]
    return ", ".join(parts) or "all runs"


def _parameter_figure(
    rows: Sequence[dict[str, Any]],
    parameter: str,
    split: Sequence[str],
    folded: Sequence[str],
    path: Path,
) -> Path:
    from matplotlib.ticker import MaxNLocator

    values = sorted({_key(row[parameter]) for row in rows}, key=_order)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    positions = [float(v) for v in values] if numeric else list(range(len(values)))
    lines = _series(rows, split)
    figure, axes = new_figure(len(PANELS), height_in=4.5)
    spread = 0
    for (offset, line), (axis, (column, _, scale)) in itertools.product(
        enumerate(lines), zip(axes, PANELS, strict=True)
    ):
        shift = 0.0 if numeric else (offset - (len(lines) - 1) / 2) * 0.08
        medians, lows, highs, xs = [], [], [], []
        for value, x in zip(values, positions, strict=True):
            chosen = [
                scale * row[column]
                for row in rows
                if tuple(_key(row[c]) for c in split) == line
                and _key(row[parameter]) == value
                and row.get(column) is not None
            ]
            if chosen:
                spread = max(spread, len(chosen))
                medians.append(float(np.median(chosen)))
                lows.append(min(chosen))
                highs.append(max(chosen))
                xs.append(x + shift)
        middle = np.array(medians)
        errors = [middle - np.array(lows), np.array(highs) - middle]
        axis.errorbar(xs, middle, yerr=errors, marker="o", capsize=3, label=_name(split, line))
    for axis, (_, name, _) in zip(axes, PANELS, strict=True):
        axis.set_xlabel(parameter)
        axis.set_ylabel(name)
        axis.grid(True, alpha=0.3)
        if not numeric:
            axis.set_xticks(positions, [str(v) for v in values], rotation=20)
    low, high = axes[0].dataLim.intervaly
    if low > 0 and high > 10 * low:  # errors that span decades
        axes[0].set_yscale("log")
    axes[1].yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1].set_ylim(bottom=0)
    axes[0].legend(fontsize="small")
    how = f"median; bars: min-max over {', '.join(folded)}" if spread > 1 else "one run per point"
    figure.suptitle(
        f"Accuracy and false loop closures against {parameter}\n({how})", fontsize="medium"
    )
    save_figure(figure, path)
    return path


def _key(value: Any) -> Any:
    """A table value as a comparable key (``None`` as text)."""
    return "none" if value is None else value


def _order(value: Any) -> tuple[int, float, str]:
    """Numbers in order, then text."""
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return (0, float(value), "")
    return (1, 0.0, str(value))
