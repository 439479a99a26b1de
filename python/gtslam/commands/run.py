"""``gtslam run DATASET --method M --out DIR``: run one SLAM method over every session.

Feeds the sessions as the paper's driver does (docs/method.md §6.1): a ground-truth prior on each
session's first frame, and a snapshot of each session's estimates when it ends. Writes
``poses.csv`` (the snapshots), ``poses_final.csv`` (after the last session), ``poses_s{K}.tum``
per session, ``loops.csv``, ``times.csv``, ``frames.csv`` (each frame's odometry outcome,
fallbacks included) and ``config.toml`` to DIR, a new folder (or, with ``--overwrite``, a
previous ``gtslam run`` output, replaced whole), and prints a one-line summary.

``--sessions 0,1`` feeds only those sessions, in that order; ``--map MAP.db`` keeps the map in
a file (:mod:`gtslam.mapstore`) and continues it on the next run, so ``--sessions 0,1 --map
m.db`` then ``--sessions 2 --map m.db`` ends with the poses of ``--sessions 0,1,2``;
``--resume`` continues a map with the chosen sessions it does not hold yet, its unfinished
last session first (the same command again after a crash); ``--commit-every N`` writes the
map's frames N per transaction (a kill loses at most the N - 1 buffered frames and the frame
in flight; the next run continues from the first unstored one).
"""

from __future__ import annotations

import argparse
import logging
from typing import TYPE_CHECKING

from gtslam.methods import METHODS

if TYPE_CHECKING:
    from collections.abc import Sequence

    from gtslam.config import Config
    from gtslam.dataset import Dataset
    from gtslam.place import Vocabulary
    from gtslam.runner import RunResult

log = logging.getLogger(__name__)

#: :data:`gtslam.config.PROFILES`, listed here so that building the parser imports nothing
#: heavy (a test checks that they agree); the methods come from :data:`gtslam.methods.METHODS`.
PROFILE_CHOICES = ("default", "paper")
#: :data:`gtslam.config.PRIOR_MODES`, for the same reason.
PRIOR_CHOICES = ("auto", "every", "first", "none")


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="run one SLAM method over a dataset's sessions",
        description=(
            "Run a SLAM method over every session of DATASET (by default with a ground-truth "
            "prior on each session's first frame, see --priors), and write the estimates, "
            "loop-closure candidates, timings and configuration to OUT. Precedence: explicit "
            "flags > --config > --profile."
        ),
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset directory")
    parser.add_argument("--method", choices=tuple(METHODS), help="the method (or from --config)")
    parser.add_argument(
        "--profile", choices=PROFILE_CHOICES, help="parameter profile (default: default)"
    )
    parser.add_argument("--backend", choices=("isam2", "batch"), help="override the back end")
    add_priors_option(parser)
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
        type=session_list,
        metavar="K,L,...",
        help="feed only these dataset sessions, in this order (default: all)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="with --map: feed only the chosen sessions the map does not hold yet, its "
        "unfinished last session first (rerun the same command after a crash)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    add_camera_options(parser)
    add_output_options(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def add_camera_options(parser: argparse.ArgumentParser) -> None:
    """``--camera`` and ``--mount``: a calibration instead of the dataset's camera files."""
    parser.add_argument(
        "--camera",
        metavar="FILE",
        help="the camera's calibration instead of the dataset's camera files: a ROS "
        "camera_info YAML, an OpenCV FileStorage YAML/XML, or a folder holding "
        "camera_matrix.txt [camera_pose.txt] [camera_distortion.txt]; its image size must be "
        "the images'",
    )
    parser.add_argument(
        "--mount",
        metavar="X,Y,Z,ROLL,PITCH,YAW",
        help="the camera's mounting: its optical frame in the robot frame (m, deg; rotation "
        "Rz(yaw) Ry(pitch) Rx(roll)), over the calibration's mount block and the dataset's "
        "camera_pose.txt; straight down, image top forward: 0,0,H,180,0,-90",
    )


def open_dataset(args: argparse.Namespace) -> Dataset:
    """The dataset of ``args.dataset`` with the camera of ``--camera`` / ``--mount``, if
    given."""
    from gtslam.calibration import parse_mount, read_calibration
    from gtslam.dataset import Dataset
    from gtslam.errors import ConfigError

    mounting = None
    if args.mount is not None:
        try:
            mounting = parse_mount(args.mount)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    calibration = None if args.camera is None else read_calibration(args.camera, mounting is None)
    return Dataset.open(
        args.dataset, allow_outside=args.allow_outside, calibration=calibration, mounting=mounting
    )


def add_priors_option(parser: argparse.ArgumentParser) -> None:
    """``--priors``, shared by ``run`` and ``evaluate``."""
    parser.add_argument(
        "--priors",
        choices=PRIOR_CHOICES,
        help="which sessions start at their ground truth: every session's first frame (the "
        "paper's protocol), only the first session's (later sessions float until place "
        "recognition and verified loops place them: how a robot really runs), or none (the "
        "first frame is the origin; accuracy is scored after one SE(2) alignment); auto "
        "(the default, or session.priors of --config): every with ground truth, else first",
    )


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--overwrite`` and ``--allow-outside``, shared by the commands that read a dataset and
    write a folder."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous output of this command in the output directory (a folder "
        "holding other files is refused all the same)",
    )
    parser.add_argument(
        "--allow-outside",
        action="store_true",
        help="read files the dataset names outside its folder (absolute image paths, '..', "
        "symbolic links leading out); refused by default",
    )


