"""Write a long-run benchmark's outputs: ``bench.json``, ``bench.md``, per-frame and window
CSVs, and the figures."""

from __future__ import annotations

import json
import math
from dataclasses import astuple, fields
from pathlib import Path
from typing import Any

import numpy as np

from gtslam.longrun.figures import comparison_figure, long_run_figure
from gtslam.longrun.measure import ComparisonRun, FrameSample, LongRun
from gtslam.runner import write_csv

__all__ = ["write_outputs"]

_SAMPLE_COLUMNS = tuple(f.name for f in fields(FrameSample))


def _samples_csv(path: Path, samples: list[FrameSample]) -> None:
    write_csv(path, _SAMPLE_COLUMNS, (astuple(s) for s in samples))


def _format(value: float) -> str:
    return "—" if not math.isfinite(value) else f"{value:.3g}"


def markdown(document: dict[str, Any]) -> str:
    """The targets as a Markdown table, then the headline numbers."""
    lines = ["| target | measured | bound | met |", "|---|---|---|---|"]
    for target in document["targets"].values():
        sign = "≤" if target["kind"] == "max" else "≥"
        lines.append(
            f"| {target['what']} | {_format(target['value'])} | {sign} {target['bound']:g} | "
            f"{'yes' if target['met'] else '**no**'} |"
        )
    if "long_run" in document:
        run = document["long_run"]
        frame = run["frame_ms"]
        lines += [
            "",
            f"Long run: {run['scenario']['frames']} frames in {run['scenario']['sessions']} "
            f"sessions ({run['method']}, {run['profile']} profile"
            f"{', map file' if run['map_path'] else ''}): frame time median "
            f"{frame['median']:.1f} ms, p95 {frame['p95']:.1f} ms, max {frame['max']:.0f} ms; "
            f"bare ORB {run['orb_median_ms']:.1f} ms; work (CPU time of all threads) per frame "
            f"{run['work_median_ms']:.1f} ms against the bare ORB's {run['orb_work_median_ms']:.1f}"
            f" ms; matching {run['stage_median_ms']['match']:.1f} ms "
            f"({run['guided']} guided matches, {run['guided_fallbacks']} matched exhaustively "
            f"again); peak memory {run['peak_rss_mb']:.0f} MB; "
            f"position RMSE {1e3 * run['position_rmse_m']:.2f} mm "
            f"({run['loops_accepted']} loop closures).",
        ]
    if "comparison" in document:
        lines += [
            "",
            "| profile | frame ms | work ms | outside ORB ms | last 10 % ms | RMSE mm |",
            "|---|---|---|---|---|---|",
        ]
        for name, p in document["comparison"]["profiles"].items():
            lines.append(
                f"| {name} | {p['median_ms']:.1f} | {p['work_ms']:.1f} | {p['overhead_ms']:.1f} "
                f"| {p['overhead_last_10pct_ms']:.1f} | {1e3 * p['position_rmse_m']:.2f} |"
            )
    return "\n".join(lines) + "\n"


def write_outputs(
    out: Path, document: dict[str, Any], long: LongRun | None, comparison: ComparisonRun | None
) -> None:
    """Write everything into directory ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    (out / "bench.md").write_text(markdown(document), encoding="utf-8")
    if long is not None:
        samples = long.run.samples
        _samples_csv(out / "frames.csv", samples)
        rows = document["long_run"]["windows"]
        write_csv(out / "windows.csv", tuple(rows[0]), (tuple(r.values()) for r in rows))
        rmse = {int(k): 1e3 * v for k, v in document["long_run"]["session_rmse_m"].items()}
        long_run_figure(
            np.array([s.frame for s in samples]),
            np.array([s.total_s * 1e3 for s in samples]),
            rows,
            rmse,
            f"gtslam bench: {len(samples)} frames, {long.run.config.method} "
            f"({long.run.config.profile} profile)",
            out / "long_run.png",
        )
    if comparison is not None:
        for run in comparison.runs:
            _samples_csv(out / f"compare_{run.name}.csv", run.samples)
        orb_ms = np.array([s.orb_s * 1e3 for s in comparison.runs[0].samples])
        comparison_figure(
            {r.name: np.array([s.total_s * 1e3 for s in r.samples]) for r in comparison.runs},
            orb_ms,
            f"Per-frame work outside ORB, {comparison.scenario.frames} frames",
            out / "compare.png",
        )
