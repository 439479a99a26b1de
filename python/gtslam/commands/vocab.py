"""``gtslam vocab DATASET OUT``: train a bag-of-words vocabulary from a dataset's images."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands.run import add_allow_outside

log = logging.getLogger(__name__)


def _sessions(text: str) -> list[int]:
    """Parse ``"0"`` or ``"0,2,3"`` into session numbers."""
    try:
        numbers = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated session numbers, got {text!r}"
        ) from None
    if not numbers:
        raise argparse.ArgumentTypeError("expected at least one session number")
    return numbers


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``vocab`` subcommand."""
    parser = subparsers.add_parser(
        "vocab",
        help="train a bag-of-words vocabulary from a dataset's images",
        description=(
            "Extract ORB features (the paper's parameters) from every image of the chosen "
            "sessions of DATASET and train a DBoW2-style vocabulary on them (hierarchical "
            "k-majority clustering, TF-IDF weights), written to OUT in gtslam's binary format. "
            "Name it vocabulary.bow inside a dataset to make it the dataset's vocabulary."
        ),
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset directory")
    parser.add_argument("out", metavar="OUT", help="vocabulary file to write")
    parser.add_argument(
        "--sessions",
        type=_sessions,
        default=[0],
        metavar="K[,K...]",
        help="session numbers to train on (default: 0)",
    )
    parser.add_argument("--k", type=int, default=9, help="branching factor (default: 9)")
    parser.add_argument("--levels", type=int, default=5, help="tree depth (default: 5)")
    parser.add_argument("--seed", type=int, default=0, help="clustering seed (default: 0)")
    add_allow_outside(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Extract the descriptors, train and save the vocabulary."""
    from pathlib import Path

    from tqdm import tqdm

    from gtslam.config import VocabularyConfig
    from gtslam.dataset import Dataset
    from gtslam.errors import ConfigError
    from gtslam.features import extract_features
    from gtslam.files import file_kind
    from gtslam.place import Vocabulary

    try:  # the same ranges as the configuration's [vocabulary] section, before any work
        VocabularyConfig(args.k, args.levels, args.seed)
    except ConfigError as error:
        log.error("%s", str(error).replace("vocabulary.", "--"))
        return 2
    kind = file_kind(Path(args.out))
    if kind not in (None, "file"):
        log.error("%s is %s; a vocabulary replaces only a regular file", args.out, kind)
        return 1
    dataset = Dataset.open(args.dataset, allow_outside=args.allow_outside)
    try:
        frames = [frame for number in args.sessions for frame in dataset.session(number)]
    except KeyError as error:
        log.error("%s", error.args[0])
        return 2
    descriptors = [
        extract_features(frame.image(), dataset.camera).descriptors
        for frame in tqdm(frames, desc="ORB features", unit="image", disable=args.no_progress)
    ]
    total = sum(len(d) for d in descriptors)
    log.info(
        "training a k=%d, L=%d vocabulary on %d descriptors from %d images",
        args.k,
        args.levels,
        total,
        len(descriptors),
    )
    try:
        vocabulary = Vocabulary.train(descriptors, k=args.k, levels=args.levels, seed=args.seed)
    except ValueError as error:
        log.error("%s", error)
        return 2
    vocabulary.save(args.out)
    log.info("wrote %r to %s", vocabulary, args.out)
    return 0
