"""Subcommands of the ``gtslam`` command line, one module each."""

from __future__ import annotations
