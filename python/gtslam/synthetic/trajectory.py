"""Robot paths for the sessions: similar but not identical sweeps of the floor.

Every session starts near the same corner and follows a route of perturbed patterns (a
lawnmower along x, one along y, a loop around the area, repeated), so areas are revisited
within and across sessions. As in the paper's protocol the robot stops at each pose, and each
step is chosen so that successive images overlap by a target fraction drawn from
:attr:`PathStyle.overlap` (the field of view moved by both poses, intersected), with the turn
between frames limited to :attr:`PathStyle.max_turn_deg`. Every footprint stays on the floor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gtslam._deprecation import alias_getattr
from gtslam.camera import Camera
from gtslam.geometry import overlap_areas, signed_area
from gtslam.se2 import transform_polygons

#: Spacing of the dense route samples [m].
SAMPLE_M = 0.005


@dataclass(frozen=True, slots=True)
class PathStyle:
    """How the robot is driven.

    ``row_spacing_m``: distance between lawnmower rows; ``turn_radius_m``: radius of the
    route's corners; ``overlap``: range of the target overlap of successive footprints
    (fraction of the footprint area), replaced with probability ``low_overlap_probability``
    by the range ``low_overlap`` (a hard step); ``max_step_m`` and ``max_turn_deg``: the
    longest move and the largest turn between frames; ``perturb_m``: how far waypoints move
    between sessions; ``wander_m`` / ``wander_deg``: the smooth deviation of the robot from its
    route (the operator's imprecision) in position and heading; ``wander_period_m``: its
    length scale.
    """

    row_spacing_m: float = 0.9
    turn_radius_m: float = 0.45
    overlap: tuple[float, float] = (0.3, 0.45)
    low_overlap: tuple[float, float] = (0.17, 0.23)
    low_overlap_probability: float = 0.0
    max_step_m: float = 0.39
    max_turn_deg: float = 30.0
    perturb_m: float = 0.12
    wander_m: float = 0.04
    wander_deg: float = 4.0
    wander_period_m: float = 0.7


def plan_sessions(
    camera: Camera,
    floor_bounds_m: tuple[float, float, float, float],
    frame_counts: Sequence[int],
    rngs: Sequence[np.random.Generator],
    style: PathStyle = PathStyle(),
    overlap_camera: Camera | None = None,
) -> list[NDArray[np.float64]]:
    """Plan one path per session: ``(N_k, 3)`` arrays of robot poses ``(x, y, theta)``.

    ``floor_bounds_m`` is ``(x_min, y_min, x_max, y_max)``; ``rngs`` holds one generator per
    session. Every footprint of ``camera`` stays on the floor; the overlap of successive
    footprints is that of ``overlap_camera`` (default ``camera``; a lens's rectified camera,
    whose view is what the features see). Raises ``ValueError`` if the floor is too small for
    the camera's footprint.
    """
    footprint = camera.footprint()
    stepping = footprint if overlap_camera is None else overlap_camera.footprint()
    margin = float(np.linalg.norm(footprint, axis=1).max()) + style.wander_m + 0.01
    x_min, y_min, x_max, y_max = floor_bounds_m
    region = (x_min + margin, y_min + margin, x_max - margin, y_max - margin)
    if region[2] - region[0] < style.row_spacing_m or region[3] - region[1] < style.row_spacing_m:
        raise ValueError(
            f"a floor of {x_max - x_min:.2f} m x {y_max - y_min:.2f} m is too small for a "
            f"camera footprint reaching {margin:.2f} m from the robot"
        )
    paths = []
    for count, rng in zip(frame_counts, rngs, strict=True):
        route = _route(region, style, rng, length_m=1.25 * count * style.max_step_m + 2.0)
        paths.append(_walk(route, stepping, count, style, rng))
    return paths


def _dense_route(
    waypoints: NDArray[np.float64], style: PathStyle, rng: np.random.Generator
) -> NDArray[np.float64]:
    """The filleted route sampled every ``SAMPLE_M``: ``(M, 3)`` poses heading along it (angle
    unwrapped), moved by a smooth random wander in position and heading."""
    points = _fillet(waypoints, style.turn_radius_m)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.arange(0.0, arc[-1], SAMPLE_M)
    x, y = np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])
    heading = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    knots = np.arange(0.0, arc[-1] + 2 * style.wander_period_m, style.wander_period_m)
    lateral = np.interp(s, knots, rng.uniform(-1, 1, len(knots)) * style.wander_m)
    turn = np.interp(s, knots, rng.uniform(-1, 1, len(knots)) * math.radians(style.wander_deg))
    return np.column_stack(
        [x - lateral * np.sin(heading), y + lateral * np.cos(heading), heading + turn]
    )


def _walk(
    route: NDArray[np.float64],
    footprint: NDArray[np.float64],
    count: int,
    style: PathStyle,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Step along ``route`` until the footprints overlap by a target fraction, turning by at
    most ``max_turn_deg`` per step (in tight turns the heading lags the route's, then catches
    up)."""
    area = abs(signed_area(footprint))
    max_turn = math.radians(style.max_turn_deg)
    reach = round(style.max_step_m / SAMPLE_M)
    index, pose = 0, route[0]
    poses = [pose]
    for _ in range(count - 1):
        ahead = route[index + 1 : index + 1 + reach].copy()
        if len(ahead) == 0:
            raise RuntimeError("the route is too short for the requested frame count")
        ahead[:, 2] = pose[2] + np.clip(ahead[:, 2] - pose[2], -max_turn, max_turn)
        current = transform_polygons(footprint, pose[None])[0]
        overlap = overlap_areas(current, transform_polygons(footprint, ahead)) / area
        target = rng.uniform(*style.overlap)
        if style.low_overlap_probability > 0 and rng.random() < style.low_overlap_probability:
            target = rng.uniform(*style.low_overlap)
        below = np.flatnonzero(overlap <= target)
        step = int(below[0]) if len(below) else len(ahead) - 1
        index, pose = index + step + 1, ahead[step]
        poses.append(pose)
    path = np.array(poses)
    path[:, 2] = np.angle(np.exp(1j * path[:, 2]))
    return path


def _route(
    region: tuple[float, float, float, float],
    style: PathStyle,
    rng: np.random.Generator,
    length_m: float,
) -> NDArray[np.float64]:
    """Repeated perturbed patterns from near the region's first corner, at least ``length_m``
    long; each pattern starts where the previous one ended, so the route has no short legs."""
    corner = (0, 0)
    x, y = _corner_point(region, corner)
    jitter = rng.uniform(0, style.perturb_m / 2, 2)
    position = (x + float(jitter[0]), y + float(jitter[1]))
    waypoints = [position]
    patterns = ("rows", "columns", "loop")
    total, turn = 0.0, 0
    while total < length_m:
        kind = patterns[turn % len(patterns)]
        if kind == "loop":
            points = _loop(region, corner, position, style, rng)
        else:
            points, corner = _lawnmower(region, kind == "rows", corner, position, style, rng)
        total += float(np.linalg.norm(np.diff([position, *points], axis=0), axis=1).sum())
        waypoints.extend(points)
        position = points[-1]
        turn += 1
    return _dense_route(np.array(waypoints), style, rng)


def _corner_point(
    region: tuple[float, float, float, float], corner: tuple[int, int]
) -> tuple[float, float]:
    x_min, y_min, x_max, y_max = region
    return (x_max if corner[0] else x_min, y_max if corner[1] else y_min)


def _lawnmower(
    region: tuple[float, float, float, float],
    along_x: bool,
    corner: tuple[int, int],
    start: tuple[float, float],
    style: PathStyle,
    rng: np.random.Generator,
) -> tuple[list[tuple[float, float]], tuple[int, int]]:
    """Rows (``along_x``) or columns swept from ``start`` near ``corner`` to the opposite side;
    returns the waypoints after ``start`` and the corner where the sweep ends."""
    x_min, y_min, x_max, y_max = region
    lo_a, hi_a, lo_c, hi_c = (
        (x_min, x_max, y_min, y_max) if along_x else (y_min, y_max, x_min, x_max)
    )
    flip_across, flip_along = (corner[1], corner[0]) if along_x else (corner[0], corner[1])
    rows = max(2, round((hi_c - lo_c) / style.row_spacing_m) + 1)
    across = np.linspace(lo_c, hi_c, rows)
    across[1:-1] += rng.uniform(-0.5, 0.5, rows - 2) * style.perturb_m
    if flip_across:
        across = across[::-1]
    across[0] = start[1] if along_x else start[0]
    forward = not flip_along
    points: list[tuple[float, float]] = []
    for row, c in enumerate(across):
        shrink = rng.uniform(0, style.perturb_m, 2)
        low, high = lo_a + float(shrink[0]), hi_a - float(shrink[1])
        ends = (low, high) if forward else (high, low)
        for a in ends[1:] if row == 0 else ends:
            points.append((a, float(c)) if along_x else (float(c), a))
        forward = not forward
    end_along, end_across = int(not forward), 1 - flip_across
    return points, ((end_along, end_across) if along_x else (end_across, end_along))


def _loop(
    region: tuple[float, float, float, float],
    corner: tuple[int, int],
    start: tuple[float, float],
    style: PathStyle,
    rng: np.random.Generator,
) -> list[tuple[float, float]]:
    """A loop around the region from ``start`` near ``corner`` back to ``start``, the other
    corners pulled in at random.

    It leaves along x and comes back along y, so it turns by 90° after a sweep of columns and
    before a sweep of rows (never a reversal).
    """
    order = [(0, 0), (1, 0), (1, 1), (0, 1)]
    if corner[0] != corner[1]:
        order = order[::-1]
    first = order.index(corner)
    points = []
    for step in range(1, 4):
        cx, cy = order[(first + step) % 4]
        x, y = _corner_point(region, (cx, cy))
        inset = rng.uniform(0, style.perturb_m, 2)
        points.append(
            (
                x - float(inset[0]) if cx else x + float(inset[0]),
                y - float(inset[1]) if cy else y + float(inset[1]),
            )
        )
    points.append(start)
    return points


def _fillet(points: NDArray[np.float64], radius_m: float) -> NDArray[np.float64]:
    """The polyline with each corner replaced by a circular arc of up to ``radius_m``.

    The radius shrinks where the neighbouring segments are too short for it (each arc takes
    at most half of either segment), so the curve's tangent is continuous.
    """
    out = [points[0]]
    for previous, corner, following in zip(points[:-2], points[1:-1], points[2:], strict=True):
        d_in, d_out = corner - previous, following - corner
        len_in, len_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
        d_in, d_out = d_in / len_in, d_out / len_out
        turn = math.atan2(d_in[0] * d_out[1] - d_in[1] * d_out[0], float(d_in @ d_out))
        if abs(turn) < 1e-6:
            out.append(corner)
            continue
        cut = min(radius_m * math.tan(abs(turn) / 2), len_in / 2, len_out / 2)
        radius = cut / math.tan(abs(turn) / 2)
        start = corner - cut * d_in
        normal = np.array([-d_in[1], d_in[0]]) * math.copysign(1.0, turn)
        centre = start + radius * normal
        angles = np.linspace(0.0, turn, max(2, math.ceil(abs(turn) * radius / SAMPLE_M)))
        offset = start - centre
        c, s = np.cos(angles), np.sin(angles)
        arc = centre + np.column_stack(
            [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]]
        )
        out.extend(arc)
    out.append(points[-1])
    return np.array(out)


__getattr__ = alias_getattr(
    "gtslam.synthetic.trajectory",
    {"footprints_in_world": ("gtslam.se2.transform_polygons", lambda: transform_polygons)},
)
