"""Images warped to the floor at their poses and blended on a :class:`~gtslam.mosaic.grid.
MosaicGrid`: :func:`build_mosaic` → :class:`Mosaic` (docs/method.md §16.2).

Each mosaic pixel looks up the image at the exact ground projection of its centre (the
homography of :meth:`Camera.pixel_from_plane <gtslam.camera.Camera.pixel_from_plane>`, and the
lens's forward model when the images are not rectified), bilinearly. An image is first
shrunk with ``cv2.INTER_AREA`` when the mosaic pixel is coarser than its ground pixel, so fine
texture averages instead of aliasing. The images of a pixel are averaged with feathering
weights: the product of two tents, 1 at the image centre and 0 on its outermost pixels, which
hides seams and vignetting. The mosaic is built in square tiles, each from the images whose
footprint's bounding box meets it, so the float accumulators stay a few megabytes whatever
the extent; decoded (shrunk) images are kept in a small least-recently-used cache.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Collection, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.camera import Camera
from gtslam.dataset import Dataset, Frame
from gtslam.files import write_file
from gtslam.mosaic.grid import MosaicGrid
from gtslam.se2 import transform_polygons

if TYPE_CHECKING:
    from tqdm import tqdm

__all__ = [
    "CACHE_BYTES",
    "TILE_PX",
    "Mosaic",
    "build_mosaic",
    "feather_weights",
    "footprints",
    "ground_pixel_m",
    "write_png",
]

#: Side of the square tiles a mosaic is built in [px]: 16 MB of float accumulators.
TILE_PX = 1024
#: Bytes of decoded, shrunk images kept between tiles.
CACHE_BYTES = 256 * 2**20
#: Images decoded at once (on up to :data:`_DECODERS` threads: decoding releases the GIL).
_BATCH, _DECODERS = 8, 4
#: An image is shrunk when the mosaic pixel is more than this factor coarser than its
#: ground pixel (below it, shrinking would cost more than the aliasing it removes).
SHRINK_ABOVE = 1.05
#: Guards the division by the weight sum (uncovered pixels are set to 0 after it).
_TINY = np.float32(1e-30)


@dataclass(frozen=True, slots=True, eq=False)
class Mosaic:
    """A floor mosaic: ``image`` ``(rows, columns, 3)`` BGR uint8 on ``grid`` (0 where no image
    covers), ``weight`` ``(rows, columns)`` float32 the sum of the blend weights there (0:
    uncovered), ``sessions`` the sessions whose images it holds and ``frames`` how many of their
    images it placed (frames without a pose are skipped)."""

    grid: MosaicGrid
    image: NDArray[np.uint8]
    weight: NDArray[np.float32]
    sessions: tuple[int, ...]
    frames: int

    @property
    def covered(self) -> NDArray[np.bool_]:
        """Where at least one image covers the floor."""
        return np.asarray(self.weight > 0)

    def __repr__(self) -> str:
        rows, columns = self.grid.shape
        return (
            f"Mosaic({columns}x{rows} px at {self.grid.mm_per_px:g} mm/px, sessions "
            f"{list(self.sessions)}, {self.frames} images, "
            f"{float(self.covered.mean()):.0%} covered)"
        )


def write_png(path: str | PathLike[str], image: NDArray[np.uint8], what: str = "image") -> None:
    """Write a BGR or gray uint8 image as the PNG file ``path``, safely
    (:func:`gtslam.files.write_file`: whole or not at all; only a regular file is replaced)."""
    ok, data = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise OSError(f"{path}: cannot encode the {what} as PNG")
    write_file(path, bytes(data.tobytes()), what)


def ground_pixel_m(camera: Camera) -> float:
    """The side [m] of the floor square one pixel sees at the image centre (the square root
    of the projected pixel's area)."""
    u, v = camera.width / 2, camera.height / 2
    points = camera.ground_points(np.array([[u, v], [u + 1, v], [u, v + 1]]))
    a, b = points[1] - points[0], points[2] - points[0]
    return math.sqrt(abs(float(a[0] * b[1] - a[1] * b[0])))


def footprints(camera: Camera, poses: ArrayLike) -> NDArray[np.float64]:
    """The images' exact floor outlines ``(N, M, 2)`` [m, world] at robot ``poses``
    ``(N, 3)`` (:meth:`Camera.outline <gtslam.camera.Camera.outline>`; NaN for a NaN pose)."""
    return transform_polygons(camera.outline(), poses)


def feather_weights(width: int, height: int) -> NDArray[np.float32]:
    """The blend weight of each pixel of a ``width`` x ``height`` image: the product of a tent
    along each axis, 1 at the centre and 0 on the outermost pixels (so that a bilinear lookup
    with weight above 0 never mixes in the black outside the image)."""

    def tent(n: int) -> NDArray[np.float64]:
        if n < 3:
            return np.ones(n)
        return 1.0 - np.abs(np.linspace(-1.0, 1.0, n))

    return np.asarray(np.outer(tent(height), tent(width)), np.float32)


class _Images:
    """The images of the mosaic, decoded and shrunk on demand, least recently used dropped
    once they take more than :data:`CACHE_BYTES`."""

    def __init__(self, camera: Camera, pixel_m: float) -> None:
        ratio = pixel_m / ground_pixel_m(camera)
        width, height = camera.width, camera.height
        if ratio > SHRINK_ABOVE:
            width = max(3, round(camera.width / ratio))
            height = max(3, round(camera.height / ratio))
        self.size = (width, height)
        fx, fy = camera.width / width, camera.height / height
        # Original pixel p (OpenCV centres) is shrunk pixel (p + 0.5) / f - 0.5.
        self.shrunk_from_pixel = np.array(
            [[1 / fx, 0.0, 0.5 / fx - 0.5], [0.0, 1 / fy, 0.5 / fy - 0.5], [0.0, 0.0, 1.0]]
        )
        self.weights = feather_weights(width, height)
        self._cache: OrderedDict[tuple[int, int], NDArray[np.uint8]] = OrderedDict()
        self._bytes = 0

    def get(self, frames: Sequence[Frame], pool: ThreadPoolExecutor) -> list[NDArray[np.uint8]]:
        """The shrunk images of ``frames`` (decoded on ``pool``'s threads when not cached)."""
        keys = [(frame.session, frame.index) for frame in frames]
        missing = {
            key: frame for key, frame in zip(keys, frames, strict=True) if key not in self._cache
        }
        for key, image in zip(missing, pool.map(self._load, missing.values()), strict=True):
            self._cache[key] = image
            self._bytes += image.nbytes
        images = []
        for key in keys:
            self._cache.move_to_end(key)
            images.append(self._cache[key])
        while self._bytes > CACHE_BYTES and len(self._cache) > len(keys):
            _, dropped = self._cache.popitem(last=False)
            self._bytes -= dropped.nbytes
        return images

    def _load(self, frame: Frame) -> NDArray[np.uint8]:
        image = frame.image()
        if (image.shape[1], image.shape[0]) != self.size:
            image = np.asarray(cv2.resize(image, self.size, interpolation=cv2.INTER_AREA))
        return image


def _warp(
    image: NDArray[np.uint8],
    weights: NDArray[np.float32],
    camera: Camera,
    pose: NDArray[np.float64],
    outline_px: NDArray[np.float64],
    window: MosaicGrid,
    shrunk_from_pixel: NDArray[np.float64],
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """``image`` and its ``weights`` looked up at the floor point of every pixel of
    ``window`` (float32 ``(h, w, 3)`` and ``(h, w)``; weight 0 where the image does not see)."""
    rows, columns = window.shape
    ideal_from_window = camera.pixel_from_plane(pose) @ window.world_from_pixel()
    size = (columns, rows)
    if camera.distortion is None:
        matrix = shrunk_from_pixel @ ideal_from_window
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        colour = cv2.warpPerspective(image, matrix, size, flags=flags, borderValue=(0, 0, 0))
        weight = cv2.warpPerspective(weights, matrix, size, flags=flags, borderValue=0)
    else:
        column, row = np.meshgrid(np.arange(columns, dtype=np.float64), np.arange(rows))
        centres = np.column_stack([column.ravel(), row.ravel(), np.ones(column.size)])
        homogeneous = np.asarray(centres @ ideal_from_window.T, np.float64)
        ideal = homogeneous[:, :2] / homogeneous[:, 2:]
        observed = camera.distortion.distort(ideal, camera.K)
        shrunk = observed @ shrunk_from_pixel[:2, :2].T + shrunk_from_pixel[:2, 2]
        # Outside the lens's outline the model may fold back into the image: seen only inside.
        inside = np.zeros((rows, columns), np.uint8)
        polygon = np.round(outline_px * 16).astype(np.int32)
        cv2.fillPoly(inside, [polygon], 1, lineType=cv2.LINE_8, shift=4)
        shrunk[inside.ravel() == 0] = -10.0
        map_x = shrunk[:, 0].astype(np.float32).reshape(rows, columns)
        map_y = shrunk[:, 1].astype(np.float32).reshape(rows, columns)
        colour = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderValue=(0, 0, 0))
        weight = cv2.remap(weights, map_x, map_y, cv2.INTER_LINEAR, borderValue=0)
    return np.asarray(colour, np.float32), np.asarray(weight, np.float32)


def build_mosaic(
    dataset: Dataset,
    poses_by_session: Mapping[int, ArrayLike],
    grid: MosaicGrid | None = None,
    sessions: Collection[int] | None = None,
    progress: bool = False,
    mm_per_px: float = 1.0,
    tile_px: int = TILE_PX,
) -> Mosaic:
    """The mosaic of ``sessions`` (default: every session of ``poses_by_session``), each
    image of ``dataset`` placed at its pose.

    Parameters
    ----------
    dataset
        The images and their camera.
    poses_by_session
        Per session number, ``(N, 3)`` robot poses ``x, y, theta`` [m, m, rad], one row per
        frame of the dataset's session (:func:`~gtslam.mosaic.poses.read_poses`); rows with a
        NaN are skipped.
    grid
        The raster (default: :meth:`MosaicGrid.for_points` over the chosen images' footprints,
        at ``mm_per_px``).
    sessions
        The sessions to combine.
    progress
        Show a progress bar over the images placed (on stderr).
    mm_per_px
        The pixel size of the default grid [mm].
    tile_px
        The side of the tiles built one at a time [px] (the result does not depend on it).

    Raises
    ------
    ValueError
        For a session that is not in ``poses_by_session`` or the dataset, poses whose shape does
        not match the session's frames, or no pose at all.
    """
    chosen = sorted(poses_by_session) if sessions is None else sorted(set(sessions))
    if not chosen:
        raise ValueError("no session to make a mosaic of")
    camera = dataset.camera
    frames: list[Frame] = []
    pose_rows: list[NDArray[np.float64]] = []
    for number in chosen:
        if number not in poses_by_session:
            raise ValueError(f"no poses for session {number}")
        try:
            session = dataset.session(number)
        except KeyError as error:
            raise ValueError(str(error.args[0])) from None
        poses = np.asarray(poses_by_session[number], dtype=np.float64)
        if poses.shape != (len(session), 3):
            raise ValueError(
                f"session {number} has {len(session)} frames, so its poses must be "
                f"({len(session)}, 3), got shape {poses.shape}"
            )
        placed = np.asarray(np.isfinite(poses).all(axis=1), bool)
        frames += [frame for frame, keep in zip(session, list(placed), strict=True) if keep]
        pose_rows.append(poses[placed])
    poses = np.vstack(pose_rows)
    if len(poses) == 0:
        raise ValueError(f"no frame of session(s) {chosen} has a pose")
    outlines = footprints(camera, poses)
    if grid is None:
        grid = MosaicGrid.for_points(outlines, mm_per_px)
    outline_px = grid.pixels_of(outlines)  # (N, M, 2) column, row
    low = np.floor(outline_px.min(axis=1)).astype(np.int64) - 1
    high = np.ceil(outline_px.max(axis=1)).astype(np.int64) + 2
    images = _Images(camera, grid.pixel_m)
    rows, columns = grid.shape
    image = np.zeros((rows, columns, 3), np.uint8)
    weight = np.zeros((rows, columns), np.float32)
    tiles = list(grid.tiles(tile_px))
    meets = [
        np.flatnonzero(
            (low[:, 0] < c.stop)
            & (high[:, 0] > c.start)
            & (low[:, 1] < r.stop)
            & (high[:, 1] > r.start)
        )
        for r, c in tiles
    ]
    bar = _bar(progress, sum(len(m) for m in meets), chosen)
    pool = ThreadPoolExecutor(max_workers=min(_DECODERS, os.cpu_count() or 1))
    try:
        for (tile_rows, tile_columns), indices in zip(tiles, meets, strict=True):
            height, width = tile_rows.stop - tile_rows.start, tile_columns.stop - tile_columns.start
            total = np.zeros((height, width, 3), np.float32)
            weights = np.zeros((height, width), np.float32)
            for start in range(0, len(indices), _BATCH):
                batch = indices[start : start + _BATCH]
                loaded = images.get([frames[i] for i in batch], pool)
                for i, pixels in zip(batch, loaded, strict=True):
                    r0 = max(int(low[i, 1]), tile_rows.start)
                    r1 = min(int(high[i, 1]), tile_rows.stop)
                    c0 = max(int(low[i, 0]), tile_columns.start)
                    c1 = min(int(high[i, 0]), tile_columns.stop)
                    window = grid.window(slice(r0, r1), slice(c0, c1))
                    colour, w = _warp(
                        pixels,
                        images.weights,
                        camera,
                        poses[i],
                        outline_px[i] - (c0, r0),
                        window,
                        images.shrunk_from_pixel,
                    )
                    local = (
                        slice(r0 - tile_rows.start, r1 - tile_rows.start),
                        slice(c0 - tile_columns.start, c1 - tile_columns.start),
                    )
                    np.multiply(colour, w[..., None], out=colour)
                    total[local] += colour
                    weights[local] += w
                    if bar is not None:
                        bar.update()
            np.divide(total, np.maximum(weights, _TINY)[..., None], out=total)
            np.rint(total, out=total)
            np.clip(total, 0, 255, out=total)
            total[weights <= 0] = 0
            image[tile_rows, tile_columns] = total
            weight[tile_rows, tile_columns] = weights
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    return Mosaic(grid, image, weight, tuple(chosen), len(frames))


def _bar(progress: bool, total: int, sessions: list[int]) -> tqdm | None:
    if not progress:
        return None
    from tqdm import tqdm

    names = ", ".join(map(str, sessions))
    return tqdm(total=total, desc=f"mosaic of session(s) {names}", unit="image")
