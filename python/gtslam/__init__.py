"""gtslam: multi-session ground-texture SLAM with a Rust numeric core.

The numeric kernels (histograms, KL divergence, joint-intensity symmetry, ground projection,
field-of-view overlap, robust SE(2) estimation) are implemented in Rust and re-exported here;
see :mod:`gtslam.texture`, :mod:`gtslam.geometry` and :mod:`gtslam.estimate` for their docs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gtslam._core import __version__
from gtslam.camera import Camera
from gtslam.dataset import Dataset, Frame, Session
from gtslam.errors import (
    ConfigError,
    DatasetError,
    EstimationError,
    FetchError,
    FrameError,
    GtslamError,
    MapError,
    OutputError,
)
from gtslam.estimate import RobustEstimate, estimate_transform
from gtslam.geometry import (
    footprint,
    ground_points,
    overlap_area,
    overlap_areas,
    simple_overlap_area,
)
from gtslam.lens import Distortion
from gtslam.place import FormatError, PlaceDatabase, Vocabulary
from gtslam.texture import (
    HistogramAccumulator,
    histogram_counts,
    histograms,
    jih_score,
    kl_divergence,
    kld_score,
    kld_score_counts,
)

if TYPE_CHECKING:
    from gtslam.config import Config
    from gtslam.features import Features, extract_features
    from gtslam.matching import match_features, match_guided
    from gtslam.records import FrameInput, Observation
    from gtslam.slam import Slam

#: Public names imported on first use: they pull in OpenCV and GTSAM, which the CLI's parser
#: and the numeric kernels do not need.
_LAZY = {
    "Config": "gtslam.config",
    "Features": "gtslam.features",
    "FrameInput": "gtslam.records",
    "Observation": "gtslam.records",
    "Slam": "gtslam.slam",
    "extract_features": "gtslam.features",
    "match_features": "gtslam.matching",
    "match_guided": "gtslam.matching",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gtslam' has no attribute {name!r}")


__all__ = [
    "Camera",
    "Config",
    "ConfigError",
    "Dataset",
    "DatasetError",
    "Distortion",
    "EstimationError",
    "Features",
    "FetchError",
    "FormatError",
    "Frame",
    "FrameError",
    "FrameInput",
    "GtslamError",
    "HistogramAccumulator",
    "MapError",
    "Observation",
    "OutputError",
    "PlaceDatabase",
    "RobustEstimate",
    "Session",
    "Slam",
    "Vocabulary",
    "__version__",
    "estimate_transform",
    "extract_features",
    "footprint",
    "ground_points",
    "histogram_counts",
    "histograms",
    "jih_score",
    "kl_divergence",
    "kld_score",
    "kld_score_counts",
    "match_features",
    "match_guided",
    "overlap_area",
    "overlap_areas",
    "simple_overlap_area",
]
