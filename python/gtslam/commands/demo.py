"""``gtslam demo [--out DIR]``: render the small synthetic preset and evaluate every method.

The dataset goes to ``DIR/data`` (reused when it exists) and the report to ``DIR/report``,
which replaces the demo's previous report (a ``DIR/report`` holding other files is refused);
on a 2-core machine the whole demo takes a few minutes.
"""

from __future__ import annotations

import argparse
import logging

from gtslam.commands.evaluate import add_options

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="render the small synthetic dataset and run the full evaluation on it",
        description=(
            "Render the small synthetic preset into DIR/data (unless a dataset is there) and "
            "run `gtslam evaluate` with every method in the default profile into DIR/report."
        ),
    )
    parser.add_argument(
        "--out", default="gtslam-demo", metavar="DIR", help="directory (default: gtslam-demo)"
    )
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (default: 0)")
    add_options(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Render (if needed) and evaluate."""
    from pathlib import Path
    from time import perf_counter

    from gtslam.commands.evaluate import options_from
    from gtslam.evaluation.pipeline import evaluate
    from gtslam.methods import METHODS
    from gtslam.outputs import OutputFolder
    from gtslam.synthetic import generate_dataset

    start = perf_counter()
    root = Path(args.out)
    data = root / "data"
    OutputFolder(root / "report", "evaluate", overwrite=True)  # refuse a foreign folder before work
    if data.exists():
        log.info("using the dataset in %s", data)
    else:
        generate_dataset(data, "small", seed=args.seed, progress=not args.no_progress)
    options = options_from(args, tuple(METHODS))
    report = evaluate(data, root / "report", options, overwrite=True)
    log.info("demo finished in %.0f s: open %s", perf_counter() - start, report)
    return 0
