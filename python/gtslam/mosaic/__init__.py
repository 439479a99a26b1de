"""Floor mosaics and the change map (docs/method.md §16): a session's images warped to the
floor at their estimated poses and blended on a world-aligned grid (:func:`build_mosaic` on a
:class:`MosaicGrid`), and where two sessions' mosaics differ (:func:`compare_mosaics`)."""

from __future__ import annotations

from gtslam.mosaic.blend import Mosaic, build_mosaic, footprints, write_png
from gtslam.mosaic.compare import ChangeMap, compare_mosaics, tint_changes
from gtslam.mosaic.grid import MosaicGrid, snapped_extent
from gtslam.mosaic.poses import read_poses

__all__ = [
    "ChangeMap",
    "Mosaic",
    "MosaicGrid",
    "build_mosaic",
    "compare_mosaics",
    "footprints",
    "read_poses",
    "snapped_extent",
    "tint_changes",
    "write_png",
]
