"""``gtslam synth OUT``: render a synthetic multi-session dataset in the authors' layout."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands import echo

log = logging.getLogger(__name__)

#: The presets of :data:`gtslam.synthetic.PRESET_NAMES` and the floor styles of
#: :data:`gtslam.synthetic.floor.FLOOR_STYLES`, listed here so that building the parser does not
#: import OpenCV (a test checks that they agree).
PRESET_CHOICES = (
    "tiny",
    "small",
    "small-printed",
    "tiny-aliased",
    "small-aliased",
    "tiny-distorted",
    "small-distorted",
    "small-fisheye",
    "small-video",
    "paper",
)
FLOOR_CHOICES = ("carpet", "gravel", "grass", "aliased")


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``synth`` subcommand."""
    parser = subparsers.add_parser(
        "synth",
        help="render a synthetic multi-session dataset",
        description=(
            "Render a synthetic multi-session ground-texture dataset into OUT in the authors' "
            "layout: a procedural carpet floor that gains tape between sessions, robot paths "
            "that revisit it, and the downward camera's images with ground-truth poses. "
            "Presets: tiny (320x180, 3 x 12 frames, for tests), small (1266x711, 3 x 40 "
            "frames), small-printed (small, with look-alike printed tape laid before the last "
            "session), tiny-aliased and small-aliased (320x180, 2 x 12 frames; 1266x711, 3 x 50 "
            "frames: a floor that repeats, quilted stone stamps and printed tiles, and a few "
            "steps of about 20 % overlap), tiny-distorted, small-distorted and small-fisheye "
            "(the tiny and small floors through a wide lens that is not rectified: barrel "
            "distortion k1 = -0.3, or a fisheye; camera_distortion.txt says which), small-video "
            "(one pass of 300 frames over the aliased floor at a video's rate), paper "
            "(1266x711, 5 sessions of 225-249 frames on a 5 m x 4 m floor)."
        ),
    )
    parser.add_argument("out", metavar="OUT", help="directory to write")
    parser.add_argument(
        "--preset", choices=PRESET_CHOICES, default="small", help="dataset size (default: small)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="random seed; equal seeds give equal bytes (default: 0)"
    )
    parser.add_argument(
        "--floor",
        choices=FLOOR_CHOICES,
        help="floor: the procedural carpet (the presets' default), a photo quilted from "
        "scikit-image's CC0 gravel or grass (repetitive: a hard case for place recognition), "
        "or the aliased floor of the *-aliased presets",
    )
    parser.add_argument(
        "--rectified",
        action="store_true",
        help="render a distorted preset through the rectified pinhole camera with the same K, "
        "along the same paths on the same floor (the set without distortion, for comparisons)",
    )
    parser.add_argument(
        "--wheel-odometry",
        action="store_true",
        help="also write each session's wheel odometry (path{K}_odometry.txt) from the true "
        "path: per-step noise, a 1-2 %% scale error and occasional slips of 2-5 cm",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a dataset gtslam wrote in OUT (a folder holding other files is refused)",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Render the dataset and print its summary."""
    from gtslam.outputs import OutputFolder
    from gtslam.synthetic import generate_dataset

    OutputFolder(args.out, "dataset", args.overwrite)  # refuse before rendering
    dataset = generate_dataset(
        args.out,
        preset=args.preset,
        seed=args.seed,
        overwrite=args.overwrite,
        progress=not args.no_progress,
        rectified=args.rectified,
        floor=args.floor,
        wheel_odometry=args.wheel_odometry,
    )
    echo(dataset.summary())
    return 0
