"""Exceptions raised by gtslam.

Every error gtslam raises on purpose derives from :class:`GtslamError`. Caller mistakes in
arguments (wrong dtype, shape, NaN, out-of-range values) raise the built-in ``TypeError`` or
``ValueError``, as NumPy does.
"""

from __future__ import annotations

from gtslam._core import EstimationError, GtslamError

__all__ = ["ConfigError", "DatasetError", "EstimationError", "FetchError", "GtslamError"]


class ConfigError(GtslamError):
    """A configuration value or file is invalid."""


class DatasetError(GtslamError):
    """A dataset on disk is missing files or malformed; the message names the file and line."""


class FetchError(GtslamError):
    """A download failed: the Hub is unreachable, refuses access, or lacks the revision."""
