"""Result names (``method`` or ``method@profile``) and their plot and table labels (from
:data:`gtslam.methods.METHODS`)."""

from __future__ import annotations

from gtslam.methods import METHODS

__all__ = ["label", "result_name", "split_name"]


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
    entry = METHODS[method]
    text = entry.table_label if table else entry.label
    return text if profile is None else f"{text} [{profile}]"
