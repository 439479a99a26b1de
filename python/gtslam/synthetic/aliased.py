"""A floor that aliases: quilted stone without location-unique detail, and printed tiles.

Real floors repeat, and on a repeating floor a fit can be consistent and wrong. This floor
has two kinds of repetition, side by side with a metal threshold strip between them:

* **Quilted stone** (x below the threshold): the gravel photo quilted in 0.6 m patches cut
  from a handful of fixed places (*stamps*), each laid at a random rotation and at exactly
  the photo's scale, so every stamp recurs, rigidly, in many places and at many rotations. No
  fine grain or mottling is added on top: nothing but the seams tells one copy from another.
* **Printed tiles** (x above it): square glazed tiles on a grid with recessed grout lines,
  each printed with one of a few stone designs (crops of the same photo) turned by a random
  multiple of 90°, as stone-look tiles are. Wherever two tiles share a design, a translation
  by whole tile periods, or that plus a quarter or half turn, maps one print onto the other.

The grout, the tile bevels, a per-tile shade, the seams of the quilt and faint glaze speckle
are what a careful method registers true steps by. Everything comes from the seeded ``rng``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.synthetic.quilt import load_photo, quilt
from gtslam.synthetic.surface import RELIEF_SCALE, Floor, smooth_noise

#: Texels per photo pixel (1.2 mm at the small presets' 0.7 mm texels, as the quilted photo
#: floors, so the 512-pixel photo spans 0.61 m; coarser gravel on the tiny presets' coarser
#: floor) and the side of the square patches of the quilt [m]: at the small presets nearly the
#: whole photo, so that a stamp's copies share a large area of identical stones.
TEXELS_PER_PHOTO_PIXEL, STAMP_M = 1.7, 0.6
#: Distinct stamps of the quilted stone, and its log-brightness contrast and colour (BGR).
STAMPS, STONE_GAIN = 8, 0.32
STONE_BGR = (96.0, 106.0, 116.0)
#: Tile period (tile plus grout) [m], grout width [m], distinct print designs, print contrast,
#: tile colour (BGR), grout colour (BGR), bevel width [m] and darkening, per-tile shade (sd).
TILE_M, GROUT_M, DESIGNS, PRINT_GAIN = 0.3, 0.005, 3, 0.26
TILE_BGR, GROUT_BGR = (150.0, 160.0, 172.0), (92.0, 98.0, 104.0)
BEVEL_M, BEVEL_DARKEN, TILE_SHADE_SD = 0.003, 0.18, 0.03
#: Glaze gloss of the tiles (0 matte, 1 a mirror), as the ``gloss`` channel of a floor.
TILE_GLOSS = 0.08
#: Faint location-unique speckle of the glaze and the stone (sd of its filter [m], amplitude
#: in log-brightness), and the slow shading over metres (sd [m], amplitude).
SPECKLE_M, SPECKLE_GAIN = 0.0004, 0.03
SHADING_M, SHADING_GAIN = 0.35, 0.05
#: Width of the metal threshold strip between the two floors [m] and its colour (BGR).
THRESHOLD_M, THRESHOLD_BGR = 0.03, (150.0, 152.0, 150.0)


def make_aliased_floor(
    shape: tuple[int, int],
    texel_m: float,
    origin_m: tuple[float, float],
    rng: np.random.Generator,
) -> Floor:
    """An aliased floor of ``shape`` texels of ``texel_m`` whose first texel's corner lies at
    world ``origin_m`` (see the module docs). Deterministic for the state of ``rng``."""
    rows, cols = shape
    x = origin_m[0] + (np.arange(cols) + 0.5) * texel_m  # texel-centre world coordinates
    photo = load_photo("gravel")
    texels_per_pixel = TEXELS_PER_PHOTO_PIXEL

    # The threshold sits at a random x near the middle; stone left of it, tiles right of it.
    split_m = float(rng.uniform(-0.05, 0.05)) * (x[-1] - x[0])
    split = int(np.searchsorted(x, split_m))
    width = max(1, round(THRESHOLD_M / texel_m))
    # Independent streams, so that each part's settings leave the others' draws alone.
    stone_rng, tile_rng, detail_rng = rng.spawn(3)

    stone = quilt(
        photo,
        (rows, max(split, 1)),
        texels_per_pixel,
        texel_m,
        stone_rng,
        patch_m=STAMP_M,
        scales=(1.0, 1.0),
        mirror=False,
        sources=STAMPS,
    )
    tiles, grout, gloss_tiles = _tiles(
        photo, (rows, cols - split), texels_per_pixel, texel_m, tile_rng
    )

    log_bright = np.zeros(shape, np.float32)
    log_bright[:, :split] = stone[:, :split] * np.float32(STONE_GAIN)
    log_bright[:, split:] = tiles
    relief = np.zeros(shape, np.float32)
    relief[:, :split] = log_bright[:, :split]  # stones have relief; glazed tiles are flat
    relief[:, split:] = grout * np.float32(-0.4)  # the grout lies lower
    speckle = smooth_noise(detail_rng, shape, max(SPECKLE_M / texel_m, 0.35))
    cv2.scaleAdd(speckle, SPECKLE_GAIN, log_bright, dst=log_bright)
    del speckle
    shading = smooth_noise(detail_rng, shape, SHADING_M / texel_m)
    cv2.scaleAdd(shading, SHADING_GAIN, log_bright, dst=log_bright)
    del shading
    np.exp(log_bright, out=log_bright)

    base = np.empty((*shape, 3), np.float32)
    base[:, :split] = STONE_BGR
    tile_mask = 1.0 - grout
    for channel in range(3):
        base[:, split:, channel] = (
            TILE_BGR[channel] * tile_mask + GROUT_BGR[channel] * grout
        ).astype(np.float32)
    texels = np.empty((*shape, 3), np.uint8)
    for channel in range(3):
        texels[..., channel] = cv2.convertScaleAbs(
            cv2.multiply(base[..., channel], log_bright, dtype=cv2.CV_32F)
        )
    # The brushed metal threshold strip, centred on the split.
    lo, hi = max(0, split - width // 2), min(cols, split - width // 2 + width)
    brushed = 1.0 + 0.04 * smooth_noise(detail_rng, (rows, max(hi - lo, 1)), 0.6)[:, : hi - lo]
    for channel in range(3):
        texels[:, lo:hi, channel] = np.clip(THRESHOLD_BGR[channel] * brushed, 0, 255)

    gloss = np.zeros(shape, np.uint8)
    gloss[:, split:] = gloss_tiles
    relief_i8 = np.asarray(cv2.multiply(relief, RELIEF_SCALE, dtype=cv2.CV_8S), np.int8)
    return Floor(texels=texels, relief=relief_i8, gloss=gloss, texel_m=texel_m, origin_m=origin_m)


def _tiles(
    photo: NDArray[np.float32],
    shape: tuple[int, int],
    texels_per_pixel: float,
    texel_m: float,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.uint8]]:
    """Log-brightness of printed tiles over ``shape`` texels, their grout coverage (0 to 1)
    and their gloss; the grid starts at a random phase."""
    rows, cols = shape
    period = TILE_M / texel_m
    side = math.ceil(period)
    designs = []
    height, width = photo.shape
    for _ in range(DESIGNS):
        reach = side / texels_per_pixel  # the design's side in photo pixels
        source = (rng.uniform(0, width - reach), rng.uniform(0, height - reach))
        photo_from_tile = np.array(
            [[1 / texels_per_pixel, 0.0, source[0]], [0.0, 1 / texels_per_pixel, source[1]]]
        )
        design = cv2.warpAffine(
            photo,
            photo_from_tile,
            (side, side),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT_101,
        )
        designs.append([np.rot90(np.asarray(design, np.float32), k) for k in range(4)])
    phase = rng.uniform(0, period, 2)
    # Coordinates of every texel in its tile, in texels, and the tile it lies on.
    u = (np.arange(cols) + phase[0]) % period
    v = (np.arange(rows) + phase[1]) % period
    tile_col = ((np.arange(cols) + phase[0]) // period).astype(np.int64)
    tile_row = ((np.arange(rows) + phase[1]) // period).astype(np.int64)
    grout_px = GROUT_M / texel_m
    # Grout: within half its width of the tile boundary, with soft (one-texel) edges.
    edge_u = np.minimum(u, period - u)
    edge_v = np.minimum(v, period - v)
    grout_u = np.clip(grout_px / 2 + 0.5 - edge_u, 0.0, 1.0)
    grout_v = np.clip(grout_px / 2 + 0.5 - edge_v, 0.0, 1.0)
    grout = np.maximum(grout_u[None, :], grout_v[:, None]).astype(np.float32)
    # The bevel darkens the tile towards its edges.
    bevel_px = BEVEL_M / texel_m
    inner_u = np.clip((edge_u - grout_px / 2) / bevel_px, 0.0, 1.0)
    inner_v = np.clip((edge_v - grout_px / 2) / bevel_px, 0.0, 1.0)
    bevel = np.log1p(-BEVEL_DARKEN * (1.0 - np.minimum(inner_u[None, :], inner_v[:, None])))
    field = bevel.astype(np.float32)
    n_rows, n_cols = int(tile_row.max()) + 1, int(tile_col.max()) + 1
    design_of = rng.integers(0, DESIGNS, (n_rows, n_cols))
    turn_of = rng.integers(0, 4, (n_rows, n_cols))
    shade_of = rng.normal(0.0, TILE_SHADE_SD, (n_rows, n_cols))
    col_starts = np.flatnonzero(np.diff(tile_col, prepend=-1))
    row_starts = np.flatnonzero(np.diff(tile_row, prepend=-1))
    col_ends = [*col_starts[1:], cols]
    row_ends = [*row_starts[1:], rows]
    for r0, r1 in zip(row_starts, row_ends, strict=True):
        tr = int(tile_row[r0])
        for c0, c1 in zip(col_starts, col_ends, strict=True):
            tc = int(tile_col[c0])
            print_ = designs[int(design_of[tr, tc])][int(turn_of[tr, tc])]
            iu = np.minimum(u[c0:c1].astype(np.int64), side - 1)
            iv = np.minimum(v[r0:r1].astype(np.int64), side - 1)
            field[r0:r1, c0:c1] += print_[np.ix_(iv, iu)] * np.float32(PRINT_GAIN) + np.float32(
                shade_of[tr, tc]
            )
    gloss = np.asarray(np.round(255 * TILE_GLOSS * (1.0 - grout)), np.uint8)
    return field, grout, gloss
