"""``report.md``: the accuracy table and every figure of a report directory, linked relatively."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from gtslam.dataset import Dataset
from gtslam.evaluation import paths
from gtslam.evaluation.names import label
from gtslam.evaluation.rundata import RunData
from gtslam.methods import METHODS

if TYPE_CHECKING:
    from gtslam.evaluation.options import EvaluationOptions

__all__ = ["write_report"]


def _figure(caption: str, path: str) -> str:
    return f"![{caption}]({path})\n"


def _loop_rows(runs: Sequence[RunData], loops: Mapping[str, Any]) -> list[str]:
    lines = [
        "| Method | candidates | accepted | true loops | TP | FP | FN | TN | "
        "median error of accepted true loops [mm] | false accepted (weight < 0.1 at the end) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        entry = loops[run.name]
        (tn, fp), (fn, tp) = entry["confusion"]
        error = entry["accepted_true_median_err_m"]
        shown = "n/a" if error is None else f"{1e3 * error:.2f}"
        lines.append(
            f"| {label(run.name)} | {entry['candidates']} | {entry['accepted']} | "
            f"{entry['true_loops']} | {tp} | {fp} | {fn} | {tn} | {shown} | "
            f"{entry['false_accepted']} ({entry['false_accepted_weight_under_0.1']}) |"
        )
    return lines


def _timing_rows(timing: Mapping[str, Mapping[str, NDArray[np.float64]]]) -> list[str]:
    lines = [
        "| Method | back end | mean [ms/frame] | last 10 % of frames [ms/frame] |",
        "|---|---|---|---|",
    ]
    for backend, curves in timing.items():
        for name, seconds in curves.items():
            tail = seconds[-max(1, len(seconds) // 10) :]
            lines.append(
                f"| {name} | {backend} | {1e3 * np.mean(seconds):.1f} | {1e3 * np.mean(tail):.1f} |"
            )
    return lines


def _mosaic_lines(mosaics: Mapping[str, Any]) -> list[str]:
    """The floor mosaics section (docs/method.md §16)."""
    name = mosaics["run"]
    x_min, y_min, x_max, y_max = mosaics["extent_m"]
    files = ", ".join(
        f"[session {s}]({paths.mosaic_png(int(s))}) ({placed} of {total} images)"
        for s, (placed, total) in mosaics["frames"].items()
    )
    lines = [
        "## Floor mosaics",
        "",
        f"Each session's images warped to the floor at the final poses of the {label(name)} run "
        f"(estimated, no ground truth; {mosaics['chosen']}) "
        f"and blended on one world grid of {mosaics['mm_per_px']:g} mm pixels, north up, "
        f"x {x_min:.3f} to {x_max:.3f} m, y {y_min:.3f} to {y_max:.3f} m (pixel centres at "
        f"multiples of the pixel size; docs/method.md §16). Mosaics: {files}.",
        "",
        _figure(f"floor mosaics at the {label(name)} run's poses", paths.MOSAICS_PNG),
    ]
    compare = mosaics.get("compare")
    if compare:
        first, last = compare["sessions"]
        gains = ", ".join(f"{g:.3f}" for g in compare["gains"])
        beside = (
            "beside the KLD wear map of that session's frames"
            if compare["wear_map"]
            else "(the run has no KLD scores, so no wear map beside it)"
        )
        lines += [
            f"Where session {last}'s mosaic differs from session {first}'s (compared pixel by "
            f"pixel over the {compare['compared_m2']:.2f} m² both saw, exposure gains B, G, R "
            f"{gains}): {100 * compare['changed_fraction']:.1f} % changed, tinted magenta, "
            f"{beside}; the mask on the mosaics' grid: "
            f"[`{paths.CHANGE_MASK_PNG}`]({paths.CHANGE_MASK_PNG}).",
            "",
            _figure(f"change map of session {last} against session {first}", paths.CHANGE_PNG),
        ]
    return lines


def write_report(
    out: Path,
    dataset: Dataset,
    runs: Sequence[RunData],
    table: str,
    loops: Mapping[str, Any],
    wear: Mapping[str, Any],
    timing: Mapping[str, Mapping[str, NDArray[np.float64]]],
    options: EvaluationOptions,
    mosaics: Mapping[str, Any] | None,
) -> None:
    """Write ``out/report.md`` from the evaluation's results (figures already drawn;
    ``mosaics``: :func:`gtslam.evaluation.mosaics.report_mosaics`'s summary)."""
    sessions = ", ".join(f"{s.session} ({len(s)} frames)" for s in dataset.sessions)
    lines = [
        "# gtslam evaluation report",
        "",
        f"Dataset `{dataset.root}`: sessions {sessions}; images "
        f"{dataset.camera.width}x{dataset.camera.height}. Profiles: "
        f"{', '.join(options.profiles)}. Each method's files (as `gtslam run` writes them, "
        "plus `frames.csv` and the labelled `loops.csv`) are in its directory.",
        "",
        "## Accuracy",
        "",
        "Position and orientation RMSE pooled over the located frames, each session scored with "
        "its estimates at the end of that session, no alignment (the paper's Table I); the "
        "share of frames on the final map (a frame in a floating fragment has no pose, "
        "docs/method.md §10); per-session and final-graph (after the last session) RMSE as "
        "`position / orientation`. Below it, the odometry steps against the ground truth: "
        "accepted steps more than 1 cm or 1 deg off are wrong; a true step (two successive "
        "frames) counts as accepted when the later frame's accepted step starts from the "
        f"earlier and is right. Numbers: [`{paths.METRICS_JSON}`]({paths.METRICS_JSON}).",
        "",
        table,
        "## Trajectories",
        "",
        _figure("ground truth of all sessions", paths.GROUND_TRUTH_PNG),
    ]
    for run in runs:
        lines.append(_figure(f"{label(run.name)} against ground truth", paths.maps_png(run.name)))
    lines += [
        "## Loop closures",
        "",
        "Every verified candidate labelled by ground truth: a true loop when the two frames' "
        "ground-truth floor footprints overlap; error = estimated minus true pose of the "
        "candidate in the current frame. TP: true loop accepted, FP: false loop accepted, FN: "
        "true loop rejected, TN: false loop rejected. Counts in "
        f"[`{paths.LOOPS_JSON}`]({paths.LOOPS_JSON}), candidates in `<method>/loops.csv`.",
        "",
        *_loop_rows(runs, loops),
        "",
    ]
    if any(METHODS[r.method].closes_loops for r in runs):
        lines.append(_figure("confusion matrix of every method", paths.CONFUSION_PNG))
    for run in runs:
        if not METHODS[run.method].closes_loops:
            continue
        lines.append(
            _figure(f"{label(run.name)}: session matrix", paths.session_loops_png(run.name))
        )
        if "authors" in loops[run.name]:
            lines += [
                f"The authors' analysis of the {label(run.name)} run: each estimated candidate "
                "classified by the covariance gate with and without the KLD scaling.",
                "",
                _figure("KLD against original gate", paths.kld_vs_original_png(run.name)),
                _figure("position error of true loops", paths.position_error_png(run.name)),
            ]
    if wear:
        lines += ["## Floor wear", ""]
    for name, entry in wear.items():
        x, y = entry["worst_cell_m"]
        lines += [
            f"{label(name)}: KLD of each frame against the first session, at the image centre, "
            f"and its mean per {entry['cell_m']:g} m floor cell ({entry['cells']} cells seen; "
            f"[`{paths.floor_wear_csv(name)}`]({paths.floor_wear_csv(name)}) lists them in "
            f"world metres). Most changed cell: x {x:.2f}-{x + entry['cell_m']:.2f} m, "
            f"y {y:.2f}-{y + entry['cell_m']:.2f} m (mean KLD {entry['worst_mean_kld']:.3f}).",
            "",
            _figure("KLD heat map", paths.kld_heatmap_png(name)),
            _figure("floor wear map", paths.floor_wear_png(name)),
        ]
    if mosaics:
        lines += _mosaic_lines(mosaics)
    if timing:
        lines += [
            "## Timing",
            "",
            f"Average processing time per frame against the frames in the map, "
            f"{options.timing_repeats} instance(s) per data point, measured serially; "
            f"[`{paths.TIMING_CSV}`]({paths.TIMING_CSV}).",
            "",
            *_timing_rows(timing),
            "",
            _figure("timing profile", paths.TIMING_PNG),
        ]
    (out / paths.REPORT_MD).write_text("\n".join(lines) + "\n", encoding="utf-8")
