"""Photometric agreement: do two floor images agree pixel by pixel under an estimated pose?

On a floor that repeats, a fit can be geometrically consistent and wrong: its inliers are a
patch of print that recurs elsewhere. The rest of the shared footprint then disagrees. The
check warps frame b's :func:`thumbnail` into frame a's through the exact floor-induced
homography of the calibrated camera (the floor is the plane z = 0 of the robot frame) and
scores the zero-mean normalised cross-correlation (NCC) of the overlapping pixels: a true
fit agrees, an aliased one does not.

Thumbnails are gray and reduced by an integer factor chosen so that one fits in
:data:`THUMBNAIL_BYTES` (the map keeps one per frame: 1266x711 images give 105x59 pixels,
6 195 bytes, at factor 12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.imaging import to_gray

if TYPE_CHECKING:
    from gtslam.camera import Camera

__all__ = [
    "MIN_OVERLAP_FRACTION",
    "THUMBNAIL_BYTES",
    "Agreement",
    "IdealThumbnails",
    "Thumbnail",
    "photometric_agreement",
    "thumbnail",
    "thumbnail_factor",
    "warp_thumbnail",
]

#: Largest thumbnail kept per frame [bytes]: the map's budget is 100 KB per frame and 93 KB
#: were used before thumbnails.
THUMBNAIL_BYTES = 7000
#: Smallest overlap, as a fraction of the thumbnail's pixels, that :func:`photometric_agreement`
#: judges (below it the NCC of a few hundred correlated pixels says little).
MIN_OVERLAP_FRACTION = 0.05


@dataclass(frozen=True, slots=True, eq=False)
class Thumbnail:
    """A gray image reduced by ``factor`` (box filter over ``factor`` x ``factor`` pixels).

    ``pixels`` is ``(h, w)`` uint8 and read-only. Thumbnail pixel ``(i, j)`` averages full
    pixels ``factor·i … factor·i + factor − 1`` (columns) and likewise rows, so its centre is
    full pixel ``factor·i + (factor − 1) / 2``; the right and bottom remainders of the image are
    dropped.
    """

    pixels: NDArray[np.uint8]
    factor: int

    @property
    def nbytes(self) -> int:
        """Bytes the thumbnail keeps."""
        return int(self.pixels.nbytes)

    def pixel_from_full(self) -> NDArray[np.float64]:
        """3x3 matrix taking full-image pixels ``(u, v, 1)`` to thumbnail pixels."""
        return _thumbnail_from_full(self.factor)


@dataclass(frozen=True, slots=True)
class Agreement:
    """The result of :func:`photometric_agreement`.

    ``ncc`` is the zero-mean NCC in [-1, 1] over the overlap, NaN when it was not judged
    (``judged`` is False: the overlap is below the minimum, or one side is flat there);
    ``overlap_px`` the number of thumbnail pixels of frame a that see frame b's image, and
    ``overlap_fraction`` that number over frame a's thumbnail pixels.
    """

    ncc: float
    overlap_px: int
    overlap_fraction: float

    @property
    def judged(self) -> bool:
        """Whether the overlap was large enough (and textured) to score."""
        return not math.isnan(self.ncc)


def thumbnail_factor(width: int, height: int, max_bytes: int = THUMBNAIL_BYTES) -> int:
    """The smallest integer reduction that fits a ``width`` x ``height`` gray image into
    ``max_bytes`` bytes."""
    if width <= 0 or height <= 0 or max_bytes <= 0:
        raise ValueError(f"need a positive size and budget, got {width}x{height}, {max_bytes}")
    factor = max(1, math.isqrt(width * height // max_bytes))
    while (width // factor) * (height // factor) > max_bytes:
        factor += 1
    return factor


def thumbnail(image: NDArray[np.uint8], max_bytes: int = THUMBNAIL_BYTES) -> Thumbnail:
    """The gray thumbnail of a BGR ``(H, W, 3)`` or gray ``(H, W)`` uint8 image that fits in
    ``max_bytes`` (see :class:`Thumbnail`)."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise TypeError("image must be a numpy uint8 array of shape (H, W) or (H, W, 3)")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3))):
        raise ValueError(f"image must have shape (H, W) or (H, W, 3), got {image.shape}")
    gray = to_gray(image)
    height, width = gray.shape
    factor = thumbnail_factor(width, height, max_bytes)
    rows, cols = height // factor, width // factor
    cropped = gray[: rows * factor, : cols * factor]  # a view: OpenCV takes the row stride
    small = np.asarray(cv2.resize(cropped, (cols, rows), interpolation=cv2.INTER_AREA), np.uint8)
    small.setflags(write=False)
    return Thumbnail(small, factor)


