"""The long-run benchmark's numbers: windows of frame index, and the targets of issues 7 and 24.

Every target is a ratio of two quantities measured in the same run, so machine load that slows
the whole run cancels out (mostly: a load spike inside one window does not).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.longrun.measure import STAGES, ComparisonRun, FrameSample, LongRun, Poses, ProfileRun
from gtslam.longrun.scenario import LongRunScenario
from gtslam.metrics import position_rmse_m

__all__ = ["TARGETS", "overhead_s", "session_rmse_m", "summarise", "windows"]

#: Each target: (what is compared, the bound, whether the measured ratio must be at most or at
#: least the bound).
TARGETS: dict[str, tuple[str, float, str]] = {
    "flat_cost": (
        "median frame time over the last 10 % of frames / over frames 5-10 %",
        1.3,
        "max",
    ),
    "orb_floor": ("median frame time / median bare ORB time on the same frames", 1.5, "max"),
    "orb_work": (
        "median frame work (CPU time of all threads) / median bare ORB work on the same frames",
        1.3,
        "max",
    ),
    "orb_wall": ("median frame time / median bare ORB time, issue 24's bound", 1.1, "max"),
    "match_share": ("median matching time / median bare ORB time", 0.08, "max"),
    "memory_per_frame_kb": (
        "resident memory growth per frame [KB] after the first 10 %",
        100,
        "max",
    ),
    "accuracy_growth": (
        "position RMSE of the last quarter of sessions / the first quarter",
        1.5,
        "max",
    ),
    "paper_overhead": (
        "time outside ORB per frame: paper profile (batch) / default profile",
        10.0,
        "min",
    ),
    "paper_accuracy": ("position RMSE: default profile / paper profile", 1.0, "max"),
}


def _column(samples: Sequence[FrameSample], name: str) -> NDArray[np.float64]:
    return np.array([getattr(s, name) for s in samples], dtype=np.float64)


def _median_ms(values: NDArray[np.float64]) -> float:
    finite = values[np.isfinite(values)]
    return float(np.median(finite) * 1e3) if finite.size else float("nan")


def windows(samples: Sequence[FrameSample], size: int) -> list[dict[str, float]]:
    """Per window of ``size`` frames: frame range, median / p95 / max frame time [ms], the
    median of each stage, of the bare ORB time and of the frame's and the bare ORB's work [ms],
    and resident memory at its end [MB]."""
    rows = []
    for start in range(0, len(samples), size):
        chunk = samples[start : start + size]
        total = _column(chunk, "total_s") * 1e3
        row = {
            "first_frame": float(chunk[0].frame),
            "last_frame": float(chunk[-1].frame),
            "median_ms": float(np.median(total)),
            "p95_ms": float(np.percentile(total, 95)),
            "max_ms": float(total.max()),
            "orb_median_ms": _median_ms(_column(chunk, "orb_s")),
            "work_median_ms": _median_ms(_column(chunk, "work_s")),
            "orb_work_median_ms": _median_ms(_column(chunk, "orb_work_s")),
            "rss_mb": chunk[-1].rss_bytes / 2**20,
        }
        for stage in STAGES:
            row[f"{stage[:-2]}_median_ms"] = _median_ms(_column(chunk, stage))
        rows.append(row)
    return rows


def overhead_s(samples: Sequence[FrameSample]) -> float:
    """Median frame time minus median bare ORB time [s]: the work outside ORB extraction."""
    return float(np.median(_column(samples, "total_s")) - np.nanmedian(_column(samples, "orb_s")))


def session_rmse_m(snapshots: Poses, truth: Poses) -> dict[int, float]:
    """Each session's position RMSE [m] from its end-of-session estimates."""
    return {s: position_rmse_m({s: snapshots[s]}, {s: truth[s]}) for s in sorted(truth)}


def _target(name: str, value: float) -> dict[str, Any]:
    what, bound, kind = TARGETS[name]
    met = value <= bound if kind == "max" else value >= bound
    return {"what": what, "value": value, "bound": bound, "kind": kind, "met": bool(met)}


