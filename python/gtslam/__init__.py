"""gtslam: multi-session ground-texture SLAM with a Rust numeric core.

The numeric kernels (histograms, KL divergence, joint-intensity symmetry, ground projection,
field-of-view overlap, robust SE(2) estimation) are implemented in Rust and re-exported here;
see :mod:`gtslam.texture`, :mod:`gtslam.geometry` and :mod:`gtslam.estimate` for their docs.
"""

from __future__ import annotations

from gtslam._core import __version__
from gtslam.errors import ConfigError, DatasetError, EstimationError, GtslamError
from gtslam.estimate import RobustEstimate, estimate_transform
from gtslam.geometry import footprint, ground_points, overlap_area, overlap_areas
from gtslam.texture import HistogramAccumulator, histograms, jih_score, kl_divergence, kld_score

__all__ = [
    "ConfigError",
    "DatasetError",
    "EstimationError",
    "GtslamError",
    "HistogramAccumulator",
    "RobustEstimate",
    "__version__",
    "estimate_transform",
    "footprint",
    "ground_points",
    "histograms",
    "jih_score",
    "kl_divergence",
    "kld_score",
    "overlap_area",
    "overlap_areas",
]