class IdealThumbnails:
    """Thumbnails in the geometry of ``camera``'s ideal pinhole image (same ``K``).

    For a rectified camera this is :func:`thumbnail`; through a distorted lens each thumbnail
    pixel is resampled (bilinearly, from the thumbnail of the observed image) at the point the
    lens moved it to, so :func:`warp_thumbnail`'s floor homography holds across the image.
    Ideal pixels the lens never saw (outside the observed image) are 0.
    """

    def __init__(self, camera: Camera, max_bytes: int = THUMBNAIL_BYTES) -> None:
        self._max_bytes = max_bytes
        self._maps: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None
        if camera.distortion is None:
            return
        factor = thumbnail_factor(camera.width, camera.height, max_bytes)
        rows, cols = camera.height // factor, camera.width // factor
        column, row = np.meshgrid(np.arange(cols), np.arange(rows))
        centres = factor * np.column_stack([column.ravel(), row.ravel()]) + (factor - 1) / 2
        observed = (camera.distortion.distort(centres, camera.K) - (factor - 1) / 2) / factor
        self._maps = (
            observed[:, 0].reshape(rows, cols).astype(np.float32),
            observed[:, 1].reshape(rows, cols).astype(np.float32),
        )

    def __call__(self, image: NDArray[np.uint8]) -> Thumbnail:
        """The ideal-geometry thumbnail of a gray or BGR uint8 image of the camera's size."""
        small = thumbnail(image, self._max_bytes)
        if self._maps is None:
            return small
        ideal = cv2.remap(
            small.pixels, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
        )
        pixels = np.asarray(ideal, np.uint8)
        pixels.setflags(write=False)
        return Thumbnail(pixels, small.factor)


def thumbnail_b_from_a(
    a_from_b: tuple[float, float, float] | NDArray[np.float64],
    camera: Camera,
    factor: int,
) -> NDArray[np.float64]:
    """3x3 homography taking thumbnail pixels of frame a to those of frame b, for the pose
    ``a_from_b = (x, y, theta)`` of robot frame b in robot frame a [m, rad]: through the floor
    point each pixel of a sees (the plane z = 0)."""
    x, y, theta = (float(v) for v in a_from_b)
    c, s = math.cos(theta), math.sin(theta)
    # b_from_a on the floor plane, as a 3x3 matrix on (x, y, 1).
    b_from_a = np.array([[c, s, -(c * x + s * y)], [-s, c, s * x - c * y], [0.0, 0.0, 1.0]])
    thumb_from_floor = _thumbnail_from_full(factor) @ camera.pixel_from_floor()
    return np.asarray(thumb_from_floor @ b_from_a @ np.linalg.inv(thumb_from_floor), np.float64)