def _long_targets(long: LongRun) -> dict[str, Any]:
    samples = long.run.samples
    n = len(samples)
    total = _column(samples, "total_s")
    early = total[n // 20 : max(n // 10, n // 20 + 1)]
    late = total[n - max(n // 10, 1) :]
    frames = _column(samples, "frame")[n // 10 :]
    rss = _column(samples, "rss_bytes")[n // 10 :]
    slope = float(np.polyfit(frames, rss, 1)[0]) if frames.size > 1 else float("nan")
    sessions = sorted(long.truth)
    quarter = max(len(sessions) // 4, 1)
    first, last = sessions[:quarter], sessions[-quarter:]
    orb = float(np.nanmedian(_column(samples, "orb_s")))
    wall = float(np.median(total) / orb)

    def pooled(keys: list[int]) -> float:
        return position_rmse_m(
            {k: long.run.snapshots[k] for k in keys}, {k: long.truth[k] for k in keys}
        )

    return {
        "flat_cost": _target("flat_cost", float(np.median(late) / np.median(early))),
        "orb_floor": _target("orb_floor", wall),
        "orb_work": _target("orb_work", _work_ratio(samples)),
        "orb_wall": _target("orb_wall", wall),  # the same ratio, issue 24's tighter bound
        "match_share": _target("match_share", float(np.median(_column(samples, "match_s")) / orb)),
        "memory_per_frame_kb": _target("memory_per_frame_kb", slope / 1e3),
        "accuracy_growth": _target("accuracy_growth", _ratio(pooled(last), pooled(first))),
    }


def _work_ratio(samples: Sequence[FrameSample]) -> float:
    """Median frame work / median bare ORB work."""
    work = _column(samples, "work_s")
    orb = _column(samples, "orb_work_s")
    if not (np.isfinite(work).any() and np.isfinite(orb).any()):
        return float("nan")
    return float(np.nanmedian(work) / np.nanmedian(orb))


def _matching(samples: Sequence[FrameSample]) -> dict[str, Any]:
    """Each stage's median [ms] and the guided matches and their fallbacks in total."""
    return {
        "stage_median_ms": {s[:-2]: _median_ms(_column(samples, s)) for s in STAGES},
        "guided": int(_column(samples, "guided").sum()),
        "guided_fallbacks": int(_column(samples, "guided_fallbacks").sum()),
    }


def _ratio(value: float, base: float) -> float:
    """``value / base``; NaN when ``base`` is 0 or NaN (no located frame, or only exact
    priors, in the base sessions)."""
    return value / base if base > 0 else float("nan")


def _profile_summary(run: ProfileRun, truth: Poses) -> dict[str, Any]:
    samples = run.samples
    tail = samples[len(samples) - max(len(samples) // 10, 1) :]
    return {
        "median_ms": _median_ms(_column(samples, "total_s")),
        "work_ms": _median_ms(_column(samples, "work_s")),
        "overhead_ms": overhead_s(samples) * 1e3,
        "overhead_last_10pct_ms": overhead_s(tail) * 1e3,
        **_matching(samples),
        "position_rmse_m": position_rmse_m(run.snapshots, truth),
        "final_position_rmse_m": position_rmse_m(run.final, truth),
        "loops_accepted": run.loops_accepted,
    }


def summarise(
    long: LongRun | None, comparison: ComparisonRun | None, window: int = 500
) -> dict[str, Any]:
    """The ``bench.json`` document: the runs' setup, windows and targets (met or not).

    ``comparison`` must hold the runs named ``default`` and ``paper``."""
    document: dict[str, Any] = {"targets": {}}
    if long is not None:
        run, samples = long.run, long.run.samples
        total = _column(samples, "total_s") * 1e3
        document["long_run"] = {
            "scenario": _scenario(long.scenario),
            "method": run.config.method,
            "profile": run.config.profile,
            "map_path": long.map_path,
            "frame_ms": {
                "median": float(np.median(total)),
                "p95": float(np.percentile(total, 95)),
                "max": float(total.max()),
            },
            "orb_median_ms": _median_ms(_column(samples, "orb_s")),
            "work_median_ms": _median_ms(_column(samples, "work_s")),
            "orb_work_median_ms": _median_ms(_column(samples, "orb_work_s")),
            **_matching(samples),
            "peak_rss_mb": long.peak_rss_bytes / 2**20,
            "position_rmse_m": position_rmse_m(run.snapshots, long.truth),
            "final_position_rmse_m": position_rmse_m(run.final, long.truth),
            "session_rmse_m": {
                str(k): v for k, v in session_rmse_m(run.snapshots, long.truth).items()
            },
            "loops_accepted": run.loops_accepted,
            "windows": windows(samples, window),
        }
        document["targets"].update(_long_targets(long))
    if comparison is not None:
        runs = {run.name: run for run in comparison.runs}
        profiles = {name: _profile_summary(run, comparison.truth) for name, run in runs.items()}
        document["comparison"] = {
            "scenario": _scenario(comparison.scenario),
            "orb_median_ms": _median_ms(_column(runs["default"].samples, "orb_s")),
            "orb_work_median_ms": _median_ms(_column(runs["default"].samples, "orb_work_s")),
            "profiles": profiles,
        }
        default, paper = profiles["default"], profiles["paper"]
        document["targets"]["paper_overhead"] = _target(
            "paper_overhead", paper["overhead_ms"] / default["overhead_ms"]
        )
        document["targets"]["paper_accuracy"] = _target(
            "paper_accuracy", default["position_rmse_m"] / paper["position_rmse_m"]
        )
    return document


def _scenario(scenario: LongRunScenario) -> dict[str, Any]:
    return asdict(scenario)
