"""The world-aligned raster of a floor mosaic: :class:`MosaicGrid` (docs/method.md §16.1).

Pixel ``(row, column)`` is centred on the world floor point
``x = (x_index + column) · s``, ``y = (y_index - row) · s`` with ``s`` = ``mm_per_px`` / 1000
metres: every pixel centre lies at an integer multiple of the pixel size, row 0 is the
northernmost row (largest world y, so an image viewer shows north up, unmirrored) and column 0
the westernmost (smallest x). Two grids of the same pixel size are therefore registered pixel
by pixel wherever they overlap.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["MAX_MOSAIC_PIXELS", "Extent", "MosaicGrid", "snapped_extent"]

#: The largest mosaic, in pixels (its image and weight take 7 bytes a pixel: 1 GB here).
MAX_MOSAIC_PIXELS = 150_000_000
#: How far (in pixels) a bound may lie past a pixel centre and still count as on it (floating
#: point: 3.0 / 0.003 is not exactly 1000).
_ON_CENTRE = 1e-6

#: ``(x_min, y_min, x_max, y_max)`` of a floor area [m, world].
Extent = tuple[float, float, float, float]


def _check_extent(extent_m: ArrayLike) -> Extent:
    values = np.asarray(extent_m, dtype=np.float64).ravel()
    if values.shape != (4,) or not np.isfinite(values).all():
        raise ValueError(
            f"an extent is four finite numbers x_min, y_min, x_max, y_max [m], got {extent_m!r}"
        )
    x_min, y_min, x_max, y_max = (float(v) for v in values)
    if not (x_min < x_max and y_min < y_max):
        raise ValueError(
            f"an extent needs x_min < x_max and y_min < y_max, got {x_min:g}, {y_min:g}, "
            f"{x_max:g}, {y_max:g}"
        )
    return x_min, y_min, x_max, y_max


def _check_pixel(mm_per_px: float) -> float:
    if isinstance(mm_per_px, bool) or not isinstance(mm_per_px, int | float | np.floating):
        raise TypeError(f"mm_per_px must be a number, got {mm_per_px!r}")
    if not (math.isfinite(mm_per_px) and mm_per_px > 0):
        raise ValueError(f"mm_per_px must be a positive number of millimetres, got {mm_per_px}")
    return float(mm_per_px)


def snapped_extent(points_m: ArrayLike) -> Extent:
    """The bounds of world ``(..., 2)`` points [m] rounded outwards to whole metres (NaN points
    are ignored); a bound already on a whole metre stays."""
    points = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) == 0:
        raise ValueError("no finite floor point to take the extent of")
    low, high = points.min(axis=0), points.max(axis=0)
    x_min, y_min = (float(math.floor(v)) for v in low)
    x_max, y_max = (float(math.ceil(v)) for v in high)
    return x_min, y_min, max(x_max, x_min + 1.0), max(y_max, y_min + 1.0)


@dataclass(frozen=True, slots=True)
class MosaicGrid:
    """A north-up raster of the floor whose pixel centres lie at multiples of its pixel size.

    ``mm_per_px`` is the pixel size [mm]; column 0's centre is at world ``x = x_index · s``
    and row 0's at ``y = y_index · s`` (``s`` the pixel size in metres); ``shape`` is
    ``(rows, columns)``. Rows run south (decreasing y), columns east (increasing x). Build one
    with :meth:`from_extent` or :meth:`for_points`.
    """

    mm_per_px: float
    x_index: int
    y_index: int
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mm_per_px", _check_pixel(self.mm_per_px))
        rows, columns = self.shape
        if int(rows) != rows or int(columns) != columns or rows < 1 or columns < 1:
            raise ValueError(f"a mosaic grid needs at least one row and column, got {self.shape}")
        object.__setattr__(self, "shape", (int(rows), int(columns)))
        object.__setattr__(self, "x_index", int(self.x_index))
        object.__setattr__(self, "y_index", int(self.y_index))
        if rows * columns > MAX_MOSAIC_PIXELS:
            raise ValueError(
                f"a {columns} x {rows} pixel mosaic ({rows * columns / 1e6:.0f} Mpx at "
                f"{self.mm_per_px:g} mm/px) is larger than the {MAX_MOSAIC_PIXELS / 1e6:.0f} Mpx "
                "limit; choose a coarser pixel (--mm-per-px) or a smaller extent (--extent)"
            )

    @classmethod
    def from_extent(cls, extent_m: ArrayLike, mm_per_px: float = 1.0) -> MosaicGrid:
        """The grid of the pixels whose centres lie in ``[x_min, x_max) x [y_min, y_max)``
        (``extent_m`` in metres); at least one pixel per axis."""
        x_min, y_min, x_max, y_max = _check_extent(extent_m)
        pixel_m = _check_pixel(mm_per_px) / 1000.0
        first_x = math.ceil(x_min / pixel_m - _ON_CENTRE)
        first_y = math.ceil(y_min / pixel_m - _ON_CENTRE)
        end_x = max(math.ceil(x_max / pixel_m - _ON_CENTRE), first_x + 1)
        end_y = max(math.ceil(y_max / pixel_m - _ON_CENTRE), first_y + 1)
        return cls(mm_per_px, first_x, end_y - 1, (end_y - first_y, end_x - first_x))

    @classmethod
    def for_points(cls, points_m: ArrayLike, mm_per_px: float = 1.0) -> MosaicGrid:
        """The grid over world ``(..., 2)`` points (footprint corners) [m], their bounds
        snapped outwards to whole metres (:func:`snapped_extent`)."""
        return cls.from_extent(snapped_extent(points_m), mm_per_px)

    @property
    def pixel_m(self) -> float:
        """The pixel size [m]."""
        return self.mm_per_px / 1000.0

    @property
    def origin_m(self) -> tuple[float, float]:
        """World ``(x, y)`` [m] of the centre of pixel ``(row 0, column 0)``, the north-west
        corner pixel."""
        return self.x_index * self.pixel_m, self.y_index * self.pixel_m

    @property
    def bounds_m(self) -> Extent:
        """``(x_min, y_min, x_max, y_max)`` [m] of the grid's outer pixel edges."""
        s = self.pixel_m
        rows, columns = self.shape
        return (
            (self.x_index - 0.5) * s,
            (self.y_index - rows + 0.5) * s,
            (self.x_index + columns - 0.5) * s,
            (self.y_index + 0.5) * s,
        )

    def x_m(self) -> NDArray[np.float64]:
        """World x [m] of each column's pixel centres."""
        return np.asarray((self.x_index + np.arange(self.shape[1])) * self.pixel_m, np.float64)

    def y_m(self) -> NDArray[np.float64]:
        """World y [m] of each row's pixel centres (decreasing)."""
        return np.asarray((self.y_index - np.arange(self.shape[0])) * self.pixel_m, np.float64)

    def world_from_pixel(self) -> NDArray[np.float64]:
        """3x3 matrix taking pixel coordinates ``(column, row, 1)`` (OpenCV's: integers are
        pixel centres) to world ``(x, y, 1)`` [m]."""
        s = self.pixel_m
        x0, y0 = self.origin_m
        return np.array([[s, 0.0, x0], [0.0, -s, y0], [0.0, 0.0, 1.0]])

    def pixel_from_world(self) -> NDArray[np.float64]:
        """3x3 matrix taking world ``(x, y, 1)`` [m] to pixel ``(column, row, 1)``."""
        s = self.pixel_m
        return np.array([[1 / s, 0.0, -self.x_index], [0.0, -1 / s, self.y_index], [0.0, 0.0, 1.0]])

    def pixels_of(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """Pixel coordinates ``(..., 2)`` (column, row) of world points ``(..., 2)`` [m]."""
        points = np.asarray(points_m, dtype=np.float64)
        s = self.pixel_m
        columns = points[..., 0] / s - self.x_index
        rows = self.y_index - points[..., 1] / s
        return np.stack([columns, rows], axis=-1)

    def window(self, rows: slice, columns: slice) -> MosaicGrid:
        """The sub-grid of ``rows`` x ``columns`` (slices with explicit, in-range bounds)."""
        r0, r1 = rows.start, rows.stop
        c0, c1 = columns.start, columns.stop
        if not (0 <= r0 < r1 <= self.shape[0] and 0 <= c0 < c1 <= self.shape[1]):
            raise ValueError(f"window {rows}, {columns} is not inside a {self.shape} grid")
        return MosaicGrid(self.mm_per_px, self.x_index + c0, self.y_index - r0, (r1 - r0, c1 - c0))

    def tiles(self, tile_px: int) -> Iterator[tuple[slice, slice]]:
        """``(rows, columns)`` slices of square tiles of ``tile_px`` pixels covering the grid,
        row by row (the last ones clipped)."""
        if tile_px < 1:
            raise ValueError(f"tile_px must be positive, got {tile_px}")
        rows, columns = self.shape
        for r0 in range(0, rows, tile_px):
            for c0 in range(0, columns, tile_px):
                yield slice(r0, min(r0 + tile_px, rows)), slice(c0, min(c0 + tile_px, columns))
