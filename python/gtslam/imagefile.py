"""Image files as a dataset holds them: PNG or JPEG, read strictly.

A file's header is read and checked before any pixel is decoded (:func:`read_header`): its
size must be the dataset's (the first image's, which must not exceed
:data:`MAX_IMAGE_PIXELS`), so a small file that claims a huge image is refused before it
costs memory. A file cut short (no PNG ``IEND`` chunk or JPEG end-of-image marker at its end)
is refused too, since libjpeg only warns and fills in the missing rows. Images are decoded as
8-bit BGR; :attr:`ImageHeader.kind` says what a file holds, so that a conversion (gray to
BGR, 16 to 8 bits, dropping alpha) can be announced.
"""

from __future__ import annotations

import os
import stat
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from gtslam.errors import DatasetError

__all__ = [
    "MAX_IMAGE_PIXELS",
    "NATIVE_KIND",
    "ImageHeader",
    "check_pixels",
    "load_image",
    "read_header",
]

#: Most pixels an image may have (8192 x 8192; decoded as BGR that is 192 MiB).
MAX_IMAGE_PIXELS = 1 << 26
#: The kind of image gtslam works on without a conversion.
NATIVE_KIND = "8-bit color"
#: Bytes read to find a header (JPEG metadata segments may precede the frame header).
_HEADER_BYTES = 1 << 20
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"
_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"
#: JPEG start-of-frame markers (C4 DHT, C8 JPG and CC DAC are not frames).
_JPEG_FRAMES = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
#: JPEG markers without a length field.
_JPEG_BARE = frozenset({0x01, *range(0xD0, 0xD9)})


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """What an image file's header says: format, size, channels and bits per channel."""

    format: Literal["png", "jpeg"]
    width: int
    height: int
    #: 1 gray, 2 gray and alpha, 3 color, 4 color and alpha (PNG) or CMYK (JPEG).
    channels: int
    bit_depth: int

    @property
    def kind(self) -> str:
        """e.g. ``"8-bit color"``, ``"16-bit gray"``, ``"8-bit color with alpha"``."""
        depth = max(self.bit_depth, 8)
        if self.format == "jpeg":
            color = {1: "gray", 3: "color", 4: "CMYK"}.get(self.channels, "color")
        else:
            color = {1: "gray", 2: "gray with alpha", 3: "color", 4: "color with alpha"}[
                self.channels
            ]
        return f"{depth}-bit {color}"

    @property
    def pixels(self) -> int:
        """Width times height."""
        return self.width * self.height


def read_header(path: Path, where: str = "") -> ImageHeader:
    """The header of the image file at ``path`` (reading at most its first MiB).

    Raises :class:`DatasetError` naming ``path`` (and ``where``, e.g. where it is listed) for
    a missing or unreadable file, one that is not a regular file, or one that is not a PNG or
    JPEG image with a valid header.
    """
    return _parse(path, _read(path, where, _HEADER_BYTES), where)


def load_image(
    path: Path,
    size: tuple[int, int] | None = None,
    kind: str | None = None,
    where: str = "",
) -> NDArray[np.uint8]:
    """Decode the image file at ``path`` as BGR uint8 ``(H, W, 3)`` after checking it.

    ``size`` is the ``(width, height)`` it must have (``None``: any up to
    :data:`MAX_IMAGE_PIXELS`) and ``kind`` the :attr:`ImageHeader.kind` it must have
    (``None``: any), both checked on the header, before decoding.

    Raises
    ------
    DatasetError
        The file is missing, unreadable, not a PNG or JPEG image, of another size or kind,
        cut short or undecodable; the message names ``path`` and ``where``.
    """
    data = _read(path, where)
    header = _parse(path, data, where)
    if size is not None and (header.width, header.height) != size:
        raise DatasetError(
            f"{path}: the image is {header.width}x{header.height} pixels but the dataset's "
            f"images are {size[0]}x{size[1]}{where}"
        )
    check_pixels(path, header, where)
    if kind is not None and header.kind != kind:
        raise DatasetError(
            f"{path}: the image is {header.kind} but the dataset's images are {kind}{where}"
        )
    ending = _PNG_END if header.format == "png" else _JPEG_END
    if not data.rstrip(b"\0").endswith(ending):
        end = "IEND chunk" if header.format == "png" else "end-of-image marker"
        raise DatasetError(
            f"{path}: cannot decode the image (the {header.format.upper()} file is cut short: "
            f"it does not end with its {end}){where}"
        )
    import cv2

    decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if decoded is None or decoded.shape[:2] != (header.height, header.width):
        raise DatasetError(f"{path}: cannot decode the image (corrupt or not an image){where}")
    return np.asarray(decoded, dtype=np.uint8)


def check_pixels(path: Path, header: ImageHeader, where: str = "") -> None:
    """Refuse an image of more than :data:`MAX_IMAGE_PIXELS` pixels."""
    if header.pixels > MAX_IMAGE_PIXELS:
        raise DatasetError(
            f"{path}: the image claims {header.width}x{header.height} pixels, more than the "
            f"{MAX_IMAGE_PIXELS} gtslam decodes{where}"
        )


def _read(path: Path, where: str, limit: int = -1) -> bytes:
    """The first ``limit`` bytes (all for -1) of the regular file at ``path``."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise DatasetError(f"{path}: image file does not exist{where}") from None
    except OSError as error:
        raise DatasetError(f"{path}: cannot read the image ({error.strerror}){where}") from None
    with os.fdopen(descriptor, "rb") as handle:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise DatasetError(f"{path}: not a regular file{where}")
        try:
            return handle.read(limit)
        except OSError as error:
            raise DatasetError(f"{path}: cannot read the image ({error.strerror}){where}") from None


def _parse(path: Path, data: bytes, where: str) -> ImageHeader:
    if data.startswith(_PNG_SIGNATURE):
        header = _png(data)
    elif data.startswith(_JPEG_START):
        header = _jpeg(data)
    else:
        header = "not a PNG or JPEG file"
    if isinstance(header, str):
        raise DatasetError(f"{path}: cannot decode the image ({header}){where}")
    return header


def _png(data: bytes) -> ImageHeader | str:
    """The IHDR chunk, which the PNG format puts first; or what is wrong with it."""
    if len(data) < 26 or data[12:16] != b"IHDR":
        return "a PNG file without its IHDR header"
    width, height, depth, color = struct.unpack_from(">IIBB", data, 16)
    channels = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}.get(color)
    if channels is None or depth not in (1, 2, 4, 8, 16) or not (width and height):
        return f"a PNG header with an invalid size, color type or bit depth ({width}x{height})"
    return ImageHeader("png", width, height, channels, depth)


def _jpeg(data: bytes) -> ImageHeader | str:
    """The first start-of-frame segment of a JPEG file; or what is wrong."""
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            return "a JPEG file with a corrupt segment before its frame header"
        marker = data[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker in _JPEG_BARE:
            position += 2
            continue
        if marker == 0xDA:
            return "a JPEG file whose scan comes before its frame header"
        (length,) = struct.unpack_from(">H", data, position + 2)
        if marker in _JPEG_FRAMES:
            if length < 8 or position + 10 > len(data):
                return "a JPEG file with a truncated frame header"
            depth, height, width, channels = struct.unpack_from(">BHHB", data, position + 4)
            if not (width and height) or channels not in (1, 3, 4):
                return f"a JPEG frame header with an invalid size or channels ({width}x{height})"
            return ImageHeader("jpeg", width, height, channels, depth)
        position += 2 + length
    return "a JPEG file without a frame header in its first MiB"
