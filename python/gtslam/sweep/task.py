"""One run of a sweep where it executes (a worker process or a Ray task): its dataset (a
synthetic one rendered there, once per node and seed), its vocabulary, the run, and its row of
the results table; the run's files travel back with the row."""

from __future__ import annotations

import fcntl
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gtslam._core import __version__
from gtslam.dataset import Dataset
from gtslam.evaluation.accuracy import metrics
from gtslam.evaluation.loops import false_loops, label_loops
from gtslam.evaluation.rundata import RunData, ground_truth
from gtslam.place import Vocabulary
from gtslam.runner import (
    FRAGMENT_STARTS,
    TIME_COLUMNS,
    dataset_vocabulary,
    read_files,
    run_dataset,
    write_outputs,
)
from gtslam.sweep.spec import RunSpec

__all__ = ["SweepTask", "TaskOutcome", "dataset_of", "failed", "run_task", "scores"]


@dataclass(frozen=True, slots=True)
class SweepTask:
    """What a worker needs for one run: the run, the folder where synthetic datasets are
    rendered on its machine, the vocabulary to use (``None``: the dataset's, or one trained
    there) and how many CPUs the run may use (1: no lookahead thread, one OpenCV thread, one
    thread for the Rust kernels)."""

    run: RunSpec
    cache: str
    vocabulary: bytes | None = None
    cpus: int = 1


@dataclass(frozen=True, slots=True)
class TaskOutcome:
    """A finished run: its row of the results table and its files (none when it failed:
    the row's ``error`` says why)."""

    name: str
    row: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)


def run_task(task: SweepTask) -> TaskOutcome:
    """Run ``task`` and score it; an error in the run is recorded in the row, not raised."""
    # The run's threads: the Rust kernels' pool (read when first used in this process: a
    # worker's first run sets it), OpenCV's, and the lookahead thread below.
    os.environ["RAYON_NUM_THREADS"] = str(task.cpus)
    import cv2

    cv2.setNumThreads(task.cpus)
    run = task.run
    row: dict[str, Any] = {"run": run.name, **run.values()}
    times: dict[str, float] = {}
    start = time.perf_counter()
    try:
        dataset = dataset_of(run, Path(task.cache))
        times["render_s"] = time.perf_counter() - start
        config = run.config()
        vocabulary: Vocabulary | None
        if task.vocabulary is not None and config.policy.closes_loops:
            vocabulary = Vocabulary.from_bytes(task.vocabulary)
        else:
            vocabulary = dataset_vocabulary(dataset, config, progress=False)
        begun = time.perf_counter()
        result = run_dataset(dataset, config, vocabulary, progress=False, lookahead=task.cpus > 1)
        times["run_s"] = time.perf_counter() - begun
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as error:  # a panic of the Rust core too: recorded, the sweep goes on
        return failed(run, error, times)
    with tempfile.TemporaryDirectory(prefix="gtslam-sweep-run-") as folder:
        write_outputs(Path(folder), result)  # once: scored here, sent back as bytes
        files = read_files(Path(folder))
        try:
            row.update(scores(RunData.read(Path(folder), "run"), dataset), **times)
        except Exception as error:  # the run's files are kept; its scores are missing
            outcome = failed(run, error, times, "scoring the run")
            return TaskOutcome(run.name, outcome.row, files)
    row.update(status="ok", error=None)
    return TaskOutcome(run.name, row, files)


def failed(
    run: RunSpec, error: BaseException, times: dict[str, float] | None = None, doing: str = ""
) -> TaskOutcome:
    """The outcome of ``run`` failed with ``error`` (while ``doing``), without files."""
    where = f"{doing}: " if doing else ""
    message = f"{where}{type(error).__name__}: {error}"
    row = {"run": run.name, **run.values(), "status": "failed", "error": message, **(times or {})}
    return TaskOutcome(run.name, row)


def scores(run: RunData, dataset: Dataset) -> dict[str, Any]:
    """A run's accuracy (snapshot RMSE pooled and per session, final graph, located share),
    loops (candidates, accepted, false: :func:`gtslam.evaluation.loops.false_loops`),
    fragments and median time per frame of each stage (columns ending ``_s``), from its files
    read back as ``run``."""
    truth = ground_truth(dataset)
    document = metrics([run], truth)
    final = document["final_graph"][run.name]
    row: dict[str, Any] = {
        "frames": int(sum(len(poses) for poses in truth.values())),
        "located": document["located"][run.name],
        "position_rmse_m": document["position_rmse_m"][run.name],
        "orientation_rmse_deg": document["orientation_rmse_deg"][run.name],
        "final_position_rmse_m": final["position_rmse_m"],
        "final_orientation_rmse_deg": final["orientation_rmse_deg"],
    }
    for session, scored in document["per_session"][run.name].items():
        row[f"session_{session}_position_rmse_m"] = scored["position_rmse_m"]
        row[f"session_{session}_orientation_rmse_deg"] = scored["orientation_rmse_deg"]
    labelled = label_loops(run.loops, truth, dataset.camera)
    accepted = labelled["accepted"].astype(bool)
    row["loops_candidates"] = len(accepted)
    row["loops_accepted"] = int(accepted.sum())
    row["loops_false"] = int((accepted & false_loops(labelled)).sum())
    row["fragments"] = int(np.isin(run.frames["odometry"], FRAGMENT_STARTS).sum())
    for column in TIME_COLUMNS[2:]:
        seconds = run.times[column]
        row[column] = float(np.median(seconds)) if len(seconds) else math.nan
    return {key: _plain(value) for key, value in row.items()}


def _plain(value: Any) -> Any:
    """NumPy scalars as Python numbers (for SQLite), NaN as ``None``."""
    if isinstance(value, np.generic):
        value = value.item()
    return None if isinstance(value, float) and math.isnan(value) else value


def dataset_of(run: RunSpec, cache: Path) -> Dataset:
    """The run's dataset: the real one, or the preset rendered into ``cache`` (once per
    preset and seed on a machine: concurrent runs wait for the first one's rendering)."""
    if run.preset is None:
        return Dataset.open(run.dataset or "")
    from gtslam.synthetic import generate_dataset

    cache.mkdir(parents=True, exist_ok=True)
    folder = cache / f"{run.preset}-s{run.seed}-gtslam{__version__}"  # a newer one renders anew
    with (cache / f".{folder.name}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".complete").exists():
            partial = cache / f".{folder.name}.partial"
            shutil.rmtree(partial, ignore_errors=True)
            shutil.rmtree(folder, ignore_errors=True)
            generate_dataset(partial, run.preset, run.seed or 0, progress=False)
            (partial / ".complete").touch()
            partial.rename(folder)
    return Dataset.open(folder)
