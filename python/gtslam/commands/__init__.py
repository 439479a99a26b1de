"""Subcommands of the ``gtslam`` command line, one module each."""

from __future__ import annotations

from gtslam.errors import printable


def echo(text: str) -> None:
    """Print ``text`` to stdout, each line with its control characters escaped (the text may
    hold file names)."""
    print("\n".join(printable(line) for line in text.splitlines()))
