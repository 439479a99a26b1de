"""``gtslam evaluate`` end to end: run the methods, then score, plot, time and report."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.evaluation import paths, plots
from gtslam.evaluation.accuracy import markdown_table, metrics
from gtslam.evaluation.analysis import analyse_loops, analyse_wear, draw_maps
from gtslam.evaluation.mosaics import report_mosaics
from gtslam.evaluation.names import label, result_name
from gtslam.evaluation.options import EvaluationOptions
from gtslam.evaluation.report import write_report
from gtslam.evaluation.rundata import RunData, ground_truth
from gtslam.evaluation.runs import prepare_vocabularies, run_all
from gtslam.evaluation.steps import step_rows
from gtslam.evaluation.timing import TIMING_COLUMNS, time_per_frame
from gtslam.executors import parse_executor
from gtslam.methods import METHODS
from gtslam.outputs import OutputFolder
from gtslam.place import Vocabulary
from gtslam.runner import write_csv

__all__ = ["BACKENDS", "EvaluationOptions", "evaluate"]

log = logging.getLogger(__name__)

#: The back ends the timing profile compares.
BACKENDS = ("isam2", "batch")


def evaluate(
    dataset_path: str | Path,
    out: str | Path,
    options: EvaluationOptions,
    overwrite: bool = False,
    allow_outside: bool = False,
) -> Path:
    """Evaluate ``options`` on the dataset and write the report into the folder ``out``
    (:class:`gtslam.outputs.OutputFolder`: missing or empty, or with ``overwrite`` a previous
    report, replaced whole once the new one is complete); returns the path of ``report.md``.
    ``allow_outside`` is :meth:`Dataset.open`'s.

    Raises
    ------
    OutputError
        ``out`` is not empty (without ``overwrite``) or holds files that are not a report.
    """
    output = OutputFolder(out, "evaluate", overwrite, "overwrite=True")
    dataset = Dataset.open(dataset_path, allow_outside=allow_outside)
    with output as staging:
        _evaluate(dataset, staging, options, allow_outside)
    return output.path / paths.REPORT_MD


def _config(profile: str, method: str, options: EvaluationOptions) -> Config:
    """The configuration of one evaluated run."""
    config = Config.for_profile(profile, method).with_priors(options.priors)
    return config if options.wheel_odometry else config.without_wheel_odometry()


def _evaluate(dataset: Dataset, out: Path, options: EvaluationOptions, allow_outside: bool) -> None:
    """Write the whole report into the new folder ``out``."""
    from tqdm import tqdm

    both = len(options.profiles) > 1
    configs = {
        result_name(method, profile, both): _config(profile, method, options)
        for profile in options.profiles
        for method in options.methods
    }
    vocabularies = prepare_vocabularies(dataset, configs, out, options.progress)
    executor = parse_executor(options.executor, options.jobs)
    run_all(dataset, configs, vocabularies, out, executor, options.progress, allow_outside)
    runs = [RunData.read(out / name) for name in configs]
    truth = ground_truth(dataset)

    document = metrics(runs, truth)
    (out / paths.METRICS_JSON).write_text(json.dumps(document, indent=2) + "\n", "utf-8")
    table = markdown_table(document)
    (out / paths.TABLE_MD).write_text(table, encoding="utf-8")

    plots.ground_truth_overview(truth, out / paths.GROUND_TRUTH_PNG)
    loops: dict[str, Any] = {}
    wear: dict[str, Any] = {}
    for run in tqdm(runs, desc="figures", unit="run", disable=not options.progress):
        draw_maps(run, truth, out)
        loops[run.name] = analyse_loops(run, truth, dataset.camera, out)
        if METHODS[run.method].signal.scores_frames and len(truth) > 1:
            wear[run.name] = analyse_wear(run, truth, dataset.camera, out, options.wear_cell_m)
    closing = {
        label(r.name): np.array(loops[r.name]["confusion"])
        for r in runs
        if METHODS[r.method].closes_loops
    }
    if closing:
        plots.confusion_figure(
            closing, "Loop candidates by ground truth and decision", out / paths.CONFUSION_PNG
        )
    (out / paths.LOOPS_JSON).write_text(json.dumps(loops, indent=2) + "\n", "utf-8")
    mosaics = report_mosaics(dataset, runs, document, out, options.wear_cell_m, options.progress)

    timed = [
        r for r in runs if options.timing_methods is None or r.method in options.timing_methods
    ]
    timing = _timing(dataset, timed, vocabularies, options, out)
    steps = step_rows({r.name: label(r.name) for r in runs}, document["odometry_steps"])
    write_report(
        out,
        dataset,
        runs,
        table + "\n" + "\n".join(steps) + "\n",
        loops,
        wear,
        timing,
        options,
        mosaics,
    )


def _timing(
    dataset: Dataset,
    runs: Sequence[RunData],
    vocabularies: dict[str, Path | None],
    options: EvaluationOptions,
    out: Path,
) -> dict[str, dict[str, NDArray[np.float64]]]:
    """The timing profile of ``runs`` for both back ends, serially; a run's own back end reuses
    its ``times.csv`` when the runs were serial and ``timing_repeats == 1``."""
    if not runs:
        return {}
    curves: dict[str, dict[str, NDArray[np.float64]]] = {b: {} for b in BACKENDS}
    rows = []
    for run in runs:
        path = vocabularies[run.name]
        vocabulary = None if path is None else Vocabulary.load(path)
        for backend in BACKENDS:
            reuse = options.serial and options.timing_repeats == 1
            if reuse and backend == run.config.backend.solver:
                seconds = np.asarray(run.times["total_s"], dtype=np.float64)
            else:
                seconds = time_per_frame(
                    dataset,
                    run.config.with_solver(backend),
                    vocabulary,
                    options.timing_repeats,
                    options.progress,
                    desc=f"timing {run.name} {backend}",
                )
            curves[backend][label(run.name)] = seconds
            rows += [
                (run.name, backend, k, repr(float(s)), options.timing_repeats)
                for k, s in enumerate(seconds, start=1)
            ]
    write_csv(out / paths.TIMING_CSV, TIMING_COLUMNS, rows)
    plots.timing_figure(
        curves,
        f"Average processing time per frame ({options.timing_repeats} instance(s) per point)",
        out / paths.TIMING_PNG,
    )
    return curves
