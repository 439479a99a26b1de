"""File names inside a report directory, relative to it (``report.md`` links them so)."""

from __future__ import annotations

__all__ = [
    "CHANGE_MASK_PNG",
    "CHANGE_PNG",
    "CONFUSION_PNG",
    "GROUND_TRUTH_PNG",
    "LOOPS_JSON",
    "METRICS_JSON",
    "MOSAICS_PNG",
    "REPORT_MD",
    "TABLE_MD",
    "TIMING_CSV",
    "TIMING_PNG",
    "floor_wear_csv",
    "floor_wear_png",
    "kld_heatmap_png",
    "kld_vs_original_png",
    "maps_png",
    "mosaic_png",
    "position_error_png",
    "session_loops_png",
]

METRICS_JSON = "metrics.json"
TABLE_MD = "table.md"
LOOPS_JSON = "loops.json"
GROUND_TRUTH_PNG = "ground_truth.png"
CONFUSION_PNG = "loop_confusion.png"
TIMING_CSV = "timing.csv"
TIMING_PNG = "timing.png"
REPORT_MD = "report.md"
#: The floor mosaics of one run, a panel per session; the change map of the first and last
#: session beside the KLD wear map, and its mask on the mosaics' grid.
MOSAICS_PNG = "mosaics/mosaics.png"
CHANGE_PNG = "mosaics/change.png"
CHANGE_MASK_PNG = "mosaics/change_mask.png"


def mosaic_png(session: int) -> str:
    """A session's floor mosaic on the report's grid (north up, pixel centres at multiples of
    its pixel size)."""
    return f"mosaics/session_{session}.png"


def maps_png(name: str) -> str:
    """Estimate against ground truth, a panel per session."""
    return f"{name}/maps.png"


def session_loops_png(name: str) -> str:
    """Accepted loops per session pair."""
    return f"{name}/session_loops.png"


def kld_vs_original_png(name: str) -> str:
    """The authors' confusion matrices (unscaled and KLD-scaled gate)."""
    return f"{name}/kld_vs_original.png"


def position_error_png(name: str) -> str:
    """Box plot of the position error of true loops kept and removed by KLD."""
    return f"{name}/position_error.png"


def kld_heatmap_png(name: str) -> str:
    """The paper's KLD heat map, a panel per session."""
    return f"{name}/kld_heatmap.png"


def floor_wear_png(name: str) -> str:
    """The gridded floor wear map."""
    return f"{name}/floor_wear.png"


def floor_wear_csv(name: str) -> str:
    """The gridded floor wear map's cells."""
    return f"{name}/floor_wear.csv"
