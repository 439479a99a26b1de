"""``gtslam run``'s work: feed a dataset's sessions to :class:`gtslam.Slam` through the session
driver (:mod:`gtslam.driver`, docs/method.md §7.1) and write the run's files.

:func:`run_dataset` passes the ground-truth pose of each session's first frame as a prior
(variance ``config.session.prior_variance``), or of the first session's only, or none, as
``config.session.priors`` says (docs/method.md §7.1), and snapshots each session's estimates when it
ends (the paper's metric); :func:`write_outputs` writes ``poses.csv``, ``poses_final.csv``,
``poses_s{K}.tum``, ``loops.csv``, ``times.csv``, ``frames.csv`` (each frame's odometry outcome,
so every fallback is recorded, and KLD score) and ``config.toml``.
"""

from __future__ import annotations

import csv
import logging
import math
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.config import Config
from gtslam.dataset import Dataset, Session
from gtslam.driver import (
    DatasetSource,
    SessionSource,
    SourceFrame,
    dataset_sources,
    drive,
    resolve_priors,
)
from gtslam.errors import DatasetError
from gtslam.features import extract_features
from gtslam.place import Vocabulary, training_problem
from gtslam.records import FrameRecord, LoopRecord, MapObserver
from gtslam.slam import Slam
from gtslam.tum import tum_time, write_tum

__all__ = [
    "FRAGMENT_STARTS",
    "FRAME_COLUMNS",
    "RunResult",
    "chosen_sessions",
    "dataset_vocabulary",
    "output_files",
    "read_files",
    "run_dataset",
    "run_sources",
    "source_vocabulary",
    "tum_time",
    "write_files",
    "write_outputs",
    "write_tum",
]

log = logging.getLogger(__name__)

POSE_COLUMNS = ("session", "frame", "x", "y", "theta")
LOOP_COLUMNS = (
    "session",
    "frame",
    "cand_session",
    "cand_frame",
    "bow_score",
    "matches",
    "x",
    "y",
    "theta",
    "log10_lambda_max",
    "cov_scale",
    "accepted",
    "reason",
    "weight",
)
#: ``frames.csv``: each frame's fragment of its session, whether it is on the final map
#: (``attached``: 1 or 0), its odometry outcome with the reason of the last fit tried and that
#: fit's inliers and matches (-1: none tried), the accepted step (the dataset frame it starts
#: from, -1 without one, and the frame's pose in that one; empty without one) and its KLD
#: score (empty where not computed).
FRAME_COLUMNS = (
    "session",
    "frame",
    "fragment",
    "attached",
    "odometry",
    "reason",
    "inliers",
    "matches",
    "step_from",
    "step_x",
    "step_y",
    "step_theta",
    "kld",
)
#: The odometry outcomes in ``frames.csv`` that start a fragment.
FRAGMENT_STARTS = ("first", "boundary-skipped", "fragment")
TIME_COLUMNS = (
    "session",
    "frame",
    "total_s",
    "features_s",
    "match_s",
    "place_s",
    "estimate_s",
    "backend_s",
)


@dataclass(frozen=True, slots=True, eq=False)
class RunResult:
    """A finished run: ``snapshots`` (each session's ``(N, 3)`` estimates when it ended),
    ``final`` (after the last session), the loop and frame records, and ``frame_index``
    mapping each global frame id to the dataset's ``(session, frame index)``."""

    config: Config
    snapshots: dict[int, NDArray[np.float64]]
    final: dict[int, NDArray[np.float64]]
    loops: list[LoopRecord]
    frames: list[FrameRecord]
    frame_index: list[tuple[int, int]]
    #: Each loop's weight in the final graph (:meth:`Slam.loop_weights`).
    loop_weights: list[float | None]
    #: The capture time [ns] of each frame fed in this run whose source has one, by its
    #: ``(session, frame index)`` (empty for a dataset in the authors' layout).
    timestamps: dict[tuple[int, int], int] = field(default_factory=dict)

    def fragments(self) -> int:
        """How many fragments the run started (pieces of trajectory that odometry does not
        join: each session's first part and every part started since)."""
        return sum(r.odometry in FRAGMENT_STARTS for r in self.frames)

    def located(self) -> list[bool]:
        """Whether each frame (by global id) is on the final map."""
        rows: dict[int, int] = {}
        located = []
        for record in self.frames:
            row = rows.get(record.session, 0)
            rows[record.session] = row + 1
            located.append(bool(np.isfinite(self.final[record.session][row]).all()))
        return located