def warp_thumbnail(
    thumb_b: Thumbnail,
    a_from_b: tuple[float, float, float] | NDArray[np.float64],
    camera: Camera,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """Frame b's thumbnail seen from frame a: the ``(h, w)`` uint8 image of b sampled
    (bilinearly) at the floor point each thumbnail pixel of a sees, and the mask of the pixels
    whose four neighbours in b all lie inside b's thumbnail (the shared footprint)."""
    rows, cols = thumb_b.pixels.shape
    b_from_a = thumbnail_b_from_a(a_from_b, camera, thumb_b.factor)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    warped = cv2.warpPerspective(thumb_b.pixels, b_from_a, (cols, rows), flags=flags)
    inside = cv2.warpPerspective(
        np.full((rows, cols), 255, np.uint8), b_from_a, (cols, rows), flags=flags
    )
    return np.asarray(warped, np.uint8), np.asarray(inside) == 255


def photometric_agreement(
    thumb_a: Thumbnail,
    thumb_b: Thumbnail,
    a_from_b: tuple[float, float, float] | NDArray[np.float64],
    camera: Camera,
    min_overlap_fraction: float = MIN_OVERLAP_FRACTION,
    detail_sigma_px: float = 0.0,
) -> Agreement:
    """How well frame b's image agrees with frame a's under the pose ``a_from_b``.

    Parameters
    ----------
    thumb_a, thumb_b
        :func:`thumbnail` s of the two frames' images, taken by ``camera`` (same factor).
    a_from_b
        ``(x, y, theta)``: the pose of robot frame b in robot frame a [m, rad], as
        :func:`gtslam.estimate_transform` returns it for ``points_a ≈ T · points_b``.
    camera
        The calibrated camera (``K``, ``T_RC``) of both frames.
    min_overlap_fraction
        Overlaps below this fraction of thumbnail a's pixels are not judged.
    detail_sigma_px
        When positive, both images first lose their shading: each pixel minus the Gaussian
        mean (standard deviation ``detail_sigma_px`` thumbnail pixels) of the overlap around
        it, and the NCC is taken over the overlap shrunk by one pixel. Vignetting and light
        that move with the camera then no longer lower the score of a true fit.

    Returns
    -------
    Agreement
        The zero-mean NCC of thumbnail a and thumbnail b warped into a (bilinear) over the
        pixels of a whose floor point b sees (all four neighbours inside b), and that overlap.

    Raises
    ------
    ValueError
        The thumbnails differ in factor or are not the camera's image reduced by it.
    """
    if thumb_a.factor != thumb_b.factor or thumb_a.pixels.shape != thumb_b.pixels.shape:
        raise ValueError("the thumbnails must have the same factor and size")
    factor = thumb_a.factor
    shape = (camera.height // factor, camera.width // factor)
    if thumb_a.pixels.shape != shape:
        raise ValueError(
            f"thumbnails of {thumb_a.pixels.shape[1]}x{thumb_a.pixels.shape[0]} pixels do not "
            f"come from the camera's {camera.width}x{camera.height} images at factor {factor}"
        )
    warped, mask = warp_thumbnail(thumb_b, a_from_b, camera)
    count = int(np.count_nonzero(mask))
    fraction = count / mask.size
    if count == 0 or fraction < min_overlap_fraction:
        return Agreement(math.nan, count, fraction)
    if detail_sigma_px > 0.0:
        inside = mask.astype(np.float32)
        image_a = _detail(thumb_a.pixels, inside, detail_sigma_px)
        image_b = _detail(warped, inside, detail_sigma_px)
        mask = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        a, b = image_a[mask].astype(np.float64), image_b[mask].astype(np.float64)
    else:
        a = thumb_a.pixels[mask].astype(np.float64)
        b = warped[mask].astype(np.float64)
    a -= a.mean()
    b -= b.mean()
    denominator = math.sqrt(float(a @ a) * float(b @ b))
    if denominator == 0.0:
        return Agreement(math.nan, count, fraction)
    return Agreement(float(a @ b) / denominator, count, fraction)


def _detail(
    pixels: NDArray[np.uint8], inside: NDArray[np.float32], sigma_px: float
) -> NDArray[np.float32]:
    """``pixels`` minus their Gaussian mean over the pixels ``inside`` (normalised
    convolution, so that the outside does not bleed in)."""
    image = pixels.astype(np.float32)
    total = cv2.GaussianBlur(image * inside, (0, 0), sigma_px)
    weight = cv2.GaussianBlur(inside, (0, 0), sigma_px)
    return np.asarray(image - total / np.maximum(weight, 1e-6), np.float32)


def _thumbnail_from_full(factor: int) -> NDArray[np.float64]:
    """Full-image pixels to the pixels of a thumbnail reduced by ``factor`` (box centres)."""
    f = float(factor)
    offset = -(f - 1) / (2 * f)
    return np.array([[1 / f, 0.0, offset], [0.0, 1 / f, offset], [0.0, 0.0, 1.0]])
