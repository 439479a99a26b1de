"""The report's figures (PNG through Matplotlib's object API: no pyplot state, no display).

Every figure has a title, axis labels with units, a legend where lines differ and a colour bar
where colour carries a value; maps use equal axes in metres.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gtslam.evaluation.wear import WearGrid

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "change_map_figure",
    "confusion_figure",
    "error_boxplot",
    "figure_png",
    "ground_truth_overview",
    "kld_heatmaps",
    "mosaic_figure",
    "new_figure",
    "save_figure",
    "session_matrix_figure",
    "timing_figure",
    "trajectory_maps",
    "wear_map",
]

DPI = 100
PANEL_IN = 4.0
Poses = Mapping[int, NDArray[np.float64]]


def new_figure(
    panels: int, rows: int = 1, height_in: float = PANEL_IN
) -> tuple[Figure, list[Axes]]:
    """A figure of ``panels`` axes in ``rows`` rows (constrained layout, no pyplot)."""
    from matplotlib.figure import Figure

    columns = -(-panels // rows)
    figure = Figure(figsize=(PANEL_IN * columns, height_in * rows), dpi=DPI, layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel().tolist()
    for extra in axes[panels:]:
        extra.set_visible(False)
    return figure, axes[:panels]


def save_figure(figure: Figure, path: Path) -> None:
    """Save ``figure`` as the PNG ``path`` (its folder created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)


def _limits(arrays: Sequence[NDArray[np.float64]], margin_m: float = 0.2) -> tuple[float, ...]:
    """Square-ish x and y limits [m] around every finite point of ``arrays``."""
    points = np.vstack([np.reshape(a, (-1, a.shape[-1]))[:, :2] for a in arrays])
    points = points[np.isfinite(points).all(axis=1)]
    low, high = points.min(axis=0) - margin_m, points.max(axis=0) + margin_m
    return float(low[0]), float(high[0]), float(low[1]), float(high[1])


def _map_axes(axes: Axes, limits: tuple[float, ...], title: str) -> None:
    axes.set_xlim(limits[0], limits[1])
    axes.set_ylim(limits[2], limits[3])
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.set_title(title)
    axes.grid(True, alpha=0.3)


def ground_truth_overview(truth: Poses, path: Path) -> None:
    """All sessions' ground-truth paths on one map."""
    figure, (axes,) = new_figure(1, height_in=PANEL_IN)
    figure.set_size_inches(6, 5)
    for session, poses in truth.items():
        axes.plot(poses[:, 0], poses[:, 1], ".-", markersize=3, label=f"session {session}")
    _map_axes(axes, _limits(list(truth.values())), "Ground truth of all sessions")
    axes.legend(loc="best", fontsize="small")
    save_figure(figure, path)


def trajectory_maps(title: str, estimates: Poses, truth: Poses, path: Path) -> None:
    """One panel per session: the estimate against the ground truth, shared limits."""
    sessions = sorted(truth)
    figure, panels = new_figure(len(sessions))
    limits = _limits([*truth.values(), *estimates.values()])
    for axes, session in zip(panels, sessions, strict=True):
        gt, est = truth[session], estimates[session]
        axes.plot(gt[:, 0], gt[:, 1], "-", color="0.3", label="ground truth")
        axes.plot(est[:, 0], est[:, 1], ".-", markersize=3, color="tab:red", label="estimate")
        _map_axes(axes, limits, f"{title}: session {session}")
    panels[0].legend(loc="best", fontsize="small")
    save_figure(figure, path)


