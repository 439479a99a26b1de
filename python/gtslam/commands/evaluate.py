"""``gtslam evaluate DATASET --out REPORT``: the paper's evaluation (docs/method.md §7), at once.

Runs the chosen methods (in ``--jobs`` worker processes, or as Ray tasks with ``--executor``),
then writes ``metrics.json`` and the Table I-shaped ``table.md``, trajectory maps, labelled
loop candidates with confusion matrices, KLD wear maps, the serial timing profile for both
back ends, and ``report.md`` tying them together.
"""

from __future__ import annotations

import argparse
import logging
import math
from typing import TYPE_CHECKING

from gtslam.commands.run import (
    PROFILE_CHOICES,
    add_output_options,
    add_priors_option,
    add_wheel_option,
    positive,
)
from gtslam.methods import METHODS

if TYPE_CHECKING:
    from gtslam.evaluation.options import EvaluationOptions

log = logging.getLogger(__name__)


def method_list(text: str) -> tuple[str, ...]:
    """``all`` or comma-separated method names (argparse type)."""
    if text == "all":
        return tuple(METHODS)
    if text == "none":
        return ()
    methods = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise argparse.ArgumentTypeError(
            f"unknown method(s) {', '.join(unknown) or text!r}; choose all or from "
            f"{', '.join(METHODS)}"
        )
    return methods


#: Why ``--jobs`` goes with the local executor only.
JOBS_WITH_RAY = (
    "--jobs sets the local worker processes; with --executor ray each run is a Ray task and "
    "the cluster's CPUs decide how many run at once"
)


def executor_name(text: str) -> str:
    """An executor's name: ``local``, ``ray`` or ``ray=HOST:PORT`` (argparse type)."""
    from gtslam.executors import parse_executor

    try:
        parse_executor(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_executor_option(parser: argparse.ArgumentParser, workers: str) -> None:
    """``--executor``, as ``evaluate`` and ``sweep`` take it."""
    parser.add_argument(
        "--executor",
        type=executor_name,
        default="local",
        metavar="E",
        help=f"where the runs execute: local ({workers}; default), ray (a Ray instance started "
        "on this machine) or ray=HOST:PORT (an existing Ray cluster); ray needs gtslam[cluster]",
    )


def positive_float(text: str) -> float:
    """A positive finite number (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_options(parser: argparse.ArgumentParser) -> None:
    """The options ``evaluate`` and ``demo`` share."""
    parser.add_argument(
        "--jobs", type=positive, default=1, help="worker processes for the runs (default: 1)"
    )
    add_executor_option(parser, "--jobs worker processes")
    parser.add_argument(
        "--timing-repeats",
        type=positive,
        default=1,
        metavar="R",
        help="instances averaged per timing data point (the paper used 10; default: 1)",
    )
    parser.add_argument(
        "--timing-methods",
        type=method_list,
        metavar="M",
        help="methods to time: all, none or m1,m2 (default: every evaluated method)",
    )
    parser.add_argument(
        "--wear-cell",
        type=positive_float,
        default=0.25,
        metavar="METRES",
        help="cell size of the floor wear map (default: 0.25)",
    )
    add_priors_option(parser)
    add_wheel_option(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``evaluate`` subcommand."""
    parser = subparsers.add_parser(
        "evaluate",
        help="reproduce the paper's evaluation: accuracy table, maps, loops, wear, timing",
        description=(
            "Run methods over DATASET and write to REPORT: each method's run files, "
            "metrics.json and table.md (RMSE as the paper's Table I), trajectory maps, loop "
            "candidates labelled by ground truth with confusion matrices, KLD wear maps, the "
            "timing profile for both back ends (measured serially) and report.md."
        ),
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset directory")
    parser.add_argument(
        "--methods",
        type=method_list,
        default=tuple(METHODS),
        metavar="M",
        help="all (default) or a comma-separated list of methods",
    )
    parser.add_argument(
        "--profile",
        choices=(*PROFILE_CHOICES, "both"),
        default="default",
        help="parameter profile; both names results <method>@<profile> (default: default)",
    )
    parser.add_argument("--out", required=True, metavar="REPORT", help="report directory")
    add_output_options(parser)
    add_options(parser)
    parser.set_defaults(run=run)


def options_from(args: argparse.Namespace, methods: tuple[str, ...]) -> EvaluationOptions:
    """The evaluation options of parsed arguments."""
    from gtslam.evaluation.options import EvaluationOptions

    profile = getattr(args, "profile", "default")
    return EvaluationOptions(
        methods=methods,
        profiles=PROFILE_CHOICES if profile == "both" else (profile,),
        jobs=args.jobs,
        executor=args.executor,
        timing_repeats=args.timing_repeats,
        timing_methods=args.timing_methods,
        wear_cell_m=args.wear_cell,
        progress=not args.no_progress,
        priors=getattr(args, "priors", None) or "auto",
        wheel_odometry=not getattr(args, "no_wheel_odometry", False),
    )


def run(args: argparse.Namespace) -> int:
    """Evaluate and write the report."""
    from gtslam.errors import ConfigError
    from gtslam.evaluation.pipeline import evaluate
    from gtslam.outputs import OutputFolder

    if args.jobs != 1 and args.executor != "local":
        raise ConfigError(JOBS_WITH_RAY)

    OutputFolder(args.out, "evaluate", args.overwrite, "--overwrite")  # refuse before any work
    report = evaluate(
        args.dataset,
        args.out,
        options_from(args, args.methods),
        overwrite=args.overwrite,
        allow_outside=args.allow_outside,
    )
    log.info("wrote %s", report)
    return 0
