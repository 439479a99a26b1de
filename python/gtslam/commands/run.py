"""``gtslam run DATASET --method M --out DIR``: run one SLAM method over every session.

Feeds the sessions as the paper's driver does (docs/method.md §6.1): a ground-truth prior on each
session's first frame, and a snapshot of each session's estimates when it ends. Writes
``poses.csv`` (the snapshots), ``poses_final.csv`` (after the last session), ``poses_s{K}.tum``
per session, ``loops.csv``, ``times.csv`` and ``config.toml`` to DIR.

``--sessions 0,1`` feeds only those sessions; ``--map MAP.db`` keeps the map in a file
(:mod:`gtslam.mapstore`) and continues it on the next run, so ``--sessions 0,1 --map m.db``
then ``--sessions 2 --map m.db`` ends with the poses of ``--sessions 0,1,2``;
``--commit-every N`` writes the map's frames N per transaction (a kill loses at most the N - 1
buffered frames and the frame in flight; the next run continues from the first unstored one).
"""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

from gtslam.methods import METHODS

if TYPE_CHECKING:
    from gtslam.config import Config
    from gtslam.dataset import Dataset
    from gtslam.place import Vocabulary

log = logging.getLogger(__name__)

#: :data:`gtslam.config.PROFILES`, listed here so that building the parser imports nothing
#: heavy (a test checks that they agree); the methods come from :data:`gtslam.methods.METHODS`.
PROFILE_CHOICES = ("default", "paper")


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="run one SLAM method over a dataset's sessions",
        description=(
            "Run a SLAM method over every session of DATASET with a ground-truth prior on each "
            "session's first frame, and write the estimates, loop-closure candidates, timings "
            "and configuration to OUT. Precedence: explicit flags > --config > --profile."
        ),
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset directory")
    parser.add_argument("--method", choices=tuple(METHODS), help="the method (or from --config)")
    parser.add_argument(
        "--profile", choices=PROFILE_CHOICES, help="parameter profile (default: default)"
    )
    parser.add_argument("--backend", choices=("isam2", "batch"), help="override the back end")
    parser.add_argument("--config", metavar="FILE", help="TOML file over the profile's values")
    parser.add_argument(
        "--vocabulary",
        metavar="FILE",
        help="bag-of-words vocabulary (default: the dataset's vocabulary.bow; without one, a "
        "vocabulary is trained from the first session's images before the run)",
    )
    parser.add_argument(
        "--map",
        metavar="MAP.db",
        help="create this map file, or continue it if it exists (its configuration, camera and "
        "vocabulary must match; the outputs then list every session the map holds)",
    )
    parser.add_argument(
        "--commit-every",
        type=positive,
        default=1,
        metavar="N",
        help="with --map: write N frames per transaction (default 1: every frame durable at "
        "once; a kill loses at most the N - 1 buffered frames and the frame in flight)",
    )
    parser.add_argument(
        "--sessions",
        type=_session_list,
        metavar="K,L,...",
        help="feed only these dataset sessions (default: all)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the method and write its outputs."""
    from pathlib import Path

    from gtslam.dataset import Dataset
    from gtslam.runner import run_dataset, write_outputs

    config = resolve_config(args)
    if config is None:
        return 2
    if args.commit_every != 1 and args.map is None:
        log.error("--commit-every needs --map")
        return 2
    dataset = Dataset.open(args.dataset)
    continuing = args.map is not None and Path(args.map).exists()
    vocabulary = None if continuing else _vocabulary(args, dataset, config)
    result = run_dataset(
        dataset,
        config,
        vocabulary,
        progress=not args.no_progress,
        sessions=args.sessions,
        map_path=args.map,
        commit_every=args.commit_every,
    )
    out = Path(args.out)
    write_outputs(out, result)
    log.info("wrote %s run of %s to %s", config.method, dataset.root, out)
    return 0


def resolve_config(args: argparse.Namespace) -> Config | None:
    """The configuration from the profile, ``--config`` and the explicit flags (``None`` and a
    logged error when no method is given)."""
    from dataclasses import replace

    from gtslam.config import Config

    method = args.method
    if args.config is not None:
        base = None if args.profile is None else Config.for_profile(args.profile, method or "kld")
        config = Config.from_toml(args.config, base=base)
        if method is None and "method" not in _top_keys(args.config):
            log.error("no method: pass --method or set method in %s", args.config)
            return None
    elif method is None:
        log.error("no method: pass --method")
        return None
    else:
        config = Config.for_profile(args.profile or "default", method)
    if method is not None:
        config = replace(config, method=method)
    if args.backend is not None:
        config = config.with_solver(args.backend)
    return config


def _session_list(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated session numbers, got {text!r}"
        ) from None


def positive(text: str) -> int:
    """A positive integer (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _top_keys(path: str) -> set[str]:
    import tomllib
    from pathlib import Path

    return set(tomllib.loads(Path(path).read_text(encoding="utf-8")))


def _vocabulary(args: argparse.Namespace, dataset: Dataset, config: Config) -> Vocabulary | None:
    """The vocabulary of the run: ``--vocabulary``, the dataset's, or one trained now."""
    from gtslam.runner import dataset_vocabulary

    return dataset_vocabulary(dataset, config, args.vocabulary, progress=not args.no_progress)
