"""Floor wear from the KLD scores (docs/method.md §7.4, and a gridded map beyond the paper).

The paper's heat map places each frame at its image centre on the floor (the estimated robot
pose moved by the camera's projection of the centre pixel) and colours it by the frame's KLD
against the first session. :func:`wear_grid` averages those scores in square floor cells, so
a maintainer sees which areas changed most since the first session.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.runner import write_csv
from gtslam.se2 import transform_polygons

__all__ = ["GRID_COLUMNS", "WearGrid", "image_centres", "wear_grid"]

#: Columns of the wear-map CSV: one row per visited cell, world coordinates in metres.
GRID_COLUMNS = ("x_min_m", "y_min_m", "x_max_m", "y_max_m", "frames", "mean_kld", "max_kld")


def image_centres(poses: NDArray[np.float64], camera: Camera) -> NDArray[np.float64]:
    """World ``(N, 2)`` floor points seen at the image centre from robot poses ``(N, 3)``."""
    centre = camera.ground_points(np.array([[camera.width / 2, camera.height / 2]]))
    return transform_polygons(centre, poses)[:, 0]


@dataclass(frozen=True, slots=True, eq=False)
class WearGrid:
    """Square cells of ``cell_m`` metres from ``origin_m`` (x, y of the lower-left corner):
    ``frames[i, j]`` frames centred in cell (row i along y, column j along x), their mean and
    largest KLD (NaN where no frame)."""

    origin_m: tuple[float, float]
    cell_m: float
    frames: NDArray[np.int64]
    mean_kld: NDArray[np.float64]
    max_kld: NDArray[np.float64]

    def edges(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cell edges along x and y [m]."""
        rows, columns = self.frames.shape
        x = self.origin_m[0] + self.cell_m * np.arange(columns + 1)
        y = self.origin_m[1] + self.cell_m * np.arange(rows + 1)
        return x, y

    def write_csv(self, path: Path) -> None:
        """Write :data:`GRID_COLUMNS`, one row per visited cell, by y then x."""
        x, y = self.edges()
        rows, columns = np.nonzero(self.frames)
        write_csv(
            path,
            GRID_COLUMNS,
            (
                (
                    repr(float(x[j])),
                    repr(float(y[i])),
                    repr(float(x[j + 1])),
                    repr(float(y[i + 1])),
                    int(self.frames[i, j]),
                    repr(float(self.mean_kld[i, j])),
                    repr(float(self.max_kld[i, j])),
                )
                for i, j in zip(rows, columns, strict=True)
            ),
        )


def wear_grid(
    centres: Mapping[int, NDArray[np.float64]],
    scores: Mapping[int, NDArray[np.float64]],
    cell_m: float,
) -> WearGrid:
    """Grid the KLD ``scores`` of frames at world points ``centres`` (both per session) into
    cells of ``cell_m`` metres aligned to multiples of ``cell_m``; frames with a NaN score
    or no centre (a frame not on the map) are left out."""
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m must be a positive number of metres, got {cell_m}")
    points = np.vstack([np.reshape(centres[s], (-1, 2)) for s in sorted(centres)])
    values = np.concatenate([np.ravel(scores[s]) for s in sorted(centres)])
    if len(points) != len(values):
        raise ValueError(f"{len(points)} frame centres for {len(values)} scores")
    keep = np.isfinite(values) & np.isfinite(points).all(axis=1)
    points, values = points[keep], values[keep]
    if len(points) == 0:
        raise ValueError("no frame has a KLD score")
    origin = np.floor(points.min(axis=0) / cell_m) * cell_m
    cells = np.floor((points - origin) / cell_m).astype(np.int64)
    shape = (int(cells[:, 1].max()) + 1, int(cells[:, 0].max()) + 1)
    frames = np.zeros(shape, dtype=np.int64)
    total = np.zeros(shape)
    largest = np.full(shape, -np.inf)
    np.add.at(frames, (cells[:, 1], cells[:, 0]), 1)
    np.add.at(total, (cells[:, 1], cells[:, 0]), values)
    np.maximum.at(largest, (cells[:, 1], cells[:, 0]), values)
    visited = frames > 0
    mean = np.where(visited, total / np.maximum(frames, 1), np.nan)
    return WearGrid(
        (float(origin[0]), float(origin[1])),
        float(cell_m),
        frames,
        mean,
        np.where(visited, largest, np.nan),
    )
