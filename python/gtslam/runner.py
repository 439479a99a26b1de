"""The paper's driver (method.md §6.1): feed a dataset's sessions to :class:`gtslam.Slam` and write
the run's files (``gtslam run``).

:func:`run_dataset` passes the ground-truth pose of each session's first frame as a prior
(variance ``config.session.prior_variance``) and snapshots each session's estimates when it
ends (the paper's metric); :func:`write_outputs` writes ``poses.csv``, ``poses_final.csv``,
``poses_s{K}.tum``, ``loops.csv``, ``times.csv`` and ``config.toml``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.place import Vocabulary
from gtslam.slam import FrameRecord, LoopRecord, Slam

__all__ = ["RunResult", "run_dataset", "write_outputs"]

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
)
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


def run_dataset(
    dataset: Dataset,
    config: Config,
    vocabulary: Vocabulary | None,
    progress: bool = True,
) -> RunResult:
    """Run ``config``'s method over every session of ``dataset`` in order (progress bar)."""
    from tqdm import tqdm

    slam = Slam(config, dataset.camera, vocabulary)
    snapshots: dict[int, NDArray[np.float64]] = {}
    frame_index: list[tuple[int, int]] = []
    with tqdm(
        total=dataset.frame_count, desc=config.method, unit="frame", disable=not progress
    ) as bar:
        for session in dataset.sessions:
            slam.new_session(session.session)
            for position, frame in enumerate(session):
                image = frame.image()
                slam.insert_frame(image, frame.pose if position == 0 else None)
                frame_index.append((session.session, frame.index))
                bar.update()
            snapshots[session.session] = slam.poses()[session.session]
    return RunResult(
        config, snapshots, slam.poses(), slam.loop_closures(), slam.frames(), frame_index
    )


def _number(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def _write_csv(path: Path, columns: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows(rows)


def _pose_rows(
    poses: dict[int, NDArray[np.float64]], result: RunResult
) -> Iterable[Sequence[object]]:
    indices: dict[int, list[int]] = {}
    for session, index in result.frame_index:
        indices.setdefault(session, []).append(index)
    for session, array in poses.items():
        for index, (x, y, theta) in zip(indices.get(session, []), array, strict=True):
            yield (session, index, _number(x), _number(y), _number(theta))


def write_outputs(out: Path, result: RunResult) -> None:
    """Write the run's files into directory ``out`` (created if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "poses.csv", POSE_COLUMNS, _pose_rows(result.snapshots, result))
    _write_csv(out / "poses_final.csv", POSE_COLUMNS, _pose_rows(result.final, result))
    for session, array in result.snapshots.items():
        indices = [index for s, index in result.frame_index if s == session]
        lines = [
            f"{index} {x!r} {y!r} 0.0 0.0 0.0 {math.sin(theta / 2)!r} {math.cos(theta / 2)!r}"
            for index, (x, y, theta) in zip(indices, array.tolist(), strict=True)
        ]
        (out / f"poses_s{session}.tum").write_text(
            "".join(line + "\n" for line in lines), encoding="utf-8"
        )
    where = result.frame_index
    _write_csv(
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
            )
            for loop in result.loops
        ),
    )
    _write_csv(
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
