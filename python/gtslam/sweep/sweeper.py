"""``gtslam sweep``'s work: expand the spec, skip the runs already finished, execute the rest
on an executor, write each run as it arrives, then the Parquet copy and the figures.

The output folder ``OUT`` holds ``sweep.toml`` (the spec, as given), ``results.sqlite``,
``results.parquet`` (with pyarrow), ``runs/<name>/`` (each run's files, as ``gtslam run``
writes them), ``figures/<parameter>.png`` and, by default, ``datasets/`` (the rendered
synthetic sets). A run's folder is written beside its final name and renamed into place
before its row is committed, so a killed sweep continues where it stopped.
"""

from __future__ import annotations

import logging
import os
import shutil
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

from gtslam.errors import ConfigError, OutputError
from gtslam.executors import Executor, LocalExecutor
from gtslam.runner import write_files
from gtslam.sweep.figures import sweep_figures
from gtslam.sweep.results import ResultsTable, write_parquet
from gtslam.sweep.spec import SweepSpec, read_spec
from gtslam.sweep.task import SweepTask, TaskOutcome, run_task

__all__ = ["SPEC_COPY", "SweepSummary", "default_executor", "sweep"]

log = logging.getLogger(__name__)

#: The spec's copy in the output folder, which marks the folder as a sweep's.
SPEC_COPY = "sweep.toml"


@dataclass(frozen=True, slots=True)
class SweepSummary:
    """What a sweep did: its runs, how many were already finished, and the failed ones."""

    out: Path
    runs: int
    skipped: int
    failed: tuple[str, ...]
    figures: tuple[Path, ...]


def default_executor(spec: SweepSpec) -> LocalExecutor:
    """A pool of worker processes sized to this machine's cores for the spec's CPUs per run
    (isolated: each run's thread settings apply to a fresh process)."""
    return LocalExecutor(max(1, (os.cpu_count() or 1) // spec.cpus_per_run), isolated=True)


def sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    executor: Executor | None = None,
    progress: bool = True,
    overwrite: bool = False,
    data_cache: str | Path | None = None,
) -> SweepSummary:
    """Run the sweep ``spec`` (or the spec file of that path) into ``out`` on ``executor`` (default
    :func:`default_executor`), continuing a sweep of the same spec already there;
    ``data_cache`` is where synthetic datasets are rendered on each machine (default
    ``out/datasets``).

    Raises
    ------
    ConfigError
        The spec is bad (:func:`gtslam.sweep.spec.read_spec`), or a run's configuration is.
    OutputError
        ``out`` is not a sweep's folder, or holds a sweep of another spec (without
        ``overwrite``, which starts a sweep's folder again, never touches another folder).
    """
    from tqdm import tqdm

    spec = spec if isinstance(spec, SweepSpec) else read_spec(spec)
    runs = spec.runs()
    for run in runs:
        try:
            run.config()
        except ConfigError as error:
            raise ConfigError(f"{spec.source}: run {run.name}: {error}") from None
    folder = _prepared(Path(out), spec, overwrite)
    cache = Path(data_cache) if data_cache is not None else folder / "datasets"
    executor = executor or default_executor(spec)
    with closing(ResultsTable(folder / "results.sqlite")) as table:
        finished = {r for r in table.finished() if (folder / "runs" / r).is_dir()}
        tasks = {
            run.name: (SweepTask(run, str(cache.absolute()), spec.vocabulary, spec.cpus_per_run),)
            for run in runs
            if run.name not in finished
        }
        skipped = len(runs) - len(tasks)
        failed: list[str] = []
        with tqdm(
            total=len(runs), initial=skipped, desc="sweep", unit="run", disable=not progress
        ) as bar:
            for name, outcome in executor.run(run_task, tasks):
                _store(folder, table, outcome)
                if outcome.row["status"] != "ok":
                    failed.append(name)
                    log.warning("run %s failed: %s", name, outcome.row["error"])
                bar.set_postfix_str(name)
                bar.update()
        rows = table.rows([run.name for run in runs])
    write_parquet(rows, folder / "results.parquet")
    figures = sweep_figures(rows, spec.swept(), folder / "figures")
    return SweepSummary(folder, len(runs), skipped, tuple(failed), tuple(figures))


def _prepared(out: Path, spec: SweepSpec, overwrite: bool) -> Path:
    """``out`` ready for the sweep: created, or a sweep of the same spec to continue, or (with
    ``overwrite``) a previous sweep's folder emptied to start again."""
    copy = out / SPEC_COPY
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not copy.is_file():
            raise OutputError(
                f"{out} is not empty and holds no {SPEC_COPY}: not a sweep's folder; choose "
                "another --out"
            )
        if overwrite:
            shutil.rmtree(out)
        elif copy.read_text(encoding="utf-8") != spec.text:
            raise OutputError(
                f"{out} holds a sweep of another spec ({copy}); choose another --out, or "
                "--overwrite to replace it"
            )
    (out / "runs").mkdir(parents=True, exist_ok=True)
    for stale in (out / "runs").glob(".*.partial"):
        shutil.rmtree(stale)
    if not copy.is_file():
        copy.write_text(spec.text, encoding="utf-8")
    return out


def _store(folder: Path, table: ResultsTable, outcome: TaskOutcome) -> None:
    """Put a finished run's folder in place, then commit its row."""
    final = folder / "runs" / outcome.name
    if outcome.files:
        partial = folder / "runs" / f".{outcome.name}.partial"
        write_files(partial, outcome.files)
        shutil.rmtree(final, ignore_errors=True)
        partial.rename(final)
    table.record(outcome.row)
