"""``gtslam view MAP.db [--dataset DIR]``: replay a stored map into the rerun viewer, or into
an ``.rrd`` file (:mod:`gtslam.view`, docs/method.md §17; needs ``gtslam[view]``)."""

from __future__ import annotations

import argparse
import logging

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``view`` subcommand."""
    parser = subparsers.add_parser(
        "view",
        help="replay a stored map into the rerun viewer (gtslam[view])",
        description=(
            "Replay MAP.db frame by frame as it was built (each frame's pose, loop candidates "
            "coloured by verdict, odometry inliers, fragments, the texture signal), then its "
            "final estimates, into a rerun viewer spawned for it or, with --rerun, into an "
            ".rrd file. With --dataset (the images the map was built from, found by the "
            "frames' source ids) the images and the ground truth are shown too."
        ),
    )
    parser.add_argument("map", metavar="MAP.db", help="the map file (never changed)")
    parser.add_argument("--dataset", metavar="DIR", help="the dataset the map was built from")
    parser.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        help="record to this file instead of spawning a viewer (add --spawn for both)",
    )
    parser.add_argument("--spawn", action="store_true", help="with --rerun: spawn a viewer as well")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --rerun file")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Replay the map."""
    from gtslam.dataset import Dataset
    from gtslam.view import check_recording_path, close_stream, recording_stream, replay_map

    if args.rerun is not None:
        check_recording_path(args.rerun, args.overwrite)
    dataset = None if args.dataset is None else Dataset.open(args.dataset)
    stream = recording_stream(args.rerun is None or args.spawn, args.rerun)
    try:
        count = replay_map(args.map, stream, dataset, progress=not args.no_progress)
    finally:
        close_stream(stream)
    log.info(
        "replayed %d frames of %s%s", count, args.map, f" to {args.rerun}" if args.rerun else ""
    )
    return 0