def run_dataset(
    dataset: Dataset,
    config: Config,
    vocabulary: Vocabulary | None,
    progress: bool = True,
    sessions: Sequence[int] | None = None,
    map_path: str | PathLike[str] | None = None,
    commit_every: int = 1,
    lookahead: bool = True,
) -> RunResult:
    """Run ``config``'s method over the sessions of ``dataset`` in order (progress bar):
    :func:`run_sources` over the sessions numbered ``sessions`` (default: all, in the dataset's
    order).

    Raises
    ------
    DatasetError
        ``sessions`` names a session the dataset does not have.
    MapError
        As :func:`run_sources`.
    """
    chosen = chosen_sessions(dataset, sessions)
    return run_sources(
        dataset_sources(chosen),
        dataset.camera,
        config,
        vocabulary,
        progress,
        map_path,
        commit_every,
        lookahead,
    )


def run_sources(
    sources: Sequence[SessionSource],
    camera: Camera,
    config: Config,
    vocabulary: Vocabulary | None,
    progress: bool = True,
    map_path: str | PathLike[str] | None = None,
    commit_every: int = 1,
    lookahead: bool = True,
    observer: MapObserver | None = None,
) -> RunResult:
    """Run ``config``'s method over ``sources`` (sessions: a dataset's, videos, image folders,
    bags) in order, seen through ``camera`` (progress bar).

    With ``map_path`` the run creates that map file, or continues it when it exists (its
    configuration and camera must equal ``config`` and ``camera``; its own vocabulary is used):
    sessions already complete in the map are refused, and the map's last session, when chosen
    again (first), resumes from its first unstored frame (after a crash). The result then
    covers every session the map holds. ``commit_every`` frames are written to the map per
    transaction (see :meth:`Slam.create`). With ``lookahead`` each next image is loaded and
    its ORB features extracted on a worker thread while the current one is inserted
    (:meth:`Slam.insert_frames`); without, all on this thread. The frames' timestamps, where
    the sources have them, are kept in :attr:`RunResult.timestamps`. ``observer`` (a live view)
    is shown every inserted frame (:class:`Slam`).

    Raises
    ------
    MapError
        The map file cannot be used (see :meth:`Slam.open`), or a chosen session is already
        complete in it.
    """
    config = config.with_priors(resolve_priors(config.session.priors, sources))
    if map_path is None:
        slam = Slam(config, camera, vocabulary, observer)
    elif Path(map_path).exists():
        slam = Slam.open(
            map_path, config=config, camera=camera, commit_every=commit_every, observer=observer
        )
    else:
        slam = Slam.create(
            map_path, config, camera, vocabulary, commit_every=commit_every, observer=observer
        )
    timestamps: dict[tuple[int, int], int] = {}
    with slam:
        snapshots = drive(
            slam,
            [_Timestamped(source, timestamps) for source in sources],
            config.session.priors,
            progress=progress,
            label=config.method,
            where=map_path,
            lookahead=lookahead,
        )
        frames = slam.frames()
        frame_index = [r.source or (r.session, r.index) for r in frames]
        return RunResult(
            config,
            snapshots,
            slam.poses(),
            slam.loop_closures(),
            frames,
            frame_index,
            slam.loop_weights(),
            timestamps,
        )


@dataclass(frozen=True, slots=True)
class _Timestamped:
    """``source``, noting each frame's timestamp in ``stamps`` as it is fed."""

    source: SessionSource
    stamps: dict[tuple[int, int], int]

    @property
    def session(self) -> int:
        return self.source.session

    def __len__(self) -> int:
        return len(self.source)

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        for frame in self.source.frames(start):
            if frame.timestamp_ns is not None:
                self.stamps[frame.source] = frame.timestamp_ns
            yield frame


def chosen_sessions(dataset: Dataset, sessions: Sequence[int] | None) -> list[Session]:
    """The sessions of ``dataset`` numbered ``sessions``, in that order (default: all);
    :class:`DatasetError` for a number it does not have, ``ValueError`` for a repeated one."""
    if sessions is None:
        return list(dataset.sessions)
    numbers = [s.session for s in dataset.sessions]
    unknown = sorted(set(sessions) - set(numbers))
    if unknown:
        raise DatasetError(f"{dataset.root} has no session {unknown} (it has {numbers})")
    if len(set(sessions)) != len(sessions):
        raise ValueError(f"sessions must be distinct, got {list(sessions)}")
    return [dataset.session(number) for number in sessions]


def dataset_vocabulary(
    dataset: Dataset,
    config: Config,
    path: str | PathLike[str] | None = None,
    progress: bool = True,
) -> Vocabulary | None:
    """The vocabulary of a run: ``path``, else the dataset's ``vocabulary.bow``, else one trained
    now from the first session's images (:func:`source_vocabulary`)."""
    if config.policy.closes_loops and path is None and dataset.vocabulary_path is not None:
        path = dataset.vocabulary_path
    first = DatasetSource(dataset.sessions[0])
    return source_vocabulary(first, dataset.camera, config, path, progress)


