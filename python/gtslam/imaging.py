"""Image conversions shared by the front end and the texture signals: one gray conversion, and
the lossless PNG form in which the JIH method keeps its gray images."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["decode_gray_png", "encode_gray_png", "to_gray"]


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The gray version (OpenCV's ``COLOR_BGR2GRAY``) of a BGR ``(H, W, 3)`` uint8 image; a gray
    ``(H, W)`` or ``(H, W, 1)`` image is returned as ``(H, W)`` without a copy."""
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        return image
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY), np.uint8)


def encode_gray_png(image: NDArray[np.uint8]) -> bytes:
    """The gray version of ``image``, PNG-compressed (lossless)."""
    ok, data = cv2.imencode(".png", to_gray(image))
    if not ok:
        raise RuntimeError("cv2.imencode failed to compress a gray image")
    return bytes(data.tobytes())


def decode_gray_png(data: bytes) -> NDArray[np.uint8]:
    """The gray image of :func:`encode_gray_png`."""
    return np.asarray(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE))
