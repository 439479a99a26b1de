"""``gtslam sweep SPEC.toml --out DIR``: many runs (presets and seeds or datasets × methods ×
profiles × configuration values) on this machine's cores or a Ray cluster, into one results
table (``results.sqlite``, and Parquet with pyarrow) and figures; resumable (docs/method.md
§14)."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands.evaluate import JOBS_WITH_RAY, add_executor_option
from gtslam.commands.run import positive

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep",
        help="run a grid of datasets, seeds, methods, profiles and settings; one results table",
        description=(
            "Run every combination SPEC.toml names (synthetic presets x seeds, or datasets; x "
            "methods x profiles x any dotted configuration key under [set]; or a seeded "
            "[sample] of them) into OUT: each run's files under runs/, one row per run in "
            "results.sqlite (table runs; also results.parquet when pyarrow is installed), and "
            "figures/ (accuracy and false loops against each swept parameter). Runs already "
            "finished in OUT are skipped, so a killed sweep continues where it stopped; a "
            "failed run is recorded with its error and the sweep goes on."
        ),
    )
    parser.add_argument("spec", metavar="SPEC.toml", help="the sweep's specification")
    parser.add_argument("--out", required=True, metavar="DIR", help="the sweep's folder")
    add_executor_option(parser, "--jobs worker processes")
    parser.add_argument(
        "--jobs",
        type=positive,
        metavar="N",
        help="local worker processes (default: the cores / the spec's cpus_per_run)",
    )
    parser.add_argument(
        "--data-cache",
        metavar="DIR",
        help="where each machine renders the synthetic datasets (default: OUT/datasets; on a "
        "cluster, a path that exists on every node)",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="start a sweep already in OUT again"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; exit code 1 when a run failed (each is in the table with its error)."""
    from gtslam.errors import ConfigError
    from gtslam.executors import parse_executor
    from gtslam.sweep import default_executor, read_spec, sweep

    if args.jobs is not None and args.executor != "local":
        raise ConfigError(JOBS_WITH_RAY)
    spec = read_spec(args.spec)
    workers = args.jobs or default_executor(spec).workers
    executor = parse_executor(args.executor, workers, spec.cpus_per_run, isolated=True)
    summary = sweep(
        spec,
        args.out,
        executor,
        progress=not args.no_progress,
        overwrite=args.overwrite,
        data_cache=args.data_cache,
    )
    log.info(
        "%d runs (%d already finished, %d failed) in %s: results.sqlite, %d figures",
        summary.runs,
        summary.skipped,
        len(summary.failed),
        summary.out,
        len(summary.figures),
    )
    if summary.failed:
        log.error("failed runs (their error is in results.sqlite): %s", ", ".join(summary.failed))
        return 1
    return 0
