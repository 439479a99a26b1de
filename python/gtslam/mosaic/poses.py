"""The estimated poses a mosaic places images at: a run's ``poses_final.csv`` (or
``poses.csv``) read strictly against the dataset it was run on."""

from __future__ import annotations

import csv
import math
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gtslam.dataset import Dataset
from gtslam.errors import DatasetError
from gtslam.runner import POSE_COLUMNS  # the columns a poses file must have

__all__ = ["POSE_COLUMNS", "read_poses"]


def _number(text: str, where: str, column: str) -> float:
    """A pose value: a float, ``nan`` or empty (a frame not on the map); never infinite."""
    if text.strip() == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DatasetError(f"{where}: {column} {text!r} is not a number") from None
    if math.isinf(value):
        raise DatasetError(f"{where}: {column} is infinite")
    return value


def _integer(text: str, where: str, column: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise DatasetError(f"{where}: {column} {text!r} is not an integer") from None


def read_poses(path: str | PathLike[str], dataset: Dataset) -> dict[int, NDArray[np.float64]]:
    """Each session's ``(N, 3)`` poses ``x, y, theta`` [m, m, rad] from the CSV file ``path``
    (columns :data:`POSE_COLUMNS`, any order, others ignored), rows in frame order; a frame
    without a pose (``nan`` or empty cells, not on the map) has a NaN row.

    Raises
    ------
    DatasetError
        The file is missing or malformed (the message names the line), lists a session the
        dataset lacks, or does not list each of its sessions' frames exactly once.
    """
    source = Path(path)
    if not source.is_file():
        problem = "is not a regular file" if source.exists() else "does not exist"
        raise DatasetError(f"poses file {source} {problem}")
    try:
        with source.open(encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise DatasetError(f"{source}: the poses file is empty")
            missing = [c for c in POSE_COLUMNS if c not in header]
            if missing:
                raise DatasetError(
                    f"{source}:1: not a poses file: no column {', '.join(missing)} (expected "
                    f"{', '.join(POSE_COLUMNS)}, as gtslam run's poses_final.csv)"
                )
            position = [header.index(c) for c in POSE_COLUMNS]
            rows: dict[int, dict[int, tuple[float, float, float]]] = {}
            for line, row in enumerate(reader, start=2):
                where = f"{source}:{line}"
                if not row:
                    continue
                if len(row) != len(header):
                    raise DatasetError(f"{where}: {len(row)} cells, the header has {len(header)}")
                cells = [row[p] for p in position]
                session = _integer(cells[0], where, "session")
                frame = _integer(cells[1], where, "frame")
                pose = tuple(
                    _number(c, where, n) for c, n in zip(cells[2:], POSE_COLUMNS[2:], strict=True)
                )
                frames = rows.setdefault(session, {})
                if frame in frames:
                    raise DatasetError(f"{where}: session {session} frame {frame} listed twice")
                frames[frame] = (pose[0], pose[1], pose[2])
    except UnicodeDecodeError as error:
        raise DatasetError(f"{source}: not a text (UTF-8) file: {error}") from None
    except csv.Error as error:
        raise DatasetError(f"{source}: not a CSV file: {error}") from None
    if not rows:
        raise DatasetError(f"{source}: the poses file lists no frame")
    numbers = [s.session for s in dataset.sessions]
    poses: dict[int, NDArray[np.float64]] = {}
    for session, frames in sorted(rows.items()):
        if session not in numbers:
            raise DatasetError(
                f"{source}: session {session} is not in the dataset {dataset.root} (sessions "
                f"{', '.join(map(str, numbers))}); were the poses made from another dataset?"
            )
        count = len(dataset.session(session))
        if sorted(frames) != list(range(count)):
            raise DatasetError(
                f"{source}: {len(frames)} poses of session {session} (frames "
                f"{min(frames)}-{max(frames)}), but the dataset's session {session} has "
                f"{count} frames (0-{count - 1}); a mosaic needs one row per frame"
            )
        poses[session] = np.array([frames[f] for f in range(count)], dtype=np.float64)
    return poses
