"""Feed :class:`gtslam.Slam` instances a long synthetic run and measure every frame.

Frames are rendered one at a time and dropped after use; rendering is never timed. In the long
run a frame's time is the wall time of one pipelined step (:func:`_feed_pipelined`): the
frame's insertion while a worker thread extracts the next frame's features, as
:meth:`Slam.insert_frames` runs; the back end is updated before each insertion returns, so
nothing is pending at the end. The profile comparison inserts frame by frame
(:meth:`Slam.insert_frame` does all of a frame's work), so its time outside ORB is work, not
overlap. On every ``orb_every``-th frame the bare ORB cost (gray conversion plus
``detectAndCompute`` with the same parameters) is timed on the same image, with the worker
idle: the floor no single-threaded pipeline can go below. Beside each wall time the process's
CPU time over the same span (all threads: the work a robot's computer pays) is measured.
"""

from __future__ import annotations

import math
import os
import resource
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from time import perf_counter, process_time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.driver import SourceFrame, first_frame_priors
from gtslam.features import extract_features
from gtslam.longrun.scenario import LongRunScenario
from gtslam.lookahead import quick_switching
from gtslam.place import Vocabulary
from gtslam.slam import Observation, Slam
from gtslam.synthetic.generate import Scene

__all__ = [
    "ComparisonRun",
    "FrameSample",
    "LongRun",
    "ProfileRun",
    "run_comparison",
    "run_long",
    "train_vocabulary",
]

Poses = dict[int, NDArray[np.float64]]
_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


@dataclass(frozen=True, slots=True)
class FrameSample:
    """One frame's measurements: ``total_s`` the frame's wall time (in the long run its
    pipelined window, see :func:`_feed_pipelined`), seconds per stage (``features_s`` ran on the
    worker thread in the previous window, except for a session's first frame), the bare ORB
    seconds on the same image (NaN when not sampled), the resident memory after it, and the
    *work*: ``work_s`` the CPU time of all the process's threads over the same span as
    ``total_s``, ``orb_work_s`` the bare ORB's (OpenCV may use more than one thread); the
    frame's ``guided`` matches and ``guided_fallbacks`` (:class:`~gtslam.records.StageTimes`)."""

    frame: int
    session: int
    total_s: float
    features_s: float
    match_s: float
    place_s: float
    estimate_s: float
    backend_s: float
    orb_s: float
    rss_bytes: int
    work_s: float = math.nan
    orb_work_s: float = math.nan
    guided: int = 0
    guided_fallbacks: int = 0


#: The stage columns of :class:`FrameSample`, in pipeline order.
STAGES = ("features_s", "match_s", "place_s", "estimate_s", "backend_s")


@dataclass(slots=True)
class ProfileRun:
    """What one :class:`Slam` did over a run: per-frame samples, each session's estimates at
    its end (the paper's metric), the final graph's and the accepted loop closures."""

    name: str
    config: Config
    samples: list[FrameSample] = field(default_factory=list)
    snapshots: Poses = field(default_factory=dict)
    final: Poses = field(default_factory=dict)
    loops_accepted: int = 0


@dataclass(slots=True)
class LongRun:
    """A long run of one configuration; ``peak_rss_bytes`` is the process's peak resident
    memory at its end and ``map_path`` the map file written (``None``: in memory only)."""

    scenario: LongRunScenario
    run: ProfileRun
    truth: Poses
    peak_rss_bytes: int
    map_path: str | None


@dataclass(slots=True)
class ComparisonRun:
    """Several configurations fed the same frames (``runs``) with the ground truth."""

    scenario: LongRunScenario
    runs: list[ProfileRun]
    truth: Poses


def _rss_bytes() -> int:
    """Current resident memory of this process (Linux ``/proc``; else the peak so far)."""
    try:
        with open("/proc/self/statm", "rb") as statm:
            return int(statm.read().split()[1]) * _PAGE_BYTES
    except OSError:
        return _peak_rss_bytes()