def run(args: argparse.Namespace) -> int:
    """Run the method and write its outputs."""
    from pathlib import Path
    from time import perf_counter

    from gtslam.commands import echo
    from gtslam.driver import dataset_sources, resolve_priors
    from gtslam.outputs import OutputFolder
    from gtslam.runner import run_dataset, write_outputs

    start = perf_counter()
    config = resolve_config(args)
    if config is None:
        return 2
    for needed, flag in ((args.commit_every != 1, "--commit-every"), (args.resume, "--resume")):
        if needed and args.map is None:
            log.error("%s needs --map", flag)
            return 2
    if args.vocabulary is not None and not config.policy.closes_loops:
        log.error(
            "--vocabulary is not used by the %s method (it closes no loops); drop it",
            config.method,
        )
        return 2
    output = OutputFolder(args.out, "run", args.overwrite, "--overwrite")
    dataset = open_dataset(args)
    config = config.with_priors(
        resolve_priors(config.session.priors, dataset_sources(dataset.sessions))
    )
    continuing = args.map is not None and Path(args.map).exists()
    sessions = args.sessions
    if continuing:
        if args.vocabulary is not None:
            log.error(
                "--vocabulary cannot change the vocabulary of a map that exists (%s keeps its "
                "own); drop --vocabulary, or start a new map with another --map path",
                args.map,
            )
            return 2
        sessions = continuation(args.map, config, dataset, sessions, args.resume)
    vocabulary = None if continuing else _vocabulary(args, dataset, config)
    result = run_dataset(
        dataset,
        config,
        vocabulary,
        progress=not args.no_progress,
        sessions=sessions,
        map_path=args.map,
        commit_every=args.commit_every,
    )
    with output as folder:
        write_outputs(folder, result)
    log.info("wrote %s run of %s to %s", config.method, dataset.root, output.path)
    echo(summary(result, perf_counter() - start))
    return 0


