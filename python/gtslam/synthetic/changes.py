"""Low-dynamic change between sessions: tape laid on the floor, and wear.

Before each session new tape is laid on top of the old (changes are cumulative), in single
strips and in patches of parallel strips, in a few colours per session, until most of the
floor is covered by the last session. Tape is drawn in its own frame, then warped onto the
floor: soft, slightly ragged edges, torn ends, the crepe or sheen of its material, and the
shading of the carpet pile it follows, and the lettering of printed tape. Wear adds stains
(darkened, tinted blotches) and scuffs (contrast lost towards the local mean).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.synthetic.surface import Floor, smooth_noise, world_from_texel


@dataclass(frozen=True, slots=True)
class Tape:
    """A kind of tape: colour (BGR), contrast of its own texture (crepe), opacity, how much of
    the pile's relief shows through it and blurred by how much (thick tape bridges the tufts)
    [m], its gloss (0 matte, 1 a mirror) and the widths it is sold in [m].

    Printed tape carries ``print_text`` in ``print_bgr`` along its centre line, the lettering
    ``print_height`` of the tape's width tall, repeated every ``print_repeat_m`` [m]: the print
    of a roll is the same on every strip cut from it (each strip starts at a random phase).
    """

    bgr: tuple[int, int, int]
    crepe: float
    opacity: float
    relief: float
    bridge_m: float
    gloss: float
    widths_m: tuple[float, ...]
    print_text: str = ""
    print_bgr: tuple[int, int, int] = (24, 22, 22)
    print_height: float = 0.45
    print_repeat_m: float = 0.3


#: The tapes on the shelf: thin crepe-paper masking and painter's tapes that follow the pile,
#: and thicker, glossier vinyl ones that smooth it.
TAPES = (
    Tape((160, 205, 222), 0.07, 0.93, 1.0, 0.0005, 0.04, (0.018, 0.024, 0.036, 0.048)),
    Tape((190, 112, 42), 0.06, 0.95, 1.0, 0.0005, 0.06, (0.024, 0.036, 0.048)),  # painter's
    Tape((40, 200, 236), 0.04, 0.96, 0.7, 0.0015, 0.5, (0.048, 0.072)),  # yellow vinyl
    Tape((44, 38, 186), 0.03, 0.97, 0.7, 0.0015, 0.55, (0.048, 0.072)),  # red vinyl
    Tape((72, 150, 44), 0.03, 0.97, 0.7, 0.0015, 0.55, (0.048, 0.072)),  # green vinyl
    Tape((226, 232, 234), 0.04, 0.92, 0.7, 0.0015, 0.4, (0.048, 0.072)),  # white vinyl
    Tape((34, 30, 30), 0.03, 0.98, 0.7, 0.001, 0.55, (0.018, 0.024)),  # black electrical
    Tape((36, 122, 236), 0.04, 0.96, 0.7, 0.0015, 0.5, (0.048, 0.072)),  # orange vinyl
    Tape((172, 170, 166), 0.05, 0.98, 0.8, 0.001, 0.35, (0.048,)),  # silver duct tape
)
#: Printed floor-marking tapes, low in texture but each with its lettering repeated every
#: 0.3 m on every strip of the roll: black on yellow vinyl, red on white vinyl, white on blue
#: painter's tape. Their lettering looks alike wherever the tape is laid.
PRINTED_TAPES = (
    Tape((40, 200, 236), 0.02, 0.96, 0.7, 0.0015, 0.5, (0.048, 0.072), "CAUTION", (24, 22, 22)),
    Tape((226, 232, 234), 0.02, 0.92, 0.7, 0.0015, 0.4, (0.048,), "FRAGILE", (40, 30, 190)),
    Tape((190, 112, 42), 0.03, 0.95, 1.0, 0.0005, 0.06, (0.036, 0.048), "LAB 3", (230, 232, 234)),
)
#: Tape's gloss varies with the relief it shows by this factor per unit of relief.
GLOSS_RELIEF = 1.2


@dataclass(frozen=True, slots=True)
class Strip:
    """One strip of tape: centre [m, world], direction [rad], size [m], kind, texture seed."""

    centre_m: tuple[float, float]
    angle_rad: float
    length_m: float
    width_m: float
    tape: Tape
    seed: int


@dataclass(frozen=True, slots=True)
class Blot:
    """Wear: a stain (``fade == 0``) darkening by ``darken`` or a scuff fading contrast."""

    centre_m: tuple[float, float]
    radius_m: float
    darken: float
    fade: float
    seed: int


@dataclass(frozen=True, slots=True)
class Change:
    """What is added to the floor before one session."""

    strips: tuple[Strip, ...] = ()
    blots: tuple[Blot, ...] = ()


@dataclass(frozen=True, slots=True)
class TapeStyle:
    """How tape is laid: the chance a piece is a patch of ``patch_strips`` parallel strips,
    strip lengths [m] for single strips and patches, the chance a piece follows the room's
    axes (within ``axis_jitter_deg``), colours per session chosen from ``tapes`` (or, per
    session, from ``tapes_by_session`` when it is not empty: the shelf changes over time), and
    wear blots per session."""

    patch_probability: float = 0.45
    patch_strips: tuple[int, int] = (3, 10)
    strip_length_m: tuple[float, float] = (0.3, 2.2)
    patch_length_m: tuple[float, float] = (0.25, 1.0)
    axis_probability: float = 0.6
    axis_jitter_deg: float = 4.0
    colours_per_session: tuple[int, int] = (2, 3)
    blots_per_session: tuple[int, int] = (1, 4)
    tapes: tuple[Tape, ...] = TAPES
    tapes_by_session: tuple[tuple[Tape, ...], ...] = ()


def plan_changes(
    bounds_m: tuple[float, float, float, float],
    coverage: Sequence[float],
    rngs: Sequence[np.random.Generator],
    style: TapeStyle = TapeStyle(),
) -> list[Change]:
    """Plan what is added before each session so that tape covers about ``coverage[k]`` of the
    floor in session k (cumulative, non-decreasing; ``coverage[0]`` is usually 0).

    Pieces land uniformly at random, so the expected covered fraction after laying a total
    area a on a floor of area A is ``1 - (1 - c) exp(-a / A)``; each session lays the area that
    lifts the previous coverage to the target. ``rngs`` holds one generator per session.
    """
    if any(b < a for a, b in itertools.pairwise(coverage)) or not all(0 <= c < 1 for c in coverage):
        raise ValueError(f"coverage must be non-decreasing fractions in [0, 1), got {coverage}")
    x_min, y_min, x_max, y_max = bounds_m
    area = (x_max - x_min) * (y_max - y_min)
    changes, previous = [], 0.0
    if style.tapes_by_session and len(style.tapes_by_session) != len(coverage):
        raise ValueError("tapes_by_session needs one entry per session")
    shelves = style.tapes_by_session or (style.tapes,) * len(coverage)
    for target, rng, shelf in zip(coverage, rngs, shelves, strict=True):
        budget = area * math.log((1 - previous) / (1 - target))
        previous = target
        strips: list[Strip] = []
        if budget > 0:
            kinds = rng.choice(
                len(shelf),
                min(len(shelf), int(rng.integers(*style.colours_per_session, endpoint=True))),
                replace=False,
            )
            while budget > 0:
                piece = _piece(bounds_m, shelf[int(rng.choice(kinds))], style, rng)
                budget -= sum(s.length_m * s.width_m for s in piece)
                strips.extend(piece)
        blots = (
            tuple(
                _blot(bounds_m, rng)
                for _ in range(int(rng.integers(*style.blots_per_session, endpoint=True)))
            )
            if strips
            else ()
        )
        changes.append(Change(strips=tuple(strips), blots=blots))
    return changes


def _piece(
    bounds_m: tuple[float, float, float, float],
    tape: Tape,
    style: TapeStyle,
    rng: np.random.Generator,
) -> list[Strip]:
    """A single strip or a patch of parallel, slightly irregular strips of one tape."""
    x_min, y_min, x_max, y_max = bounds_m
    centre = np.array([rng.uniform(x_min, x_max), rng.uniform(y_min, y_max)])
    if rng.random() < style.axis_probability:
        quarter = int(rng.integers(0, 4))
        angle = quarter * math.pi / 2 + math.radians(float(rng.normal(0, style.axis_jitter_deg)))
    else:
        angle = float(rng.uniform(0, math.pi))
    width = float(rng.choice(tape.widths_m))
    patch = rng.random() < style.patch_probability
    count = int(rng.integers(*style.patch_strips, endpoint=True)) if patch else 1
    length = rng.uniform(*(style.patch_length_m if patch else style.strip_length_m))
    along = np.array([math.cos(angle), math.sin(angle)])
    across = np.array([-along[1], along[0]])
    strips, offset = [], 0.0
    for _ in range(count):
        shift = rng.normal(0, 0.01) if patch else 0.0
        position = centre + (offset - (count - 1) * width / 2) * across + shift * along
        strips.append(
            Strip(
                centre_m=(float(position[0]), float(position[1])),
                angle_rad=float(angle + rng.normal(0, math.radians(0.6))),
                length_m=float(length * rng.uniform(0.95, 1.05)),
                width_m=width,
                tape=tape,
                seed=int(rng.integers(2**63)),
            )
        )
        offset += width * rng.uniform(0.9, 1.08)  # neighbours overlap a little or leave a gap
    return strips


def _blot(bounds_m: tuple[float, float, float, float], rng: np.random.Generator) -> Blot:
    x_min, y_min, x_max, y_max = bounds_m
    scuff = rng.random() < 0.5
    return Blot(
        centre_m=(float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max))),
        radius_m=float(rng.uniform(0.05, 0.25)),
        darken=0.0 if scuff else float(rng.uniform(0.12, 0.3)),
        fade=float(rng.uniform(0.3, 0.6)) if scuff else 0.0,
        seed=int(rng.integers(2**63)),
    )


#: A texel changed visibly when its colour moved by more than this many DN (Euclidean in BGR,
#: averaged over a Gaussian of one texel, so that a scuff's faded texture counts as a whole).
VISIBLE_DN = 16.0


@dataclass(frozen=True, slots=True, eq=False)
class ChangeMask:
    """What changed visibly on the floor before ``session``: ``tape`` and ``wear`` are
    ``(rows, cols)`` bool masks over the floor's texels (the :class:`~gtslam.synthetic.
    surface.Floor` layout: rows grow with world y; :meth:`world_from_texel`), the texels whose
    colour moved by more than :data:`VISIBLE_DN` under new tape and under new stains or scuffs
    (not covered by new tape); ``change`` holds the strips and blots themselves (world
    geometry). Tape laid on tape that looks alike is not a visible change."""

    session: int
    tape: NDArray[np.bool_]
    wear: NDArray[np.bool_]
    change: Change
    texel_m: float
    origin_m: tuple[float, float]

    @property
    def changed(self) -> NDArray[np.bool_]:
        """Every texel that changed visibly (tape or wear)."""
        return np.asarray(self.tape | self.wear)

    def world_from_texel(self) -> NDArray[np.float64]:
        """3x3 matrix taking texel-centre coordinates ``(c, r, 1)`` to world ``(x, y, 1)`` [m]."""
        return world_from_texel(self.texel_m, self.origin_m)


def _visible(before: NDArray[np.uint8], after: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Texels whose colour moved by more than :data:`VISIBLE_DN` (one texel's Gaussian)."""
    difference = after.astype(np.float32) - before.astype(np.float32)
    distance = np.sqrt(np.einsum("ijk,ijk->ij", difference, difference))
    smoothed = cv2.GaussianBlur(distance, (0, 0), 1.0)
    return np.asarray(smoothed > VISIBLE_DN)


def change_mask(floor: Floor, change: Change, session: int) -> ChangeMask:
    """Paint ``change`` into ``floor`` in place (as :func:`apply_change`: blots, then tape)
    and return what changed visibly."""
    before = floor.texels.copy()
    apply_change(floor, Change(blots=change.blots))
    worn = floor.texels.copy()
    apply_change(floor, Change(strips=change.strips))
    changed = _visible(before, floor.texels)
    tape = changed & _visible(worn, floor.texels)
    return ChangeMask(session, tape, changed & ~tape, change, floor.texel_m, floor.origin_m)


def apply_change(floor: Floor, change: Change) -> None:
    """Paint ``change`` into the floor's texels and gloss in place: blots, then tape on top."""
    for blot in change.blots:
        _paint_blot(floor, blot)
    for strip in change.strips:
        _paint_strip(floor, strip)


#: Length of the pieces a strip is painted in [m] (keeps bounding boxes tight for any angle).
PIECE_M = 0.12
#: Width of the soft tape edge [texels]; amplitude and length scale of the raggedness of cut
#: edges and of torn ends [m].
EDGE_TEXELS = 0.8
RAGGED_M, RAGGED_SCALE_M = 0.0004, 0.002
TORN_M, TORN_SCALE_M = 0.0012, 0.001
#: Margin of the strip's own raster around the strip [texels].
PAD = 3


def _paint_strip(floor: Floor, strip: Strip) -> None:
    """Draw the strip in its own frame, warp it onto the floor piece by piece and blend it."""
    local = _strip_texture(strip, floor.texel_m)
    local_from_texel = _strip_from_world(strip, floor.texel_m) @ floor.world_from_texel()
    c, s = math.cos(strip.angle_rad), math.sin(strip.angle_rad)
    along, normal = np.array([c, s]), np.array([-s, c])
    start = np.array(strip.centre_m) - along * strip.length_m / 2
    reach = strip.width_m / 2 + 4 * RAGGED_M + PAD * floor.texel_m
    pieces = max(1, math.ceil(strip.length_m / PIECE_M))
    for piece in range(pieces):
        a = piece / pieces * strip.length_m - PAD * floor.texel_m
        b = (piece + 1) / pieces * strip.length_m + PAD * floor.texel_m
        corners = np.array(
            [start + along * d + normal * e for d in (a, b) for e in (-reach, reach)]
        )
        window = _window(floor, corners)
        if window is None:
            continue
        rows, cols = window
        shift = np.array([[1.0, 0.0, cols.start], [0.0, 1.0, rows.start], [0.0, 0.0, 1.0]])
        warped = cv2.warpAffine(
            local,
            local_from_texel @ shift,
            (cols.stop - cols.start, rows.stop - rows.start),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0.0, 0.0, 0.0, 0.0),
        )
        _blend_tape(floor, window, np.asarray(warped, np.float32), strip.tape)


def _strip_texture(strip: Strip, texel_m: float) -> NDArray[np.float32]:
    """The strip in its own raster (rows along it, columns across, ``PAD`` texels of margin):
    channel 0 its alpha (soft ragged edges, torn ends, opacity), channel 1 its shading (crepe
    wrinkles across the strip and grain)."""
    rng = np.random.default_rng(strip.seed)
    n_s = math.ceil(strip.length_m / texel_m) + 2 * PAD
    n_t = math.ceil(strip.width_m / texel_m) + 2 * PAD
    s = ((np.arange(n_s) - PAD + 0.5) * texel_m)[:, None]  # local coordinates of the centres
    t = ((np.arange(n_t) - PAD + 0.5) * texel_m - strip.width_m / 2)[None, :]
    sides = _noise_lines(rng, 2, n_s, RAGGED_SCALE_M / texel_m) * np.float32(RAGGED_M)
    ends = _noise_lines(rng, 2, n_t, TORN_SCALE_M / texel_m) * np.float32(TORN_M)
    half, soft = strip.width_m / 2, EDGE_TEXELS * texel_m

    def inside(distance: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.clip(distance / soft + 0.5, 0.0, 1.0)

    alpha = (
        inside(half + sides[0][:, None] - t)
        * inside(half + sides[1][:, None] + t)
        * inside(s - ends[0][None, :])
        * inside(strip.length_m - s + ends[1][None, :])
        * strip.tape.opacity
    )
    crepe = smooth_noise(rng, (n_s, n_t), 0.6) * np.float32(0.5)
    crepe += _noise_lines(rng, 1, n_s, 0.8)[0][:, None] * np.float32(0.7)
    shade = crepe * np.float32(strip.tape.crepe) + np.float32(1.0)
    if not strip.tape.print_text:
        return np.dstack([alpha.astype(np.float32), shade])
    return np.dstack([alpha.astype(np.float32), shade, _print(strip, n_s, n_t, texel_m, rng)])


def _print(
    strip: Strip, n_s: int, n_t: int, texel_m: float, rng: np.random.Generator
) -> NDArray[np.float32]:
    """The ink coverage (0 to 1) of a printed strip in its raster: the tape's lettering along
    the centre line, repeated from a random phase."""
    tape = strip.tape
    font, thickness = cv2.FONT_HERSHEY_DUPLEX, max(1, round(0.06 * strip.width_m / texel_m))
    height = max(1, round(tape.print_height * strip.width_m / texel_m))
    scale = cv2.getFontScaleFromHeight(font, height, thickness)
    repeat = tape.print_repeat_m / texel_m
    # Drawn with the text running along the strip (columns of the canvas), then turned so
    # that rows run along it as in the strip's raster.
    canvas = np.zeros((n_t, n_s), np.uint8)
    baseline = (n_t + height) // 2
    for start in np.arange(PAD - rng.uniform(0, repeat), n_s, repeat):
        cv2.putText(
            canvas,
            tape.print_text,
            (round(start), baseline),
            font,
            scale,
            255,
            thickness,
            cv2.LINE_AA,
        )
    return np.ascontiguousarray(canvas.T[:, ::-1], np.float32) * np.float32(1 / 255)


def _strip_from_world(strip: Strip, texel_m: float) -> NDArray[np.float64]:
    """2x3 affine map from world (x, y, 1) to the cv2 coordinates (column, row) of the strip's
    raster: column across the strip, row along it."""
    c, s = math.cos(strip.angle_rad), math.sin(strip.angle_rad)
    x0 = strip.centre_m[0] - c * strip.length_m / 2
    y0 = strip.centre_m[1] - s * strip.length_m / 2
    half = strip.width_m / 2
    return np.array(
        [
            [-s / texel_m, c / texel_m, (s * x0 - c * y0 + half) / texel_m + PAD - 0.5],
            [c / texel_m, s / texel_m, (-c * x0 - s * y0) / texel_m + PAD - 0.5],
        ]
    )


def _noise_lines(
    rng: np.random.Generator, count: int, length: int, sigma_texels: float
) -> NDArray[np.float32]:
    """``count`` independent 1-D noise lines of ``length``, Gaussian-filtered along their length
    by ``sigma_texels``, with unit variance."""
    sigma = max(sigma_texels, 0.3)
    kernel = cv2.getGaussianKernel(2 * math.ceil(4 * sigma) + 1, sigma, cv2.CV_32F)
    white = rng.standard_normal((count, length), dtype=np.float32)
    lines = cv2.sepFilter2D(
        white, cv2.CV_32F, kernel, np.ones((1, 1), np.float32), borderType=cv2.BORDER_REFLECT
    )
    return np.asarray(lines, np.float32) / np.float32(math.sqrt(float(np.sum(kernel**2))))


def _window(floor: Floor, points_m: NDArray[np.float64]) -> tuple[slice, slice] | None:
    """The floor's (rows, cols) window bounding world ``points_m`` (``None`` if off the floor)."""
    rows, cols = floor.shape
    x0, y0 = floor.origin_m
    col = (points_m[:, 0] - x0) / floor.texel_m
    row = (points_m[:, 1] - y0) / floor.texel_m
    c0, c1 = max(0, math.floor(col.min())), min(cols, math.ceil(col.max()) + 1)
    r0, r1 = max(0, math.floor(row.min())), min(rows, math.ceil(row.max()) + 1)
    return None if c1 <= c0 or r1 <= r0 else (slice(r0, r1), slice(c0, c1))


def _blend_tape(
    floor: Floor, window: tuple[slice, slice], warped: NDArray[np.float32], tape: Tape
) -> None:
    """Blend tape (alpha and shade channels of ``warped``) over the floor in ``window``."""
    alpha = np.ascontiguousarray(warped[..., 0])
    if not alpha.any():
        return
    relief = cv2.GaussianBlur(
        floor.relief[window].astype(np.float32), (0, 0), max(tape.bridge_m / floor.texel_m, 0.3)
    )
    shade = warped[..., 1] * (relief * np.float32(tape.relief / 127.0) + np.float32(1.0))
    region = floor.texels[window]
    mixed = region.astype(np.float32)
    mixed *= (1.0 - alpha)[..., None]
    colour = np.array(tape.bgr, np.float32)
    if warped.shape[2] > 2:  # printed: the ink's colour where it covers the tape
        ink = np.array(tape.print_bgr, np.float32) - colour
        colour = colour + warped[..., 2:3] * ink
    mixed += (alpha * shade)[..., None] * colour
    region[...] = np.clip(mixed, 0, 255)
    # Tape over the tops of tufts shines more than in the hollows between them.
    shine = np.float32(255 * tape.gloss) * (relief * np.float32(GLOSS_RELIEF / 127.0) + 1.0)
    gloss = floor.gloss[window]
    gloss[...] = np.clip(gloss * (1.0 - alpha) + alpha * shine, 0, 255)


def _paint_blot(floor: Floor, blot: Blot) -> None:
    """Darken and slightly yellow (stain) or fade towards the local mean (scuff) a blotch."""
    reach = 1.5 * blot.radius_m
    centre = np.array(blot.centre_m)
    window = _window(floor, np.array([centre - reach, centre + reach]))
    if window is None:
        return
    rows, cols = window
    x0, y0 = floor.origin_m
    x = x0 + (np.arange(cols.start, cols.stop) + 0.5) * floor.texel_m - centre[0]
    y = y0 + (np.arange(rows.start, rows.stop) + 0.5) * floor.texel_m - centre[1]
    distance = np.sqrt(x[None, :] ** 2 + y[:, None] ** 2) / blot.radius_m
    rng = np.random.default_rng(blot.seed)
    wobble = smooth_noise(rng, distance.shape, 0.3 * blot.radius_m / floor.texel_m)
    mask = np.clip((1.0 - distance + 0.25 * wobble) / 0.3, 0, 1).astype(np.float32)[..., None]
    region = floor.texels[window]
    values = region.astype(np.float32)
    if blot.fade > 0:
        mean = np.asarray(cv2.GaussianBlur(values, (0, 0), 0.004 / floor.texel_m), np.float32)
        values += (mean - values) * (blot.fade * mask)
    if blot.darken > 0:
        values *= 1.0 - blot.darken * mask * np.array([1.3, 1.0, 0.85], np.float32)
    region[...] = np.clip(values, 0, 255)
