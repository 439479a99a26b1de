"""Synthetic multi-session ground-texture datasets, rendered in the authors' layout.

:func:`generate_dataset` renders a preset (:data:`PRESET_NAMES`): a large non-repeating
procedural carpet floor (or a quilted texture photo, or the aliased floor of
:mod:`gtslam.synthetic.aliased` that repeats on purpose), tape laid on it between sessions, robot
paths that revisit the floor within and across sessions, and the downward camera's images
through the exact floor-to-image mapping of ``K`` and ``T_RC``, with glare, optics and sensor
effects. :class:`Scene` gives the same frames without writing them (for benchmarks and tests),
and :func:`change_masks` what changed visibly on the floor before each session.
"""

from __future__ import annotations

from gtslam.synthetic.changes import ChangeMask
from gtslam.synthetic.generate import Scene, change_masks, generate_dataset
from gtslam.synthetic.presets import PRESET_NAMES, PRESETS, Preset

__all__ = [
    "PRESETS",
    "PRESET_NAMES",
    "ChangeMask",
    "Preset",
    "Scene",
    "change_masks",
    "generate_dataset",
]
