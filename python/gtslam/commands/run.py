"""``gtslam run DATASET --method M --out DIR``: run one SLAM method over every session; or
``gtslam run INPUT [INPUT ...]`` over videos, image folders and bags, one session each
(:mod:`gtslam.inputs`, docs/method.md §12), without ground truth.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gtslam.methods import METHODS

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import NDArray

    from gtslam.calibration import Calibration
    from gtslam.camera import Camera
    from gtslam.config import Config
    from gtslam.dataset import Dataset
    from gtslam.driver import SessionSource
    from gtslam.inputs import InputOptions, InputSession
    from gtslam.place import Vocabulary
    from gtslam.runner import RunResult
    from gtslam.view import RerunObserver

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
        help="run one SLAM method over a dataset's sessions, or over videos, image folders "
        "and bags",
        description=(
            "Run a SLAM method over every session of DATASET (by default with a ground-truth "
            "prior on each session's first frame, see --priors), or over INPUTs (videos, image "
            "folders, ROS 1 or 2 bags: one session each, numbered 0, 1, ... in the order given, "
            "after the sessions of an existing --map; no ground truth: the first frame is the "
            "origin), and write the estimates, loop-closure candidates, timings and "
            "configuration to OUT. Precedence: explicit flags > --config > --profile."
        ),
    )
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="DATASET | INPUT",
        help="a dataset directory in the authors' layout, or one or more videos, image "
        "folders and bags",
    )
    parser.add_argument("--method", choices=tuple(METHODS), help="the method (or from --config)")
    parser.add_argument(
        "--profile", choices=PROFILE_CHOICES, help="parameter profile (default: default)"
    )
    parser.add_argument("--backend", choices=("isam2", "batch"), help="override the back end")
    add_priors_option(parser)
    add_wheel_option(parser)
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
    add_input_options(parser)
    add_output_options(parser)
    add_view_options(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def add_view_options(parser: argparse.ArgumentParser) -> None:
    """``--view`` and ``--rerun FILE.rrd`` (the live view, ``gtslam[view]``)."""
    group = parser.add_argument_group("live view (needs gtslam[view])")
    group.add_argument(
        "--view", action="store_true", help="watch the map grow in a rerun viewer spawned for it"
    )
    group.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        help="record the live view to this file (open it later with: rerun FILE.rrd); an "
        "existing file is replaced only with --overwrite",
    )


def add_input_options(parser: argparse.ArgumentParser) -> None:
    """The options of videos, image folders and bags (:class:`gtslam.inputs.InputOptions`)."""
    group = parser.add_argument_group("videos, image folders and bags")
    group.add_argument(
        "--stride", type=positive, default=1, metavar="N", help="use every Nth frame (default 1)"
    )
    group.add_argument(
        "--start", type=non_negative, default=0, metavar="F", help="first frame used (default 0)"
    )
    group.add_argument(
        "--end", type=positive, metavar="F", help="use the frames before frame F (default: all)"
    )
    group.add_argument(
        "--first-session",
        type=non_negative,
        metavar="K",
        help="the session number of the first input (default: 0, or after the sessions of an "
        "existing --map; with --resume, 0: the numbers of the same command again)",
    )
    group.add_argument(
        "--image-topic", metavar="TOPIC", help="a bag's image topic (default: its only one)"
    )
    group.add_argument(
        "--odom-topic",
        metavar="TOPIC",
        help="a bag's nav_msgs/Odometry topic (default: its only one, if any)",
    )
    group.add_argument(
        "--base-frame",
        default="base_link",
        metavar="FRAME",
        help="the robot frame /tf_static mounts the camera on (default base_link)",
    )


def input_options(args: argparse.Namespace) -> InputOptions:
    """The :class:`InputOptions` of ``args``; :class:`ConfigError` for inconsistent ones."""
    from gtslam.errors import ConfigError
    from gtslam.inputs import InputOptions

    try:
        return InputOptions(
            args.stride, args.start, args.end, args.image_topic, args.odom_topic, args.base_frame
        )
    except ValueError as error:
        raise ConfigError(f"--start/--end/--stride: {error}") from None


def input_flags(args: argparse.Namespace) -> list[str]:
    """The input options of ``args`` that differ from their defaults (a dataset takes none)."""
    defaults: dict[str, object] = {"stride": 1, "start": 0, "end": None, "image_topic": None}
    defaults |= {"first_session": None}
    defaults |= {"odom_topic": None, "base_frame": "base_link"}
    return [
        "--" + name.replace("_", "-")
        for name, default in defaults.items()
        if getattr(args, name) != default
    ]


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


def camera_options(args: argparse.Namespace) -> tuple[Calibration | None, NDArray[Any] | None]:
    """The calibration of ``--camera`` and the mounting of ``--mount`` (each ``None`` when not
    given)."""
    from gtslam.calibration import parse_mount, read_calibration
    from gtslam.errors import ConfigError

    mounting = None
    if args.mount is not None:
        try:
            mounting = parse_mount(args.mount)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    calibration = None if args.camera is None else read_calibration(args.camera, mounting is None)
    return calibration, mounting


def open_dataset(args: argparse.Namespace, path: str) -> Dataset:
    """The dataset at ``path`` with the camera of ``--camera`` / ``--mount``, if given."""
    from gtslam.dataset import Dataset

    calibration, mounting = camera_options(args)
    return Dataset.open(
        path, allow_outside=args.allow_outside, calibration=calibration, mounting=mounting
    )


@dataclass(frozen=True, slots=True, eq=False)
class RunSources:
    """What a run feeds: every session its input offers (``available``, in order), the camera,
    the dataset when the input is one, and the inputs otherwise."""

    available: list[SessionSource]
    camera: Camera
    dataset: Dataset | None
    inputs: list[InputSession]

    def chosen(self, sessions: Sequence[int] | None) -> list[SessionSource]:
        """The sessions numbered ``sessions`` (``--sessions``), in that order (default: all);
        :class:`DatasetError` for a number there is not."""
        from gtslam.errors import DatasetError

        if sessions is None:
            return self.available
        by_number = {source.session: source for source in self.available}
        unknown = sorted(set(sessions) - set(by_number))
        if unknown:
            where = self.dataset.root if self.dataset else "the inputs"
            raise DatasetError(f"{where} has no session {unknown} (it has {sorted(by_number)})")
        return [by_number[number] for number in sessions]


def open_sources(
    args: argparse.Namespace, first_session: int, default_camera: Camera | None = None
) -> RunSources:
    """The sessions of the run's positional inputs: one dataset, or videos, image folders and
    bags numbered from ``first_session`` (seen through ``default_camera``, e.g. a map's, when
    neither ``--camera`` nor the inputs give a calibration).

    Raises
    ------
    ConfigError
        A dataset among other inputs, dataset options with inputs or input options with a
        dataset.
    DatasetError
        As :meth:`Dataset.open`, :func:`gtslam.inputs.open_input` and
        :func:`gtslam.inputs.input_camera` say.
    """
    from gtslam.driver import dataset_sources
    from gtslam.errors import ConfigError
    from gtslam.inputs import input_camera, input_kind, open_inputs

    kinds = [input_kind(path) for path in args.inputs]
    if "dataset" in kinds:
        if len(kinds) > 1:
            raise ConfigError(
                "a dataset in the authors' layout is a run's only input; give videos, image "
                "folders and bags (one session each) without it"
            )
        flags = input_flags(args)
        if flags:
            raise ConfigError(
                f"{', '.join(flags)}: for videos, image folders and bags, not a dataset (choose "
                "a dataset's sessions with --sessions)"
            )
        dataset = open_dataset(args, args.inputs[0])
        return RunSources(list(dataset_sources(dataset.sessions)), dataset.camera, dataset, [])
    if args.sessions is not None:
        raise ConfigError(
            "--sessions chooses a dataset's sessions; videos, image folders and bags are the "
            "sessions given, in order (give only those to feed)"
        )
    inputs = open_inputs(args.inputs, input_options(args), first_session)
    calibration, mounting = camera_options(args)
    camera = input_camera(inputs, calibration, mounting, default_camera)
    return RunSources(list(inputs), camera, None, inputs)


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


def add_wheel_option(parser: argparse.ArgumentParser) -> None:
    """``--no-wheel-odometry``, shared by ``run`` and ``evaluate``."""
    parser.add_argument(
        "--no-wheel-odometry",
        action="store_true",
        help="ignore the wheel odometry of the input (path{K}_odometry.txt, a bag's "
        "nav_msgs/Odometry); the paper profile always does",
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
    add_allow_outside(parser)


def add_allow_outside(parser: argparse.ArgumentParser) -> None:
    """``--allow-outside``, shared by the commands that read a dataset."""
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
    from gtslam.driver import resolve_priors
    from gtslam.errors import ConfigError
    from gtslam.inputs.outputs import write_input_outputs
    from gtslam.outputs import OutputFolder
    from gtslam.runner import run_sources, write_outputs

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
    stored = read_map(args.map) if args.map is not None and Path(args.map).exists() else None
    held = None if stored is None else stored.sessions
    first_input = args.first_session
    if first_input is None:
        first_input = 0 if held is None or args.resume or not held else max(held) + 1
    opened = open_sources(args, first_input, None if stored is None else stored.camera)
    if opened.inputs and held and args.resume:
        numbers = [source.session for source in opened.inputs]
        last = max(held)
        if not numbers[0] <= last <= numbers[-1]:
            raise ConfigError(
                f"--resume numbers the inputs {numbers[0]}..{numbers[-1]}, which does not "
                f"include the map's last session {last} ({held[last]} frames); give the "
                "inputs of the interrupted run in its order, or say which session the first "
                f"input is with --first-session (e.g. --first-session {last} to continue "
                f"session {last} with it)"
            )
    config = config.with_priors(resolve_priors(config.session.priors, opened.available))
    sources = opened.chosen(args.sessions)
    if held is not None:
        if args.vocabulary is not None:
            log.error(
                "--vocabulary cannot change the vocabulary of a map that exists (%s keeps its "
                "own); drop --vocabulary, or start a new map with another --map path",
                args.map,
            )
            return 2
        assert stored is not None
        sources = continuation(stored, config, opened.available, sources, args.resume)
    vocabulary = None if held is not None else _vocabulary(args, opened, config)
    observer = open_view(args, opened.camera, opened.dataset)
    try:
        result = run_sources(
            sources,
            opened.camera,
            config,
            vocabulary,
            progress=not args.no_progress,
            map_path=args.map,
            commit_every=args.commit_every,
            observer=observer,
        )
    finally:
        if observer is not None:
            observer.close()
            log.info(
                "live view: %.1f ms per frame (%d frames)",
                1e3 * observer.seconds / max(observer.frames, 1),
                observer.frames,
            )
    with output as folder:
        write_outputs(folder, result)
        if opened.inputs:
            write_input_outputs(folder, result, opened.inputs)
    where = opened.dataset.root if opened.dataset else ", ".join(args.inputs)
    log.info("wrote %s run of %s to %s", config.method, where, output.path)
    echo(summary(result, perf_counter() - start))
    return 0


def open_view(
    args: argparse.Namespace, camera: Camera, dataset: Dataset | None
) -> RerunObserver | None:
    """The live view that ``--view`` / ``--rerun`` ask for (``None`` without them), with the
    dataset's ground truth."""
    if not args.view and args.rerun is None:
        return None
    from gtslam.evaluation.rundata import ground_truth
    from gtslam.view import RerunObserver, check_recording_path

    if args.rerun is not None:
        check_recording_path(args.rerun, args.overwrite)
    truth = None if dataset is None else ground_truth(dataset)
    return RerunObserver(camera, spawn=args.view, path=args.rerun, truth=truth)


