"""Exceptions raised by gtslam.

Every error gtslam raises on purpose derives from :class:`GtslamError`. Caller mistakes in
arguments (wrong dtype, shape, NaN, out-of-range values) raise the built-in ``TypeError`` or
``ValueError``, as NumPy does.
"""

from __future__ import annotations

from gtslam._core import EstimationError, GtslamError

__all__ = [
    "ConfigError",
    "DatasetError",
    "EstimationError",
    "FetchError",
    "FrameError",
    "GtslamError",
    "MapError",
]


class ConfigError(GtslamError):
    """A configuration value or file is invalid."""


class DatasetError(GtslamError):
    """A dataset on disk is missing files or malformed; the message names the file and line."""


class FetchError(GtslamError):
    """A download failed: the Hub is unreachable, refuses access, or lacks the revision."""


class MapError(GtslamError):
    """A map file is missing, corrupt, of a newer format, locked by another writer, read-only,
    or made with a different configuration or camera."""


class FrameError(GtslamError, ValueError):
    """An image or prior given to :meth:`gtslam.Slam.insert_frame` is unusable (wrong size or
    shape, a non-finite prior); also a ``ValueError``, as every caller mistake."""