def continuation(
    map_path: str, config: Config, dataset: Dataset, sessions: Sequence[int] | None, resume: bool
) -> list[int]:
    """The sessions to feed to the existing map ``map_path`` (in order): ``sessions`` (default:
    the dataset's), or with ``resume`` those of them the map does not hold yet, its unfinished
    last session first.

    Raises
    ------
    MapError
        The map was made with other settings (naming each), or (without ``resume``) holds one
        of the sessions; the message says which sessions it holds and how to continue.
    """
    from gtslam.errors import MapError
    from gtslam.mapstore import MapStore

    store = MapStore.open(map_path, readonly=True)
    try:
        held, made_with = store.session_frames(), store.config
    finally:
        store.close()
    differences = made_with.differences(config, "in the map", "here")
    if differences:
        raise MapError(
            f"{map_path} was made with other settings than this run's ({differences}); continue it "
            "with the --method, --profile, --backend, --priors and --config that made it, or "
            "start a new map with another --map path"
        )
    chosen = list(sessions) if sessions is not None else [s.session for s in dataset.sessions]
    if not held:
        return chosen
    last = next(reversed(held))
    length = {s.session: len(s) for s in dataset.sessions}
    unfinished = held[last] < length.get(last, 0)
    if resume:
        todo = [n for n in chosen if n not in held]
        return [last, *todo] if unfinished and last in chosen else todo
    mapped = [n for n in chosen if n in held and not (n == last and n == chosen[0])]
    if not mapped:
        return chosen
    described = ", ".join(
        f"{n} ({held[n]} of {length[n]} frames)" if n in length else f"{n} ({held[n]} frames)"
        for n in held
    )
    todo = [n for n in chosen if n not in held]
    resumed = f"session {last} from frame {held[last]}" if unfinished else ""
    plan = ", then ".join(part for part in (resumed, ", ".join(map(str, todo))) if part)
    raise MapError(
        f"session {mapped[0]} is already in map {map_path}, which holds sessions {described}; "
        f"continue with --resume ({'maps ' + plan if plan else 'nothing is left to map'}), or "
        "choose sessions it does not hold with --sessions"
    )


def summary(result: RunResult, seconds: float) -> str:
    """The one-line summary of a run: frames and how many are on the map, odometry fallbacks,
    fragments (pieces of trajectory that odometry does not join: each session's first part
    and every part started since), loop candidates accepted and rejected, time; and, for a
    method without loops, that its later fragments can never join the map."""
    frames = result.frames
    sessions = len({record.session for record in frames})
    located = sum(result.located())
    fallbacks = sum(record.odometry == "fallback" for record in frames)
    fragments = sum(
        record.odometry in ("first", "boundary-skipped", "fragment") for record in frames
    )
    accepted = sum(loop.accepted for loop in result.loops)
    line = (
        f"{len(frames)} frames in {sessions} sessions, {located} on the map, {fallbacks} "
        f"odometry fallbacks, {fragments} fragments, loops {accepted} accepted / "
        f"{len(result.loops) - accepted} rejected, {seconds:.1f} s"
    )
    if located < len(frames) and result.config.policy.loop_scope == "none":
        line += f"; {len(frames) - located} frames in fragments that cannot attach (no loops)"
    return line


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
    if getattr(args, "priors", None) is not None:
        config = config.with_priors(args.priors)
    return config


def session_list(text: str) -> list[int]:
    """Distinct session numbers ``K,L,...`` in 0..2^63 - 1, in the given order (argparse
    type)."""
    try:
        numbers = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated session numbers, got {text!r}"
        ) from None
    if any(not 0 <= n < 2**63 for n in numbers):
        raise argparse.ArgumentTypeError(f"session numbers must be in 0..2^63 - 1, got {text!r}")
    if len(set(numbers)) != len(numbers):
        raise argparse.ArgumentTypeError(f"session numbers must be distinct, got {text!r}")
    return numbers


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
    from gtslam.config import read_toml

    return set(read_toml(path))


def _vocabulary(args: argparse.Namespace, dataset: Dataset, config: Config) -> Vocabulary | None:
    """The vocabulary of the run: ``--vocabulary``, the dataset's, or one trained now."""
    from gtslam.runner import dataset_vocabulary

    return dataset_vocabulary(dataset, config, args.vocabulary, progress=not args.no_progress)