def _peak_rss_bytes() -> int:
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def train_vocabulary(scenario: LongRunScenario, config: Config, images: int = 60) -> Vocabulary:
    """A vocabulary trained on ``images`` frames of a different floor of the same kind (seed
    ``scenario.seed + 1``), as a robot would ship with one: the run itself never trains."""
    other = LongRunScenario(
        frames=max(images, 2), sessions=1, preset=scenario.preset, seed=scenario.seed + 1
    ).scene()
    descriptors = [
        extract_features(image, other.camera, config.orb).descriptors
        for image, _ in other.frames(0)
    ]
    settings = config.vocabulary
    return Vocabulary.train(descriptors, settings.k, settings.levels, settings.seed)


@dataclass(frozen=True, slots=True)
class _Span:
    """Wall time and the process's CPU time (all threads) since it was made."""

    wall: float = field(default_factory=perf_counter)
    cpu: float = field(default_factory=process_time)

    def seconds(self) -> tuple[float, float]:
        return perf_counter() - self.wall, process_time() - self.cpu


_NOT_SAMPLED = (math.nan, math.nan)


def _sample(
    slam: Slam,
    frame_id: int,
    frame: int,
    session: int,
    span: _Span,
    orb: tuple[float, float],
) -> FrameSample:
    total_s, work_s = span.seconds()
    t = slam.frame(frame_id).times
    return FrameSample(
        frame,
        session,
        total_s,
        t.features_s,
        t.match_s,
        t.place_s,
        t.estimate_s,
        t.backend_s,
        orb[0],
        _rss_bytes(),
        work_s,
        orb[1],
        t.guided,
        t.guided_fallbacks,
    )


def scene_frames(scene: Scene, session: int) -> Iterator[SourceFrame]:
    """``session`` of ``scene`` as a frame source, rendered one frame at a time."""
    for position, (image, pose) in enumerate(scene.frames(session)):
        yield SourceFrame(image, pose, None, (session, position))


def _bare_orb(orb: Any, image: NDArray[np.uint8]) -> tuple[float, float]:
    """The bare ORB's wall and CPU seconds on ``image``."""
    span = _Span()
    orb.detectAndCompute(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None)
    return span.seconds()


def _finish(slams: Sequence[Slam], runs: Sequence[ProfileRun]) -> None:
    for slam, run in zip(slams, runs, strict=True):
        run.final = slam.poses()
        run.loops_accepted = sum(loop.accepted for loop in slam.loop_closures())


def _feed(
    scene: Scene,
    slams: Sequence[Slam],
    runs: Sequence[ProfileRun],
    orb_every: int,
    bar: Any,
) -> Poses:
    """Render every frame of ``scene`` once and insert it into each Slam frame by frame (all
    of a frame's work in :meth:`Slam.insert_frame`); returns the truth."""
    orb = runs[0].config.orb.create()
    truth: Poses = {}
    frame = 0
    for session in range(len(scene.preset.frames)):
        for slam in slams:
            slam.new_session(session)
        poses = []
        for position, source in enumerate(scene_frames(scene, session)):
            image = source.load()
            poses.append(source.truth)
            bare = _bare_orb(orb, image) if frame % orb_every == 0 else _NOT_SAMPLED
            prior = first_frame_priors(position, source)
            for slam, run in zip(slams, runs, strict=True):
                span = _Span()
                frame_id = slam.insert_frame(image, prior=prior)
                run.samples.append(_sample(slam, frame_id, frame, session, span, bare))
            frame += 1
            if bar is not None:
                bar.update()
        truth[session] = np.array(poses, dtype=np.float64)
        for slam, run in zip(slams, runs, strict=True):
            run.snapshots[session] = slam.poses()[session]
    _finish(slams, runs)
    return truth


