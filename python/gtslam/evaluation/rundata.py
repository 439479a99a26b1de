"""A finished run read back from its directory (the files ``gtslam run`` writes), and the
dataset's ground truth in the same shape."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.runner import FRAME_COLUMNS

__all__ = [
    "FRAME_COLUMNS",
    "Columns",
    "RunData",
    "ground_truth",
    "per_session",
    "read_columns",
]

#: A CSV file as ``{column: array}``.
Columns = dict[str, NDArray[Any]]
_INTEGER = {
    "session",
    "frame",
    "cand_session",
    "cand_frame",
    "matches",
    "accepted",
    "true_loop",
    "fragment",
    "attached",
    "inliers",
    "step_from",
}
_TEXT = {"reason", "odometry", "name", "backend"}


def read_columns(path: Path) -> Columns:
    """Read a CSV file into typed columns: integers, text (``reason``, ``odometry``, ``name``,
    ``backend``) or floats
    (an empty cell is NaN)."""
    with path.open(encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = list(reader)
    columns: Columns = {}
    for position, name in enumerate(header):
        cells = [row[position] for row in rows]
        if name in _INTEGER:
            columns[name] = np.array([int(c) for c in cells], dtype=np.int64)
        elif name in _TEXT:
            columns[name] = np.array(cells, dtype=str)
        else:
            columns[name] = np.array([float(c) if c else math.nan for c in cells])
    return columns


def per_session(columns: Columns, names: Sequence[str]) -> dict[int, NDArray[np.float64]]:
    """Group columns ``names`` by session, rows ordered by frame."""
    out: dict[int, NDArray[np.float64]] = {}
    for session in np.unique(columns["session"]):
        rows = np.flatnonzero(columns["session"] == session)
        rows = rows[np.argsort(columns["frame"][rows], kind="stable")]
        out[int(session)] = np.column_stack([columns[n][rows] for n in names]).astype(np.float64)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class RunData:
    """One run's files: the configuration, the end-of-session and final poses per session
    (``(N, 3)`` x, y, theta), the loop candidates and timings as columns, each frame's KLD
    score per session (NaN for methods without one) and ``frames.csv`` as columns."""

    name: str
    directory: Path
    config: Config
    snapshots: dict[int, NDArray[np.float64]]
    final: dict[int, NDArray[np.float64]]
    loops: Columns
    times: Columns
    kld: dict[int, NDArray[np.float64]]
    frames: Columns

    @classmethod
    def read(cls, directory: Path, name: str | None = None) -> RunData:
        """Read the run in ``directory`` (``name`` defaults to the directory's name)."""
        poses = ("x", "y", "theta")
        frames = read_columns(directory / "frames.csv")
        return cls(
            name or directory.name,
            directory,
            Config.from_toml(directory / "config.toml"),
            per_session(read_columns(directory / "poses.csv"), poses),
            per_session(read_columns(directory / "poses_final.csv"), poses),
            read_columns(directory / "loops.csv"),
            read_columns(directory / "times.csv"),
            {s: v[:, 0] for s, v in per_session(frames, ("kld",)).items()},
            frames,
        )

    @property
    def method(self) -> str:
        """The run's method."""
        return self.config.method


def ground_truth(dataset: Dataset) -> dict[int, NDArray[np.float64]]:
    """Each session's ground-truth ``(N, 3)`` poses, in frame order."""
    return {session.session: session.poses() for session in dataset.sessions}