def _count_matrix(
    figure: Figure,
    axes: Axes,
    matrix: NDArray[np.int64],
    ticks: tuple[Sequence[str], Sequence[str]],
    labels: tuple[str, str],
    title: str,
) -> None:
    """Counts as a blue image with the numbers written in and a colour bar."""
    peak = max(int(matrix.max(initial=0)), 1)
    image = axes.imshow(matrix, cmap="Blues", vmin=0, vmax=1.5 * peak)
    for (i, j), count in np.ndenumerate(matrix):
        axes.text(j, i, str(count), ha="center", va="center", fontsize="large")
    axes.set_xticks(range(matrix.shape[1]), ticks[0])
    axes.set_yticks(range(matrix.shape[0]), ticks[1])
    axes.set_xlabel(labels[0])
    axes.set_ylabel(labels[1])
    axes.set_title(title)
    figure.colorbar(image, ax=axes, shrink=0.8, label="candidates")


def confusion_figure(matrices: Mapping[str, NDArray[np.int64]], title: str, path: Path) -> None:
    """One 2x2 confusion matrix per panel (rows truth, columns decision), titled by key."""
    figure, panels = new_figure(len(matrices), rows=1 + (len(matrices) - 1) // 4)
    for axes, (name, matrix) in zip(panels, matrices.items(), strict=True):
        _count_matrix(
            figure,
            axes,
            matrix,
            (("rejected", "accepted"), ("no loop", "loop")),
            ("decision", "ground truth (footprints overlap)"),
            name,
        )
    figure.suptitle(title)
    save_figure(figure, path)


def session_matrix_figure(
    matrix: NDArray[np.int64], sessions: Sequence[int], title: str, path: Path
) -> None:
    """Accepted loops per (current, candidate) session pair; intra-session on the diagonal."""
    figure, (axes,) = new_figure(1)
    names = [str(s) for s in sessions]
    _count_matrix(
        figure,
        axes,
        np.asarray(matrix).T,
        (names, names),
        ("current session", "candidate session"),
        title,
    )
    figure.axes[-1].set_ylabel("accepted loops")
    save_figure(figure, path)


def error_boxplot(
    kept: NDArray[np.float64], removed: NDArray[np.float64], title: str, path: Path
) -> None:
    """Position error of true loops kept and removed by the KLD scaling (no fliers)."""
    figure, (axes,) = new_figure(1)
    groups = [("kept by KLD", kept), ("removed by KLD", removed)]
    present = [(name, values) for name, values in groups if len(values)]
    if present:
        axes.boxplot(
            [values for _, values in present],
            tick_labels=[f"{name}\n(n = {len(values)})" for name, values in present],
            showfliers=False,
        )
    else:
        axes.text(0.5, 0.5, "no true loop passed the unscaled gate", ha="center", va="center")
        axes.set_xticks([])
    axes.set_ylabel("position error [m]")
    axes.set_title(title)
    save_figure(figure, path)


def kld_heatmaps(
    centres: Poses, scores: Poses, floor: Sequence[NDArray[np.float64]], title: str, path: Path
) -> None:
    """One panel per session: image centres coloured by KLD, one colour scale for all.

    ``floor`` are point sets that fix the shared map limits (e.g. the ground truth)."""
    sessions = sorted(centres)
    figure, panels = new_figure(len(sessions))
    finite = np.concatenate([np.ravel(scores[s]) for s in sessions])
    finite = finite[np.isfinite(finite)]
    vmax = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    limits = _limits([*floor, *centres.values()])
    images = []
    for axes, session in zip(panels, sessions, strict=True):
        points = centres[session]
        image = axes.scatter(
            points[:, 0], points[:, 1], c=scores[session], cmap="viridis", vmin=0, vmax=vmax, s=14
        )
        images.append(image)
        _map_axes(axes, limits, f"session {session}")
    figure.colorbar(images[0], ax=panels, shrink=0.8, label="KLD against session 0 [nats]")
    figure.suptitle(title)
    save_figure(figure, path)


def _wear_panel(
    figure: Figure, axes: Axes, grid: WearGrid, title: str, limits: tuple[float, ...] | None = None
) -> None:
    """Draw the gridded wear map on ``axes`` (limits: the grid's, unless given) with its colour
    bar."""
    x, y = grid.edges()
    mesh = axes.pcolormesh(x, y, np.ma.masked_invalid(grid.mean_kld), cmap="magma_r", vmin=0)
    if limits is None:
        limits = (float(x[0]), float(x[-1]), float(y[0]), float(y[-1]))
    _map_axes(axes, limits, title)
    figure.colorbar(mesh, ax=axes, shrink=0.8, label="mean KLD per cell [nats]")


def wear_map(grid: WearGrid, title: str, path: Path) -> None:
    """The gridded floor wear map: mean KLD per cell (blank where no frame was seen)."""
    figure, (axes,) = new_figure(1)
    figure.set_size_inches(6.5, 5)
    _wear_panel(figure, axes, grid, title)
    save_figure(figure, path)


def _floor_image(axes: Axes, image_rgb: NDArray[np.uint8], bounds_m: Sequence[float]) -> None:
    """Show a north-up floor image whose outer pixel edges lie at ``bounds_m`` (x_min, y_min,
    x_max, y_max) [m] in world coordinates."""
    x_min, y_min, x_max, y_max = bounds_m
    axes.imshow(
        image_rgb, extent=(x_min, x_max, y_min, y_max), origin="upper", interpolation="antialiased"
    )
    axes.set_facecolor("black")


def mosaic_figure(
    images_rgb: Mapping[int, NDArray[np.uint8]], bounds_m: Sequence[float], title: str
) -> Figure:
    """One panel per session: its floor mosaic (RGB, north up) spanning ``bounds_m``."""
    sessions = sorted(images_rgb)
    figure, panels = new_figure(len(sessions), rows=1 if len(sessions) <= 3 else 2)
    limits = (bounds_m[0], bounds_m[2], bounds_m[1], bounds_m[3])
    for axes, session in zip(panels, sessions, strict=True):
        _floor_image(axes, images_rgb[session], bounds_m)
        _map_axes(axes, limits, f"session {session}")
        axes.grid(False)
    figure.suptitle(title)
    return figure


def change_map_figure(
    tinted_rgb: NDArray[np.uint8],
    bounds_m: Sequence[float],
    title: str,
    wear: WearGrid | None,
    wear_title: str,
) -> Figure:
    """The later session's mosaic with its changed pixels tinted (RGB, spanning ``bounds_m``)
    beside the gridded KLD wear map on the same limits (the mosaic alone without ``wear``)."""
    figure, panels = new_figure(1 if wear is None else 2)
    figure.set_size_inches(6.5 * len(panels), 5.5)
    limits = (bounds_m[0], bounds_m[2], bounds_m[1], bounds_m[3])
    _floor_image(panels[0], tinted_rgb, bounds_m)
    _map_axes(panels[0], limits, title)
    panels[0].grid(False)
    if wear is not None:
        _wear_panel(figure, panels[1], wear, wear_title, limits)
    return figure


def figure_png(figure: Figure) -> bytes:
    """``figure`` as PNG bytes (to write with :func:`gtslam.files.write_file`)."""
    from io import BytesIO

    buffer = BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def timing_figure(
    curves: Mapping[str, Mapping[str, NDArray[np.float64]]], title: str, path: Path
) -> None:
    """One panel per back end: milliseconds per frame against frames in the map, a line per
    result (``curves[backend][label]`` = seconds per frame in feeding order)."""
    backends = list(curves)
    figure, panels = new_figure(len(backends))
    figure.set_size_inches(6 * len(backends), 4.5)
    for axes, backend in zip(panels, backends, strict=True):
        for name, seconds in curves[backend].items():
            frames = np.arange(1, len(seconds) + 1)
            axes.plot(frames, 1e3 * np.asarray(seconds), ".-", markersize=2, label=name)
        axes.set_xlabel("frames in the map")
        axes.set_ylabel("average time per frame [ms]")
        axes.set_title(f"back end: {backend}")
        axes.grid(True, alpha=0.3)
        axes.legend(loc="upper left", fontsize="small")
    figure.suptitle(title)
    save_figure(figure, path)
