"""``gtslam sweep``'s work: expand the spec, skip the runs already finished, execute the rest
on an executor, write each run as it arrives, then the Parquet copy and the figures.

The output folder ``OUT`` holds ``sweep.toml`` (the spec, as given), ``results.sqlite``,
``results.parquet`` (with pyarrow), ``runs/<name>/`` (each run's files, as ``gtslam run``
writes them), ``figures/<parameter>.png`` and, by default, ``datasets/`` (the rendered
synthetic sets). A run's folder is written beside its final name and renamed into place
before its row is committed, so a killed sweep continues where it stopped.
"""

from __future__ import annotations

import fcntl
import logging
import os
import shutil
from collections.abc import Iterator
from contextlib import closing, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gtslam.errors import OutputError
from gtslam.executors import Executor, LocalExecutor
from gtslam.runner import write_files
from gtslam.sweep.figures import sweep_figures
from gtslam.sweep.results import ResultsTable, write_parquet
from gtslam.sweep.spec import SweepSpec, read_spec
from gtslam.sweep.task import SweepTask, TaskOutcome, run_task
from gtslam.sweep.task import failed as fail

__all__ = ["SPEC_COPY", "SweepSummary", "default_executor", "sweep"]

log = logging.getLogger(__name__)

#: The spec's copy in the output folder, which marks the folder as a sweep's.
SPEC_COPY = "sweep.toml"
#: The lock a running sweep holds in its folder.
LOCK = ".lock"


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
        The spec is bad (:func:`gtslam.sweep.spec.read_spec`).
    OutputError
        ``out`` is not a sweep's folder, or holds a sweep of another spec (without
        ``overwrite``, which starts a sweep's folder again, never touches another folder), or
        another sweep is running into it.
    """
    from tqdm import tqdm

    spec = spec if isinstance(spec, SweepSpec) else read_spec(spec)
    runs = {run.name: run for run in spec.runs()}
    cache = Path(data_cache) if data_cache is not None else Path(out) / "datasets"
    executor = executor or default_executor(spec)
    with _locked(Path(out)) as folder:
        _prepare(folder, spec, overwrite)
        with closing(ResultsTable(folder / "results.sqlite")) as table:
            finished = {r for r in table.finished() if (folder / "runs" / r).is_dir()}
            tasks = {
                name: (SweepTask(run, str(cache.absolute()), spec.vocabulary, spec.cpus_per_run),)
                for name, run in runs.items()
                if name not in finished
            }
            skipped = len(runs) - len(tasks)
            failed: list[str] = []
            with tqdm(
                total=len(runs), initial=skipped, desc="sweep", unit="run", disable=not progress
            ) as bar:
                for name, result in executor.run(run_task, tasks, failures=True):
                    outcome = (
                        result if isinstance(result, TaskOutcome) else fail(runs[name], result)
                    )
                    _store(folder, table, outcome)
                    if outcome.row["status"] != "ok":
                        failed.append(name)
                        log.warning("run %s failed: %s", name, outcome.row["error"])
                    bar.set_postfix_str(name)
                    bar.update()
            rows = typed_rows(table.rows(list(runs)), spec)
        figures = sweep_figures(rows, spec.swept(), folder / "figures")
        try:
            write_parquet(rows, folder / "results.parquet")
        except Exception as error:  # the table is complete in SQLite; say why Parquet is not
            log.warning("results.parquet not written: %s", error)
    return SweepSummary(folder, len(runs), skipped, tuple(failed), tuple(figures))


def typed_rows(rows: list[dict[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    """``rows`` with the swept true/false values as booleans again (SQLite keeps 1 and 0)."""
    flags = [key for key, values in spec.grid if all(isinstance(v, bool) for v in values)]
    return [{**row, **{k: bool(row[k]) for k in flags if row.get(k) is not None}} for row in rows]


@contextmanager
def _locked(out: Path) -> Iterator[Path]:
    """``out`` (created), held by this sweep alone while it runs (a lock on ``out/.lock``)."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} is not a folder")
    foreign = out.is_dir() and not (out / SPEC_COPY).is_file()
    if foreign and any(p.name != LOCK for p in out.iterdir()):
        raise OutputError(
            f"{out} is not empty and holds no {SPEC_COPY}: not a sweep's folder; choose "
            "another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    with (out / LOCK).open("a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"another sweep is running into {out}; wait for it") from None
        yield out


def _prepare(out: Path, spec: SweepSpec, overwrite: bool) -> None:
    """``out`` (locked: new, or a sweep's) ready for the sweep: new, a sweep of the same spec
    to continue, or (with ``overwrite``) a previous sweep's folder emptied."""
    copy = out / SPEC_COPY
    if copy.is_file():
        if overwrite:
            for entry in out.iterdir():
                if entry.is_dir():
                    shutil.rmtree(entry)
                elif entry.name != LOCK:
                    entry.unlink()
        elif copy.read_text(encoding="utf-8") != spec.text:
            raise OutputError(
                f"{out} holds a sweep of another spec ({copy}); choose another --out, or "
                "--overwrite to replace it"
            )
    (out / "runs").mkdir(exist_ok=True)
    for stale in (out / "runs").glob(".*.partial"):
        shutil.rmtree(stale)
    if not copy.is_file():
        copy.write_text(spec.text, encoding="utf-8")


def _store(folder: Path, table: ResultsTable, outcome: TaskOutcome) -> None:
    """Put a finished run's folder in place, then commit its row."""
    final = folder / "runs" / outcome.name
    if outcome.files:
        partial = folder / "runs" / f".{outcome.name}.partial"
        write_files(partial, outcome.files)
        shutil.rmtree(final, ignore_errors=True)
        partial.rename(final)
    table.record(outcome.row)
