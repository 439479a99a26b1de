"""Result names (``method`` or ``method@profile``) and their plot and table labels."""

from __future__ import annotations

__all__ = ["PLOT_LABELS", "TABLE_LABELS", "label", "result_name", "split_name"]

#: Plot labels of the methods (the authors' ``params.yaml`` labels; method.md §9).
PLOT_LABELS = {
    "odometry": "Odometry",
    "original-single": "Original (Single)",
    "original-many": "Original (Many)",
    "kld": "KLD",
    "kld-gray": "KLD (Gray)",
    "overlap": "Overlap",
    "jih": "JIH",
    "kld-overlap": "KLD + Overlap",
}
#: Row labels of the accuracy table (the paper's Table I; method.md, method-name table).
TABLE_LABELS = {
    **PLOT_LABELS,
    "kld-gray": "KLD (Grayscale)",
    "overlap": "Visual Overlap",
    "jih": "Joint Intensity Histogram",
}


def result_name(method: str, profile: str, both: bool) -> str:
    """``method@profile`` when both profiles are evaluated, else ``method``."""
    return f"{method}@{profile}" if both else method


def split_name(name: str) -> tuple[str, str | None]:
    """The method and profile (``None`` when not named) of a result name."""
    method, _, profile = name.partition("@")
    return method, profile or None


def label(name: str, table: bool = False) -> str:
    """The label of a result: the method's label, plus the profile when the name has one."""
    method, profile = split_name(name)
    text = (TABLE_LABELS if table else PLOT_LABELS)[method]
    return text if profile is None else f"{text} [{profile}]"
