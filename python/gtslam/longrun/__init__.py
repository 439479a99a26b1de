"""The long-run benchmark behind ``gtslam bench`` (issue 7): does the per-frame cost stay flat
as the map grows?

:func:`run_long` feeds one :class:`gtslam.Slam` a long synthetic run rendered on the fly (never
cached to disk) and records every frame's time per stage, the process's memory and the bare ORB
cost of the same images; :func:`run_comparison` feeds the default and the paper profile (batch
back end, the authors' behaviour) the same paper-sized run. :func:`summarise` turns both into
the targets of ``benches/RESULTS.md``, :mod:`gtslam.longrun.figures` into pictures.
"""

from __future__ import annotations

from gtslam.longrun.measure import ComparisonRun, FrameSample, LongRun, run_comparison, run_long
from gtslam.longrun.scenario import LongRunScenario
from gtslam.longrun.summary import TARGETS, summarise

__all__ = [
    "TARGETS",
    "ComparisonRun",
    "FrameSample",
    "LongRun",
    "LongRunScenario",
    "run_comparison",
    "run_long",
    "summarise",
]
