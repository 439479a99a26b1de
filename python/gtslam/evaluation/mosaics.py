"""Floor mosaics and the change map (docs/method.md §16) as figures: the report's (one run's
estimated poses, every session, the first against the last) and the change picture that
``gtslam mosaic --compare`` draws beside the KLD wear map."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.dataset import Dataset
from gtslam.evaluation import paths, plots
from gtslam.evaluation.names import label
from gtslam.evaluation.rundata import RunData
from gtslam.evaluation.wear import WearGrid, image_centres, wear_grid
from gtslam.methods import METHODS
from gtslam.mosaic import (
    ChangeMap,
    Mosaic,
    MosaicGrid,
    build_mosaic,
    compare_mosaics,
    footprints,
    tint_changes,
    write_png,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "DISPLAY_PX",
    "REPORT_MM_PER_PX",
    "change_figure",
    "choose_run",
    "report_mosaics",
    "session_wear",
]

log = logging.getLogger(__name__)

#: The report's mosaic pixel [mm]: coarse enough to keep ``gtslam evaluate`` fast (the
#: images are shrunk to it first), fine enough to show tape.
REPORT_MM_PER_PX = 2.0
#: The longest side [px] of a mosaic as a figure shows it (shrunk with ``INTER_AREA``).
DISPLAY_PX = 1400


def _covered_window(mask: NDArray[np.bool_]) -> tuple[slice, slice]:
    """The rows and columns bounding the true pixels of ``mask`` (all of it if none)."""
    rows, columns = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return slice(0, mask.shape[0]), slice(0, mask.shape[1])
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(columns[0]), int(columns[-1]) + 1)


def _display(image_bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``image_bgr`` as RGB, shrunk so that its longer side is at most :data:`DISPLAY_PX`."""
    height, width = image_bgr.shape[:2]
    factor = DISPLAY_PX / max(height, width)
    if factor < 1:
        size = (max(1, round(width * factor)), max(1, round(height * factor)))
        image_bgr = np.asarray(cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA))
    return np.ascontiguousarray(image_bgr[..., ::-1])


def session_wear(
    camera: Camera,
    poses: NDArray[np.float64],
    scores: NDArray[np.float64] | None,
    cell_m: float,
) -> WearGrid | None:
    """The wear grid of one session's frames (KLD ``scores`` at their image centres from
    ``poses``), or ``None`` when no frame has both a pose and a score."""
    if scores is None or len(scores) != len(poses):
        return None
    keep = np.isfinite(scores) & np.isfinite(poses).all(axis=1)
    if not keep.any():
        return None
    return wear_grid({0: image_centres(poses[keep], camera)}, {0: scores[keep]}, cell_m)


def change_figure(
    change: ChangeMap, later: Mosaic, wear: WearGrid | None, cell_m: float, note: str = ""
) -> Figure:
    """The later mosaic with the changed pixels tinted beside the wear map of ``cell_m``
    cells (``None``: the change map alone), both cropped to where the mosaics were compared,
    titled with the sessions and the changed share (and ``note``)."""
    rows, columns = _covered_window(change.common if change.common.any() else later.covered)
    tinted = tint_changes(later.image[rows, columns], change.mask[rows, columns])
    bounds = later.grid.window(rows, columns).bounds_m
    first, last = (", ".join(map(str, s)) for s in change.sessions)
    title = (
        f"Session {last} against session {first}: changed in magenta\n"
        f"({change.changed_fraction:.1%} of the floor both saw{note})"
    )
    wear_title = f"KLD of session {last}'s frames, mean per {cell_m:g} m cell"
    return plots.change_map_figure(_display(tinted), bounds, title, wear, wear_title)


def write_change_mask(path: Path, change: ChangeMap) -> None:
    """Write ``change.mask`` as a black-and-white PNG on the mosaics' grid."""
    write_png(path, change.mask.astype(np.uint8) * 255, "change mask")


