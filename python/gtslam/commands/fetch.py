"""``gtslam fetch DEST``: download the paper's real dataset, or write the synthetic stand-in."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands import echo
from gtslam.fetch import DATASET_REVISION, REPO_ID

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``fetch`` subcommand."""
    parser = subparsers.add_parser(
        "fetch",
        help="download the paper's dataset from the Hugging Face Hub",
        description=(
            f"Download the Hugging Face dataset {REPO_ID} (5 sessions of a carpet floor with "
            "motion-capture poses, camera files and vocabulary.bow) into DEST, check its layout "
            "and list its sessions. Rerunning resumes an interrupted download; with every "
            "file present it works offline."
        ),
    )
    parser.add_argument("dest", metavar="DEST", help="download directory")
    parser.add_argument(
        "--revision",
        default=DATASET_REVISION,
        help="branch, tag or 40-hex commit of the dataset repository (default: %(default)s)",
    )
    parser.add_argument(
        "--endpoint", help="Hub URL (default: HF_ENDPOINT or https://huggingface.co)"
    )
    parser.add_argument(
        "--sessions",
        type=_session_list,
        help="comma-separated session numbers to download, e.g. 0,1 (default: all)",
    )
    parser.add_argument(
        "--verify", action="store_true", help="decode every image afterwards to check it"
    )
    parser.add_argument(
        "--synthetic",
        action="store_true",
        help="write the paper-preset synthetic dataset (seed 0) instead of downloading",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Fetch (or synthesise) the dataset, then print its sessions and frame counts."""
    from gtslam.fetch import fetch_dataset

    if args.synthetic:
        if args.endpoint or args.sessions or args.revision != DATASET_REVISION:
            log.error("--synthetic downloads nothing; drop --revision, --endpoint and --sessions")
            return 2
        from gtslam.outputs import OutputFolder
        from gtslam.synthetic import generate_dataset

        OutputFolder(args.dest, "dataset", overwrite=False, hint=None)  # refuse before work
        dataset = generate_dataset(args.dest, preset="paper", seed=0)
    else:
        dataset = fetch_dataset(
            args.dest, revision=args.revision, endpoint=args.endpoint, sessions=args.sessions
        )
    if args.verify:
        dataset.verify()
    echo(dataset.summary())
    return 0


def _session_list(text: str) -> list[int]:
    try:
        sessions = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers like 0,1,2, got {text!r}") from None
    if any(number < 0 for number in sessions):
        raise argparse.ArgumentTypeError(f"session numbers must be >= 0, got {text!r}")
    return sessions
