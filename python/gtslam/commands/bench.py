"""``gtslam bench``: the long-run benchmark (per-frame cost against map size, issue 7)."""

from __future__ import annotations

import argparse
import logging

from gtslam.commands.run import PROFILE_CHOICES, positive
from gtslam.commands.synth import PRESET_CHOICES
from gtslam.methods import METHODS

log = logging.getLogger(__name__)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``bench`` subcommand."""
    parser = subparsers.add_parser(
        "bench",
        help="long-run benchmark: per-frame cost, memory and accuracy as the map grows",
        description=(
            "Render a long multi-session run on the fly (never cached to disk) and feed it to "
            "one Slam, recording every frame's time per stage, the bare ORB cost of the same "
            "images, resident memory and accuracy; then feed the default and the paper profile "
            "(batch back end, the authors' behaviour) the same paper-sized run. Writes "
            "bench.json, bench.md (the targets, met or not), CSVs and figures to OUT."
        ),
    )
    parser.add_argument("--frames", type=int, default=10_000, help="long-run frames (0: skip)")
    parser.add_argument("--sessions", type=positive, default=20, help="long-run sessions (20)")
    parser.add_argument(
        "--compare-frames",
        type=int,
        default=1200,
        help="frames of the profile comparison, in 5 sessions (0: skip; default 1200)",
    )
    parser.add_argument("--preset", choices=PRESET_CHOICES, default="paper", help="floor, camera")
    parser.add_argument("--method", choices=tuple(METHODS), default="kld", help="long-run method")
    parser.add_argument("--profile", choices=PROFILE_CHOICES, default="default", help="its profile")
    parser.add_argument(
        "--final-coverage", type=float, default=0.4, help="tape cover in the last session (0.4)"
    )
    parser.add_argument("--seed", type=int, default=0, help="scene seed (default: 0)")
    parser.add_argument(
        "--orb-every", type=positive, default=5, help="time bare ORB every Nth frame"
    )
    parser.add_argument("--window", type=positive, default=500, help="frames per window")
    parser.add_argument("--map", metavar="MAP.db", help="also write the long run to this map file")
    parser.add_argument(
        "--out",
        default="gtslam-bench",
        help="output directory (a previous bench output there is replaced; other files are "
        "refused)",
    )
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the long run and the comparison, write the outputs, print the targets."""
    from gtslam.config import Config
    from gtslam.longrun import LongRunScenario, run_comparison, run_long, summarise
    from gtslam.longrun.measure import train_vocabulary
    from gtslam.longrun.report import markdown, write_outputs
    from gtslam.outputs import OutputFolder

    if args.frames == 0 and args.compare_frames == 0:
        log.error("nothing to do: --frames and --compare-frames are both 0")
        return 2
    try:
        long_scenario = (
            LongRunScenario(args.frames, args.sessions, args.preset, args.final_coverage, args.seed)
            if args.frames
            else None
        )
        compare_scenario = (
            LongRunScenario(args.compare_frames, 5, args.preset, args.final_coverage, args.seed)
            if args.compare_frames
            else None
        )
    except ValueError as error:
        log.error("%s", error)
        return 2
    output = OutputFolder(args.out, "bench", overwrite=True)  # refuse a foreign folder before work
    config = Config.for_profile(args.profile, args.method)
    scenario = long_scenario or compare_scenario
    assert scenario is not None
    log.info("training the vocabulary on frames of another floor")
    vocabulary = train_vocabulary(scenario, config)
    progress = not args.no_progress
    long = (
        None
        if long_scenario is None
        else run_long(long_scenario, config, vocabulary, args.orb_every, args.map, progress)
    )
    comparison = None
    if compare_scenario is not None:
        configs = {"default": Config.default(args.method), "paper": Config.paper(args.method)}
        comparison = run_comparison(compare_scenario, configs, vocabulary, progress)
    document = summarise(long, comparison, args.window)
    with output as folder:
        write_outputs(folder, document, long, comparison)
    print(markdown(document), end="")
    log.info("wrote %s", output.path / "bench.md")
    missed = [name for name, t in document["targets"].items() if not t["met"]]
    return 1 if args.check and missed else 0