@dataclass(frozen=True, slots=True, eq=False)
class StoredMap:
    """What a run needs of an existing map file: its ``path``, the frame count of each
    session it holds, the configuration that made it and its camera."""

    path: str
    sessions: dict[int, int]
    config: Config
    camera: Camera


def read_map(map_path: str) -> StoredMap:
    """The :class:`StoredMap` of the map file ``map_path`` (opened read only, once)."""
    from gtslam.mapstore import MapStore

    store = MapStore.open(map_path, readonly=True)
    try:
        return StoredMap(map_path, store.session_frames(), store.config, store.camera)
    finally:
        store.close()


def continuation(
    stored: StoredMap,
    config: Config,
    available: Sequence[SessionSource],
    chosen: Sequence[SessionSource],
    resume: bool,
) -> list[SessionSource]:
    """The sessions to feed to the existing map ``stored`` (in order): ``chosen`` (of the
    input's ``available`` sessions), or with ``resume`` those of them the map does not hold
    yet, its unfinished last session first.

    Raises
    ------
    MapError
        The map was made with other settings (naming each), or (without ``resume``) holds one
        of the sessions; the message says which sessions it holds and how to continue.
    """
    from gtslam.errors import MapError

    map_path, held = stored.path, stored.sessions
    differences = stored.config.differences(config, "in the map", "here")
    if differences:
        raise MapError(
            f"{map_path} was made with other settings than this run's ({differences}); continue it "
            "with the --method, --profile, --backend, --priors and --config that made it, or "
            "start a new map with another --map path"
        )
    if not held:
        return list(chosen)
    last = next(reversed(held))
    length = {s.session: len(s) for s in available}
    unfinished = held[last] < length.get(last, 0)
    numbers = [source.session for source in chosen]
    if resume:
        todo = [s for s in chosen if s.session not in held]
        first = [s for s in chosen if s.session == last]
        return [*first, *todo] if unfinished and first else todo
    mapped = [n for n in numbers if n in held and not (n == last and n == numbers[0])]
    if not mapped:
        return list(chosen)
    described = ", ".join(
        f"{n} ({held[n]} of {length[n]} frames)" if n in length else f"{n} ({held[n]} frames)"
        for n in held
    )
    todo_numbers = [n for n in numbers if n not in held]
    resumed = f"session {last} from frame {held[last]}" if unfinished else ""
    plan = ", then ".join(part for part in (resumed, ", ".join(map(str, todo_numbers))) if part)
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
    fragments = result.fragments()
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
    if getattr(args, "no_wheel_odometry", False):
        config = config.without_wheel_odometry()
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


def non_negative(text: str) -> int:
    """A non-negative integer (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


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


def _vocabulary(args: argparse.Namespace, opened: RunSources, config: Config) -> Vocabulary | None:
    """The vocabulary of the run: ``--vocabulary``, the dataset's, or one trained now from the
    first session."""
    from gtslam.runner import dataset_vocabulary, source_vocabulary

    progress = not args.no_progress
    if opened.dataset is not None:
        return dataset_vocabulary(opened.dataset, config, args.vocabulary, progress=progress)
    return source_vocabulary(opened.available[0], opened.camera, config, args.vocabulary, progress)