def choose_run(runs: Sequence[RunData], document: Mapping[str, Any]) -> RunData | None:
    """The run whose final poses the report's mosaics use: among the runs with a KLD score
    per frame (else all), the one with the most frames on the final map, then the lowest
    final-graph position error; ``None`` when no run placed a frame."""
    placed = [r for r in runs if any(np.isfinite(p).all(axis=1).any() for p in r.final.values())]
    scored = [r for r in placed if METHODS[r.method].signal.scores_frames]
    candidates = scored or placed
    if not candidates:
        return None

    def key(run: RunData) -> tuple[float, float]:
        final = document.get("final_graph", {}).get(run.name, {})
        error = final.get("position_rmse_m", math.inf)
        located = float(final.get("located", 0.0))
        return -located, error if math.isfinite(error) else math.inf

    return min(candidates, key=key)


def report_mosaics(
    dataset: Dataset,
    runs: Sequence[RunData],
    document: Mapping[str, Any],
    out: Path,
    cell_m: float,
    progress: bool,
) -> dict[str, Any]:
    """Write the report's mosaics (:data:`paths.MOSAICS_PNG`, one PNG per session) at one
    run's final poses, and the change map of the first against the last session
    (:data:`paths.CHANGE_PNG`, :data:`paths.CHANGE_MASK_PNG`); returns what the report says
    about them (empty when no run placed a frame)."""
    started = time.perf_counter()
    run = choose_run(runs, document)
    if run is None:
        return {}
    sessions = [s.session for s in dataset.sessions if s.session in run.final]
    poses = {s: run.final[s] for s in sessions}
    placed = [s for s in sessions if np.isfinite(poses[s]).all(axis=1).any()]
    if not placed:
        return {}
    outlines = footprints(dataset.camera, np.vstack([poses[s] for s in placed]))
    grid = MosaicGrid.for_points(outlines, REPORT_MM_PER_PX)
    (out / paths.MOSAICS_PNG).parent.mkdir(parents=True, exist_ok=True)
    mosaics: dict[int, Mosaic] = {}
    for session in placed:
        mosaics[session] = build_mosaic(dataset, poses, grid, [session], progress=progress)
        write_png(out / paths.mosaic_png(session), mosaics[session].image, "mosaic")
    covered = np.zeros(grid.shape, bool)
    for mosaic in mosaics.values():
        covered |= mosaic.covered
    rows, columns = _covered_window(covered)
    bounds = grid.window(rows, columns).bounds_m
    figure = plots.mosaic_figure(
        {s: _display(m.image[rows, columns]) for s, m in mosaics.items()},
        bounds,
        f"Floor mosaics at the {label(run.name)} run's final poses ({REPORT_MM_PER_PX:g} mm/px)",
    )
    plots.save_figure(figure, out / paths.MOSAICS_PNG)
    scored = METHODS[run.method].signal.scores_frames
    summary: dict[str, Any] = {
        "run": run.name,
        "chosen": (
            "among the runs that score KLD, the one with the most frames on the final map"
            if scored
            else "no run scores KLD: the one with the most frames on the final map"
        ),
        "mm_per_px": REPORT_MM_PER_PX,
        "extent_m": list(grid.bounds_m),
        "frames": {str(s): [mosaics[s].frames, len(dataset.session(s))] for s in placed},
    }
    if len(placed) > 1:
        first, last = placed[0], placed[-1]
        change = compare_mosaics(mosaics[first], mosaics[last])
        write_change_mask(out / paths.CHANGE_MASK_PNG, change)
        kld = run.kld.get(last) if scored else None
        wear = session_wear(dataset.camera, poses[last], kld, cell_m)
        figure = change_figure(change, mosaics[last], wear, cell_m)
        plots.save_figure(figure, out / paths.CHANGE_PNG)
        summary["compare"] = {
            "sessions": [first, last],
            "changed_fraction": change.changed_fraction,
            "compared_m2": float(change.common.sum()) * grid.pixel_m**2,
            "gains": list(change.gains),
            "wear_map": wear is not None,
        }
    log.debug("report mosaics in %.1f s", time.perf_counter() - started)
    return summary