def _feed_pipelined(scene: Scene, slam: Slam, run: ProfileRun, orb_every: int, bar: Any) -> Poses:
    """Like :func:`_feed` for one Slam, with the next frame's :meth:`Slam.observe` (ORB) on a
    worker thread while the current frame is inserted, as :meth:`Slam.insert_frames` does.

    Frame ``i``'s time is one window: it starts after frame ``i + 1`` is rendered, covers the
    insertion of frame ``i`` and the worker's observation of frame ``i + 1`` (and, for a
    session's first frame, its own observation), and ends when both are done. The worker is
    idle outside the windows, so the windows add up to all the work and none of it hides
    behind rendering. (It does not call :meth:`Slam.insert_frames`, which would read, and so
    render, the next frame between two insertions: inside the timing.)
    """
    orb = run.config.orb.create()
    truth: Poses = {}
    frame = 0
    with quick_switching(), ThreadPoolExecutor(1, thread_name_prefix="bench-observe") as worker:
        for session in range(len(scene.preset.frames)):
            slam.new_session(session)
            rendered = enumerate(scene_frames(scene, session))
            current = next(rendered, None)
            observation: Observation | None = None
            poses = []
            while current is not None:
                position, source = current
                image = source.load()
                poses.append(source.truth)
                bare = _bare_orb(orb, image) if frame % orb_every == 0 else _NOT_SAMPLED
                following = next(rendered, None)
                span = _Span()
                if observation is None:
                    observation = slam.observe(image)
                ahead = (
                    None
                    if following is None
                    else worker.submit(slam.observe, following[1].load(), True)
                )
                prior = first_frame_priors(position, source)
                frame_id = slam.insert_frame(observation, prior=prior)
                observation = None if ahead is None else ahead.result()
                run.samples.append(_sample(slam, frame_id, frame, session, span, bare))
                current = following
                frame += 1
                if bar is not None:
                    bar.update()
            truth[session] = np.array(poses, dtype=np.float64)
            run.snapshots[session] = slam.poses()[session]
    _finish([slam], [run])
    return truth


def _progress(total: int, desc: str, progress: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", disable=not progress)


def run_long(
    scenario: LongRunScenario,
    config: Config,
    vocabulary: Vocabulary | None = None,
    orb_every: int = 5,
    map_path: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> LongRun:
    """Run ``config`` over ``scenario`` (a vocabulary from :func:`train_vocabulary` unless
    given); with ``map_path`` every frame is also written to that new map file."""
    if isinstance(orb_every, bool) or not isinstance(orb_every, int) or orb_every < 1:
        raise ValueError(f"orb_every must be a positive integer, got {orb_every!r}")
    scene = scenario.scene()
    if vocabulary is None:
        vocabulary = train_vocabulary(scenario, config)
    if map_path is None:
        slam = Slam(config, scene.camera, vocabulary)
    else:
        slam = Slam.create(map_path, config, scene.camera, vocabulary, overwrite=True)
    run = ProfileRun(config.method, config)
    with slam, _progress(scenario.frames, f"bench {config.method}", progress) as bar:
        truth = _feed_pipelined(scene, slam, run, orb_every, bar)
    return LongRun(
        scenario,
        run,
        truth,
        _peak_rss_bytes(),
        None if map_path is None else str(Path(map_path)),
    )


def run_comparison(
    scenario: LongRunScenario,
    configs: dict[str, Config],
    vocabulary: Vocabulary | None = None,
    progress: bool = True,
) -> ComparisonRun:
    """Feed every configuration of ``configs`` (name -> config) the same frames of
    ``scenario``, interleaved frame by frame so that machine load hits them alike; the bare
    ORB cost is timed on every frame."""
    if not configs:
        raise ValueError("configs must name at least one configuration")
    scene = scenario.scene()
    first = next(iter(configs.values()))
    if vocabulary is None:
        vocabulary = train_vocabulary(scenario, first)
    slams = [Slam(config, scene.camera, vocabulary) for config in configs.values()]
    runs = [ProfileRun(name, config) for name, config in configs.items()]
    with _progress(scenario.frames, "bench compare", progress) as bar:
        truth = _feed(scene, slams, runs, 1, bar)
    return ComparisonRun(scenario, runs, truth)
