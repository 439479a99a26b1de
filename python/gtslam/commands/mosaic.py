"""``gtslam mosaic DATASET --poses RUN/poses_final.csv --out floor.png``: the floor mosaic of
a run's estimated poses, or with ``--compare K L`` where two sessions' mosaics differ beside
the run's KLD wear map (docs/method.md §16)."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gtslam.commands.evaluate import positive_float
from gtslam.commands.run import add_allow_outside, non_negative

if TYPE_CHECKING:
    from gtslam.dataset import Dataset
    from gtslam.evaluation.wear import WearGrid

log = logging.getLogger(__name__)


def extent(text: str) -> tuple[float, float, float, float]:
    """``X_MIN,Y_MIN,X_MAX,Y_MAX`` in metres, each minimum below its maximum (argparse type)."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"expected four numbers X_MIN,Y_MIN,X_MAX,Y_MAX in metres, got {text!r}"
        )
    x_min, y_min, x_max, y_max = values
    if not (x_min < x_max and y_min < y_max):
        raise argparse.ArgumentTypeError(
            f"the extent {text!r} is empty: it needs X_MIN < X_MAX and Y_MIN < Y_MAX"
        )
    return x_min, y_min, x_max, y_max


def png_path(text: str) -> Path:
    """An output file name ending in ``.png`` (argparse type)."""
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"the output is a PNG image: name it *.png, got {text!r}")
    return Path(text)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``mosaic`` subcommand."""
    parser = subparsers.add_parser(
        "mosaic",
        help="the floor mosaic of a run's poses, or where two sessions' mosaics differ",
        description=(
            "Warp DATASET's images to the floor at the poses of a run (exact ground "
            "projection with the dataset's camera) and blend them (weighted average, "
            "feathered) on a north-up world grid whose pixel centres lie at multiples of "
            "--mm-per-px; the extent is the footprints' bounds snapped to whole metres, or "
            "--extent; uncovered pixels are black; frames without a pose are skipped. With "
            "--compare K L, OUT is a picture of where session L's mosaic differs from session "
            "K's (tinted) beside the KLD wear map of session L's frames, when the run folder "
            "of --poses has KLD scores (frames.csv); the change mask on the mosaics' grid is "
            "written beside OUT as *_mask.png."
        ),
    )
    parser.add_argument("dataset", metavar="DATASET", help="dataset directory")
    parser.add_argument(
        "--poses",
        required=True,
        type=Path,
        metavar="CSV",
        help="the run's poses (RUN/poses_final.csv: session, frame, x, y, theta; one row per "
        "frame, nan for a frame not on the map)",
    )
    parser.add_argument(
        "--out", required=True, type=png_path, metavar="OUT.png", help="PNG file to write"
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--session",
        type=non_negative,
        metavar="K",
        help="the mosaic of session K only (default: every session of the poses file)",
    )
    which.add_argument(
        "--compare",
        nargs=2,
        type=non_negative,
        metavar=("K", "L"),
        help="draw where session L's mosaic differs from session K's, next to the wear map",
    )
    parser.add_argument(
        "--mm-per-px",
        type=positive_float,
        default=1.0,
        metavar="R",
        help="mosaic pixel size in millimetres (default: 1.0)",
    )
    parser.add_argument(
        "--extent",
        type=extent,
        metavar="X_MIN,Y_MIN,X_MAX,Y_MAX",
        help="the floor area to draw, in world metres (default: the images' footprints "
        "snapped outwards to whole metres)",
    )
    parser.add_argument(
        "--wear-cell",
        type=positive_float,
        default=0.25,
        metavar="METRES",
        help="cell size of the wear map beside --compare's change map (default: 0.25)",
    )
    add_allow_outside(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(run=run)


def _check_output(out: Path) -> None:
    """Refuse an output that is not a regular file, or whose folder does not exist, before
    any work."""
    from gtslam.errors import OutputError
    from gtslam.files import file_kind

    for path in (out, _mask_path(out)):
        kind = file_kind(path)
        if kind not in (None, "file"):
            raise OutputError(f"{path} is {kind}; gtslam mosaic replaces only a regular file")
    if not out.parent.is_dir():
        raise OutputError(f"{out}: the folder {out.parent} does not exist")


def _mask_path(out: Path) -> Path:
    """Where ``--compare`` writes the change mask beside ``out``."""
    return out.with_name(out.stem + "_mask.png")


def _check_sessions(
    wanted: list[int], dataset: Dataset, poses: dict[int, NDArray[np.float64]], source: Path
) -> None:
    from gtslam.errors import ConfigError, DatasetError

    numbers = [s.session for s in dataset.sessions]
    for number in wanted:
        if number not in numbers:
            raise ConfigError(
                f"no session {number}: the dataset {dataset.root} has sessions "
                f"{', '.join(map(str, numbers))}"
            )
        if number not in poses:
            raise DatasetError(f"{source} lists no frame of session {number}")
        if not np.isfinite(poses[number]).all(axis=1).any():
            raise DatasetError(f"{source}: no frame of session {number} has a pose (all nan)")


def _kld_wear(
    dataset: Dataset,
    poses: NDArray[np.float64],
    source: Path,
    session: int,
    cell_m: float,
) -> tuple[WearGrid | None, str]:
    """The wear grid of ``session`` from the KLD scores in ``frames.csv`` beside the poses
    file, and why there is none."""
    from gtslam.evaluation.mosaics import session_wear
    from gtslam.evaluation.rundata import per_session, read_columns

    frames = source.parent / "frames.csv"
    if not frames.is_file():
        return None, f"{frames} does not exist"
    try:
        found = per_session(read_columns(frames), ("kld",)).get(session)
        scores = np.empty(0) if found is None else found[:, 0]
    except (KeyError, ValueError, IndexError, OSError) as error:
        return None, f"{frames} cannot be read ({error})"
    wear = session_wear(dataset.camera, poses, scores, cell_m)
    if wear is None:
        return None, f"{frames} has no KLD score of session {session}'s frames"
    return wear, ""


def run(args: argparse.Namespace) -> int:
    """Build the mosaic(s) and write the PNG(s)."""
    from gtslam.dataset import Dataset
    from gtslam.errors import ConfigError
    from gtslam.evaluation import plots
    from gtslam.evaluation.mosaics import change_figure, write_change_mask
    from gtslam.files import write_file
    from gtslam.mosaic import (
        MosaicGrid,
        build_mosaic,
        compare_mosaics,
        footprints,
        read_poses,
        write_png,
    )

    out: Path = args.out
    _check_output(out)
    dataset = Dataset.open(args.dataset, allow_outside=args.allow_outside)
    poses = read_poses(args.poses, dataset)
    if args.compare is not None:
        wanted = list(args.compare)
        if wanted[0] == wanted[1]:
            raise ConfigError(f"--compare needs two different sessions, got {wanted[0]} twice")
    elif args.session is not None:
        wanted = [args.session]
    else:
        wanted = sorted(poses)
    _check_sessions(wanted, dataset, poses, args.poses)
    try:
        if args.extent is not None:
            grid = MosaicGrid.from_extent(args.extent, args.mm_per_px)
        else:
            chosen = np.vstack([poses[s] for s in wanted])
            grid = MosaicGrid.for_points(footprints(dataset.camera, chosen), args.mm_per_px)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    progress = not args.no_progress
    if args.compare is None:
        mosaic = build_mosaic(dataset, poses, grid, wanted, progress=progress)
        write_png(out, mosaic.image, "mosaic")
        log.info("wrote %s: %r", out, mosaic)
        return 0
    first, last = wanted
    before = build_mosaic(dataset, poses, grid, [first], progress=progress)
    after = build_mosaic(dataset, poses, grid, [last], progress=progress)
    change = compare_mosaics(before, after)
    mask_path = _mask_path(out)
    write_change_mask(mask_path, change)
    wear, missing = _kld_wear(dataset, poses[last], args.poses, last, args.wear_cell)
    if wear is None:
        log.warning(
            "no KLD wear map beside the change map: %s; drawing the comparison alone", missing
        )
    note = "" if wear is not None else "; no KLD scores in the run"
    figure = change_figure(change, after, wear, args.wear_cell, note)
    write_file(out, plots.figure_png(figure), "change map")
    log.info("wrote %s and %s: %r", out, mask_path, change)
    return 0
