"""Exceptions raised by gtslam.

Every error gtslam raises on purpose derives from :class:`GtslamError`. Caller mistakes in
arguments (wrong dtype, shape, NaN, out-of-range values) raise the built-in ``TypeError`` or
``ValueError``, as NumPy does.

Messages name files as they are; the errors defined here escape the characters in them that a
terminal would act on instead of showing (:func:`printable`), so that a crafted file name
cannot rewrite what a user sees.
"""

from __future__ import annotations

import re

from gtslam._core import EstimationError, GtslamError

__all__ = [
    "ConfigError",
    "DatasetError",
    "EstimationError",
    "FetchError",
    "FrameError",
    "GtslamError",
    "MapError",
    "OutputError",
    "printable",
]

#: Control characters (C0, DEL, C1), the text-direction controls and lone surrogates (the
#: undecodable bytes of a file name, as ``os.fsdecode`` gives them).
_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069\ud800-\udfff]")


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    if 0xDC80 <= code <= 0xDCFF:  # a byte that was not UTF-8
        return f"\\x{code - 0xDC00:02x}"
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(text: str) -> str:
    r"""``text`` with every control character, text-direction control and undecodable byte
    written as an escape (``\x1b``, ``\u202e``), so that printing it shows it as it is.

    >>> printable("a\x1b[2Jb\n")
    'a\\x1b[2Jb\\x0a'
    """
    return _UNPRINTABLE.sub(_escape, text)


class _Error(GtslamError):
    """gtslam's Python errors: their messages are :func:`printable`."""

    def __init__(self, *args: object) -> None:
        super().__init__(*(printable(a) if isinstance(a, str) else a for a in args))


class ConfigError(_Error):
    """A configuration value or file is invalid."""


class DatasetError(_Error):
    """A dataset on disk is missing files or malformed; the message names the file and line."""


class FetchError(_Error):
    """A download failed: the Hub is unreachable, refuses access, or lacks the revision."""


class MapError(_Error):
    """A map file is missing, corrupt, of a newer format, locked by another writer, read-only,
    closed, or made with a different configuration or camera, or a write to it failed."""


class FrameError(_Error, ValueError):
    """An image or prior given to :meth:`gtslam.Slam.insert_frame` is unusable (wrong size or
    shape, a non-finite prior); also a ``ValueError``, as every caller mistake."""


class OutputError(_Error, FileExistsError):
    """An output cannot be written where asked: the folder is not empty (and no replacement was
    asked for), holds files gtslam did not write, or the path is not a regular file or folder.
    Also a ``FileExistsError``."""