def source_vocabulary(
    first: SessionSource,
    camera: Camera,
    config: Config,
    path: str | PathLike[str] | None = None,
    progress: bool = True,
) -> Vocabulary | None:
    """The vocabulary of a run: ``path``, else one trained now from the images of ``first``
    (the run's first session, seen through ``camera``; ``config.vocabulary``); ``None`` for
    ``odometry``, and when that session is too small or featureless to train one (the
    :class:`Slam` then trains one from its frames once they allow,
    :meth:`Slam.new_session`)."""
    from tqdm import tqdm

    if not config.policy.closes_loops:
        return None
    if path is not None:
        return Vocabulary.load(path)
    settings = config.vocabulary
    log.info(
        "no vocabulary given: training one (k=%d, L=%d) from session %d's %d images",
        settings.k,
        settings.levels,
        first.session,
        len(first),
    )
    descriptors = [
        extract_features(
            frame.load(), camera, config.orb, config.ground.projection, config.ground.undistort
        ).descriptors
        for frame in tqdm(
            first.frames(), total=len(first), desc="vocabulary", unit="image", disable=not progress
        )
    ]
    problem = training_problem(descriptors)
    if problem is not None:  # the Slam trains one once its frames allow
        log.warning("no vocabulary from session %d (%s)", first.session, problem)
        return None
    return Vocabulary.train(descriptors, settings.k, settings.levels, settings.seed)


def _number(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    """Write a CSV file: the header ``columns``, then ``rows``."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows(rows)


def _pose_rows(
    poses: dict[int, NDArray[np.float64]], result: RunResult
) -> Iterable[Sequence[object]]:
    """One row per frame; ``nan`` in x, y, theta for a frame not on the map."""
    indices: dict[int, list[int]] = {}
    for session, index in result.frame_index:
        indices.setdefault(session, []).append(index)
    for session, array in poses.items():
        for index, (x, y, theta) in zip(indices.get(session, []), array, strict=True):
            yield (session, index, repr(float(x)), repr(float(y)), repr(float(theta)))


def output_files(result: RunResult) -> dict[str, bytes]:
    """The files :func:`write_outputs` writes, by name (to send from a worker process or
    another machine; :func:`write_files` writes them)."""
    with tempfile.TemporaryDirectory(prefix="gtslam-run-") as folder:
        write_outputs(Path(folder), result)
        return read_files(Path(folder))


def read_files(folder: Path) -> dict[str, bytes]:
    """The files directly in ``folder``, by name (:func:`write_files` writes them back)."""
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def write_files(out: Path, files: Mapping[str, bytes]) -> None:
    """Write ``files`` (:func:`output_files`) into directory ``out`` (created if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        if Path(name).name != name or name in ("", ".", ".."):
            raise ValueError(f"not a file name: {name!r}")
        (out / name).write_bytes(data)


def write_outputs(out: Path, result: RunResult) -> None:
    """Write the run's files into directory ``out`` (created if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "poses.csv", POSE_COLUMNS, _pose_rows(result.snapshots, result))
    write_csv(out / "poses_final.csv", POSE_COLUMNS, _pose_rows(result.final, result))
    for session, array in result.snapshots.items():
        indices = [index for s, index in result.frame_index if s == session]
        stamps = [result.timestamps.get((session, index)) for index in indices]
        times = (
            [tum_time(stamp) for stamp in stamps if stamp is not None]
            if all(stamp is not None for stamp in stamps)
            else [str(index) for index in indices]
        )
        write_tum(out / f"poses_s{session}.tum", times, array)
    where = result.frame_index
    write_csv(
        out / "loops.csv",
        LOOP_COLUMNS,
        (
            (
                *where[loop.frame],
                *where[loop.cand_frame],
                _number(loop.bow_score),
                loop.matches,
                *((_number(v) for v in loop.pose) if loop.pose else ("", "", "")),
                _number(loop.log10_lambda_max),
                _number(loop.cov_scale),
                int(loop.accepted),
                loop.reason,
                "" if weight is None else _number(weight),
            )
            for loop, weight in zip(result.loops, result.loop_weights, strict=True)
        ),
    )
    write_csv(
        out / "frames.csv",
        FRAME_COLUMNS,
        (
            (
                *where[r.frame],
                r.fragment,
                int(attached),
                r.odometry,
                r.reason,
                r.inliers,
                r.matches,
                -1 if r.odometry_from < 0 else where[r.odometry_from][1],
                *(("", "", "") if r.step is None else (repr(v) for v in r.step)),
                "" if math.isnan(r.kld) else repr(r.kld),
            )
            for r, attached in zip(result.frames, result.located(), strict=True)
        ),
    )
    write_csv(
        out / "times.csv",
        TIME_COLUMNS,
        (
            (
                *where[record.frame],
                *(_number(getattr(record.times, name)) for name in TIME_COLUMNS[2:]),
            )
            for record in result.frames
        ),
    )
    (out / "config.toml").write_text(result.config.to_toml(), encoding="utf-8")
