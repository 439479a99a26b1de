"""Sweeps: many runs over datasets, synthetic presets and seeds, methods, profiles and
configuration values, on this machine's cores or a Ray cluster, into one results table and
figures (``gtslam sweep``, docs/method.md §14)."""

from __future__ import annotations

from gtslam.sweep.spec import RunSpec, SweepSpec, read_spec
from gtslam.sweep.sweeper import SweepSummary, default_executor, sweep

__all__ = ["RunSpec", "SweepSpec", "SweepSummary", "default_executor", "read_spec", "sweep"]
