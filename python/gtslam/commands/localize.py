"""``gtslam localize MAP.db DATASET --out DIR``: localise a dataset's frames, or those of
videos, image folders and bags (docs/method.md §12), on a stored map without changing it
(:mod:`gtslam.localizing`, docs/method.md §10.5)."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands.run import (
    add_camera_options,
    add_input_options,
    add_output_options,
    session_list,
)

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``localize`` subcommand."""
    parser = subparsers.add_parser(
        "localize",
        help="localise a dataset's (or a recording's) frames on a stored map, read only",
        description=(
            "Open MAP.db read only and localise every frame of the chosen sessions of DATASET, "
            "or of the INPUTs (videos, image folders, bags, as gtslam run reads them; the "
            "map's camera unless --camera or a bag's CameraInfo says otherwise), on it: place "
            "recognition and verified fits, an answer only where enough fits agree. Writes "
            "localized.csv (one row per frame, nan where unknown, the error against the "
            "ground truth where there is one) and summary.json to OUT, and prints the rates: "
            "localised, within 2 cm, wrong by more than 10 cm."
        ),
    )
    parser.add_argument("map", metavar="MAP.db", help="the map file (never changed)")
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="DATASET | INPUT",
        help="a dataset directory, or videos, image folders and bags",
    )
    parser.add_argument(
        "--sessions",
        type=session_list,
        metavar="K,L,...",
        help="localise only these dataset sessions (default: all)",
    )
    parser.add_argument(
        "--track",
        action="store_true",
        help="start each frame from the previous frame's answer when there is one (default: "
        "every call global)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    add_camera_options(parser)
    add_input_options(parser)
    add_output_options(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Localise and write the outputs."""
    from pathlib import Path

    from gtslam.commands import echo
    from gtslam.commands.run import open_sources, read_map
    from gtslam.errors import MapError
    from gtslam.localizing import localize_sources, write_localized
    from gtslam.outputs import OutputFolder

    if not Path(args.map).is_file():
        raise MapError(f"{args.map} is not a map file (make one with gtslam run --map)")
    output = OutputFolder(args.out, "localize", args.overwrite, "--overwrite")
    opened = open_sources(args, 0, read_map(args.map).camera)
    sources = opened.chosen(args.sessions)
    result = localize_sources(args.map, sources, opened.camera, args.track, not args.no_progress)
    with output as folder:
        write_localized(folder, result)
    numbers = result.summary()
    frames = max(int(numbers["frames"]), 1)
    scored = (
        f"{100 * float(numbers['within_2cm_fraction']):.1f} % within 2 cm, "
        f"{numbers['wrong_over_10cm']} wrong by more than 10 cm"
        if numbers["with_truth"]
        else "no ground truth to score them"
    )
    echo(
        f"localised {numbers['localized']} of {numbers['frames']} frames "
        f"({100 * int(numbers['localized']) / frames:.1f} %): {scored}; "
        f"{1e3 * float(numbers['median_call_s']):.1f} ms per frame "
        f"({float(numbers['median_call_s']) / float(numbers['median_observe_s']):.2f}x its "
        f"observation); wrote {output.path}"
    )
    return 0
