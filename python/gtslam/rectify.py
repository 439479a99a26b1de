"""Images of a distorted lens resampled to the ideal pinhole image with the same ``K`` and size.

ORB run on a distorted image localises a floor point inconsistently from frame to frame: the lens
changes the local scale and shape of its neighbourhood as it crosses the image, so the point is
found at other pyramid levels and with another sub-pixel bias. Measured on ``small-distorted``
(seed 1, consecutive frames of two sessions registered alone, against ground truth): median
step error 0.188 mm with keypoints undistorted after detection, 0.130 mm with the image
rectified first, 0.126 mm for the same floor seen through a rectified camera.
``ground.undistort = "image"`` (the default) therefore rectifies the gray image before ORB;
``"keypoints"`` detects on the raw image and undistorts the keypoints (cheaper, less accurate).
Rectifying keeps ``K``: the ideal image is the centre of the lens's view (barrel distortion
shows more floor at the edges than the ideal image holds). The resampling is the Rust
:class:`gtslam._core.RemapTable` (bilinear, 1/32-pixel positions as ``cv2.remap``'s fixed-point
maps, within 1 DN of them): eight output pixels at a time from one small window of the source,
about a tenth of ``cv2.remap``'s work on one core (benches/RESULTS.md, issue 17). Its vector
kernel needs x86-64 with AVX2; elsewhere (ARM) ``cv2.remap`` with fixed-point maps does it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache, partial
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam._core import RemapTable
from gtslam.camera import Camera
from gtslam.lens import Distortion

__all__ = [
    "UNDISTORT_MODES",
    "UndistortMode",
    "feature_camera",
    "feature_image",
    "rectified",
    "unseen_mask",
]

#: Pixels of margin inside the observed image that an ideal pixel's source must keep to count as
#: seen (bilinear sampling reads one more, and ORB's corner test a few around it).
SEEN_MARGIN_PX = 3.0

UndistortMode = Literal["image", "keypoints"]
#: Where lens distortion is removed: from the image before ORB, or from ORB's keypoints.
UNDISTORT_MODES: tuple[UndistortMode, ...] = ("image", "keypoints")


def feature_camera(camera: Camera, undistort: UndistortMode) -> Camera:
    """The camera whose pixels the features are detected in: the ideal pinhole camera (same
    ``K``, no distortion) when images are rectified, else ``camera``."""
    if camera.distortion is None or undistort == "keypoints":
        return camera
    return replace(camera, distortion=None)


def feature_image(
    gray: NDArray[np.uint8], camera: Camera, view: Camera
) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    """The gray image ORB looks at for features in ``view``'s pixels (:func:`feature_camera`),
    with ORB's mask: ``gray`` itself and no mask when ``view`` is ``camera``, else the rectified
    image and :func:`unseen_mask`."""
    if view is camera:
        return gray, None
    return rectified(gray, camera), unseen_mask(camera)


def rectified(gray: NDArray[np.uint8], camera: Camera) -> NDArray[np.uint8]:
    """``camera``'s gray image resampled (bilinearly) to its ideal pinhole image; ideal pixels
    the lens never saw are 0. ``gray`` itself for a rectified camera."""
    if camera.distortion is None:
        return gray
    resample, _ = _tables(camera.K.tobytes(), camera.width, camera.height, camera.distortion)
    return resample(gray)


def unseen_mask(camera: Camera) -> NDArray[np.uint8] | None:
    """ORB's mask for ``camera``'s rectified image: 0 where the ideal pixel's source lies
    outside the observed image (a pincushion lens's rectified corners, filled with 0), 255
    elsewhere; ``None`` when the lens saw every ideal pixel (barrel lenses, fisheyes)."""
    if camera.distortion is None:
        return None
    return _tables(camera.K.tobytes(), camera.width, camera.height, camera.distortion)[1]


@lru_cache(maxsize=8)
def _tables(
    K_bytes: bytes, width: int, height: int, distortion: Distortion
) -> tuple[Callable[[NDArray[np.uint8]], NDArray[np.uint8]], NDArray[np.uint8] | None]:
    """The resampling from ideal pixels to observed ones (:class:`RemapTable` where its vector
    kernel runs, else ``cv2.remap``), and :func:`unseen_mask`, from one pass of the lens over
    every ideal pixel."""
    K = np.frombuffer(K_bytes, np.float64).reshape(3, 3)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    observed = distortion.distort(np.column_stack([u.ravel(), v.ravel()]), K)
    map_uv = observed.reshape(height, width, 2).astype(np.float32)
    resample: Callable[[NDArray[np.uint8]], NDArray[np.uint8]]
    if RemapTable.accelerated():
        resample = RemapTable(map_uv, width, height).remap
    else:
        fixed, fraction = cv2.convertMaps(map_uv[..., 0], map_uv[..., 1], cv2.CV_16SC2)
        resample = partial(_opencv_remap, fixed=np.asarray(fixed), fraction=np.asarray(fraction))
    lower, upper = SEEN_MARGIN_PX, np.array([width, height]) - 1 - SEEN_MARGIN_PX
    seen = ((observed >= lower) & (observed <= upper)).all(axis=1).reshape(height, width)
    mask = None
    if not seen.all():
        mask = np.where(seen, 255, 0).astype(np.uint8)
        mask.setflags(write=False)
    return resample, mask


def _opencv_remap(
    gray: NDArray[np.uint8], fixed: NDArray[np.int16], fraction: NDArray[np.uint16]
) -> NDArray[np.uint8]:
    return np.asarray(cv2.remap(gray, fixed, fraction, cv2.INTER_LINEAR), np.uint8)
