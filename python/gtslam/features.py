"""ORB features on the floor: keypoints, descriptors and their floor points in the robot frame.

This is the authors' ``ImageParser`` (docs/method.md §2): the image is converted to gray, OpenCV's
ORB detects keypoints and computes 32-byte descriptors with the paper's parameters, and each
keypoint is projected to the floor through the camera (:meth:`gtslam.camera.Camera.ground_points`),
so matched points give robot-to-robot transforms directly.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.errors import ConfigError
from gtslam.imagefile import MAX_IMAGE_PIXELS
from gtslam.imaging import to_gray
from gtslam.rectify import feature_camera, feature_image

if TYPE_CHECKING:
    from gtslam.camera import Camera

__all__ = [
    "PAPER_ORB",
    "SPREAD_CANDIDATES",
    "SPREAD_GRID",
    "Features",
    "OrbConfig",
    "camera_gray",
    "extract_features",
    "spread_keypoints",
]

#: The grid (columns, rows) over which a second look spreads its features
#: (:func:`spread_keypoints`): cells of 158 x 142 pixels on the paper's 1266 x 711 images.
SPREAD_GRID = (8, 5)
#: Corners ORB is asked for, per feature kept, before they are spread.
SPREAD_CANDIDATES = 5

_SCORE_TYPES = {"harris": cv2.ORB_HARRIS_SCORE, "fast": cv2.ORB_FAST_SCORE}


@dataclass(frozen=True, slots=True)
class OrbConfig:
    """Parameters of OpenCV's ORB, defaulting to the paper's values (docs/method.md §2, §9).

    Attributes
    ----------
    nfeatures : int
        Most keypoints kept (0 to 1 000 000).
    scale_factor : float
        Pyramid decimation ratio (> 1, at most 8).
    levels : int
        Pyramid levels (1 to 32). With ``scale_factor`` and ``first_level`` they must fit
        the image (checked by :func:`extract_features`): the smallest level keeps at least a
        pixel and the largest (the image enlarged ``scale_factor ** first_level`` times) at
        most :data:`gtslam.imagefile.MAX_IMAGE_PIXELS`.
    edge_threshold : int
        Border in pixels where no keypoint is detected (1 to 512).
    first_level : int
        Pyramid level of the source image (0 <= first_level <= levels - 1).
    wta_k : int
        Points compared per descriptor element: 2, 3 or 4. Only 2 gives descriptors for which
        Hamming distance is the right metric (what :mod:`gtslam.matching` uses).
    score_type : {"harris", "fast"}
        Keypoint ranking.
    patch_size : int
        Side of the oriented BRIEF patch in pixels (2 to 512). The paper's 36 differs from
        OpenCV's 31, so OpenCV uses its seeded random test pattern: a vocabulary must be trained
        with the same setting.
    fast_threshold : int
        FAST corner threshold (1 to 255).

    The upper bounds keep OpenCV's allocations in proportion: it reserves memory for
    ``nfeatures`` keypoints, pads every pyramid level by ``edge_threshold`` and
    ``patch_size`` pixels on each side and keeps ``levels`` images.
    """

    nfeatures: int = 1000
    scale_factor: float = 1.75
    levels: int = 2
    edge_threshold: int = 31
    first_level: int = 0
    wta_k: int = 2
    score_type: Literal["harris", "fast"] = "harris"
    patch_size: int = 36
    fast_threshold: int = 12

    def __post_init__(self) -> None:
        integers = (
            "nfeatures",
            "levels",
            "edge_threshold",
            "first_level",
            "wta_k",
            "patch_size",
            "fast_threshold",
        )
        for name in integers:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ConfigError(f"orb.{name} must be an integer, got {value!r}")
        if isinstance(self.scale_factor, bool) or not isinstance(
            self.scale_factor, int | float | np.floating | np.integer
        ):
            raise ConfigError(f"orb.scale_factor must be a number, got {self.scale_factor!r}")
        memory = "OpenCV's memory grows with it"
        checks = (
            (0 <= self.nfeatures <= 1_000_000, f"nfeatures must be in 0..1000000 ({memory})"),
            (math.isfinite(self.scale_factor), "scale_factor must be finite"),
            (1.0 < self.scale_factor <= 8.0, "scale_factor must be > 1 and <= 8"),
            (1 <= self.levels <= 32, f"levels must be in 1..32 ({memory})"),
            (1 <= self.edge_threshold <= 512, f"edge_threshold must be in 1..512 ({memory})"),
            (self.first_level >= 0, "first_level must be >= 0"),
            (self.first_level <= self.levels - 1, "first_level must be <= levels - 1"),
            (self.wta_k in (2, 3, 4), "wta_k must be 2, 3 or 4"),
            (2 <= self.patch_size <= 512, f"patch_size must be in 2..512 ({memory})"),
            (
                1 <= self.fast_threshold <= 255,
                "fast_threshold must be in 1..255 (intensities differ by at most 255)",
            ),
            (self.score_type in _SCORE_TYPES, 'score_type must be "harris" or "fast"'),
        )
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"orb.{message}, got {self}")

    def pyramid_problem(self, width: int, height: int) -> str | None:
        """Why the image pyramid does not fit a ``width`` x ``height`` image (its smallest
        level under a pixel, its largest over :data:`gtslam.imagefile.MAX_IMAGE_PIXELS`), or
        ``None``."""
        shrink = float(self.scale_factor) ** (self.levels - 1 - self.first_level)
        if min(width, height) / shrink < 1.0:
            return (
                f"orb.levels = {self.levels} with orb.scale_factor = {self.scale_factor:g} and "
                f"orb.first_level = {self.first_level} shrink a {width}x{height} image below a "
                "pixel at the top of the pyramid; use fewer levels or a smaller scale factor"
            )
        enlarged = width * height * float(self.scale_factor) ** (2 * self.first_level)
        if enlarged > MAX_IMAGE_PIXELS:
            return (
                f"orb.first_level = {self.first_level} with orb.scale_factor = "
                f"{self.scale_factor:g} enlarges a {width}x{height} image to {enlarged:.3g} "
                f"pixels, more than the {MAX_IMAGE_PIXELS} gtslam allows"
            )
        return None

    def create(self) -> Any:
        """A new ``cv2.ORB`` with these parameters."""
        return cv2.ORB.create(
            nfeatures=int(self.nfeatures),
            scaleFactor=float(self.scale_factor),
            nlevels=int(self.levels),
            edgeThreshold=int(self.edge_threshold),
            firstLevel=int(self.first_level),
            WTA_K=int(self.wta_k),
            scoreType=_SCORE_TYPES[self.score_type],
            patchSize=int(self.patch_size),
            fastThreshold=int(self.fast_threshold),
        )


@dataclass(frozen=True, slots=True, eq=False)
class Features:
    """The ORB features of one image; arrays are read-only and row-aligned.

    Attributes
    ----------
    points_m : ndarray of float64, shape (N, 2)
        Floor point of each keypoint in the robot frame, metres (``points`` is its deprecated
        name).
    descriptors : ndarray of uint8, shape (N, 32)
        ORB descriptor of each keypoint.
    keypoints_px : ndarray of float64, shape (N, 2)
        Keypoint (u, v) in level-0 pixel coordinates.
    """

    points_m: NDArray[np.float64]
    descriptors: NDArray[np.uint8]
    keypoints_px: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.points_m.shape[0])

    @property
    def points(self) -> NDArray[np.float64]:
        """Deprecated name of :attr:`points_m`."""
        warnings.warn("Features.points is deprecated; use points_m", DeprecationWarning, 2)
        return self.points_m


#: The paper's ORB parameters (the defaults of :class:`OrbConfig`).
PAPER_ORB = OrbConfig()

# ORB objects are cached per configuration and per thread: OpenCV does not promise that one
# detector may run in several threads at once.
_detectors = threading.local()


def _detector(orb: OrbConfig) -> Any:
    cache: dict[OrbConfig, Any] | None = getattr(_detectors, "cache", None)
    if cache is None:
        cache = _detectors.cache = {}
    detector = cache.get(orb)
    if detector is None:
        detector = cache[orb] = orb.create()
    return detector


def camera_gray(image: Any, camera: Camera) -> NDArray[np.uint8]:
    """The gray version of a BGR (H, W, 3) or gray (H, W) / (H, W, 1) uint8 image of the
    camera's size (``TypeError`` / ``ValueError`` naming the problem otherwise): what
    :func:`extract_features` detects on, so that a caller who needs the gray image too converts
    once."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        kind = f"dtype {image.dtype}" if isinstance(image, np.ndarray) else type(image).__name__
        raise TypeError(
            f"image must be a numpy uint8 array of shape (H, W) or (H, W, 3) (BGR), got {kind}"
        )
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(
            f"image must have shape (H, W) or (H, W, 3) (BGR), got shape {image.shape}"
        )
    if image.shape[:2] != (camera.height, camera.width):
        raise ValueError(
            f"image is {image.shape[1]}x{image.shape[0]} pixels but the camera is calibrated "
            f"for {camera.width}x{camera.height}"
        )
    return to_gray(np.ascontiguousarray(image))


def _read_only(array: NDArray[Any]) -> NDArray[Any]:
    array.setflags(write=False)
    return array


def extract_features(
    image: NDArray[np.uint8],
    camera: Camera,
    orb: OrbConfig = PAPER_ORB,
    mode: Literal["exact", "paper"] = "exact",
    undistort: Literal["image", "keypoints"] = "image",
) -> Features:
    """Detect ORB keypoints in an image and project them to the floor.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3) or (H, W)
        A BGR image as ``cv2.imread`` returns it, or a gray one; its size must match the
        camera's. Any strides.
    camera : Camera
        The calibrated floor camera that took the image.
    orb : OrbConfig
        ORB parameters; the paper's by default.
    mode : {"exact", "paper"}
        Floor projection: exact ray-plane intersection, or the authors' depth = camera-height
        approximation (see :func:`gtslam.geometry.ground_points`).
    undistort : {"image", "keypoints"}
        Through a distorted lens: rectify the image before ORB (the keypoints are then pixels
        of the ideal image) or undistort the keypoints found in the raw image
        (:mod:`gtslam.rectify`). Ignored for a rectified camera.

    Returns
    -------
    Features
        Floor points (robot frame, metres), descriptors and pixel keypoints, N rows each
        (N = 0 when the image has no corners).

    Raises
    ------
    TypeError
        The image is not a uint8 array.
    ValueError
        The image shape is not (H, W) or (H, W, 3), or its size differs from the camera's.
    ConfigError
        ``orb``'s pyramid does not fit the image (:meth:`OrbConfig.pyramid_problem`).
    """
    view = feature_camera(camera, undistort)
    gray, mask = feature_image(camera_gray(image, camera), camera, view)
    return features_in(gray, view, orb, mode, mask)


def features_in(
    gray: NDArray[np.uint8],
    camera: Camera,
    orb: OrbConfig,
    mode: Literal["exact", "paper"],
    mask: NDArray[np.uint8] | None = None,
    spread: bool = False,
) -> Features:
    """:func:`extract_features` of a gray image of ``camera``'s size whose pixels ``camera``
    projects (a raw image, or a rectified one with the rectified camera), ORB restricted to
    ``mask``'s non-zero pixels when given; with ``spread`` the features are spread over the
    image (:func:`spread_keypoints`)."""
    problem = orb.pyramid_problem(camera.width, camera.height)
    if problem is not None:
        raise ConfigError(problem)
    if spread:
        many = _detector(replace(orb, nfeatures=SPREAD_CANDIDATES * orb.nfeatures))
        chosen = spread_keypoints(many.detect(gray, mask), gray.shape, orb.nfeatures)
        keypoints, descriptors = _detector(orb).compute(gray, chosen)
    else:
        keypoints, descriptors = _detector(orb).detectAndCompute(gray, mask)
    # KeyPoint.convert reads every point in C++ (0.04 ms against 0.6 ms for a Python loop).
    pixels = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float64).reshape(-1, 2)
    if descriptors is None:
        descriptors = np.empty((0, 32), dtype=np.uint8)
    points = camera.ground_points(pixels, mode)
    return Features(
        points_m=_read_only(np.ascontiguousarray(points, dtype=np.float64)),
        descriptors=_read_only(np.ascontiguousarray(descriptors, dtype=np.uint8)),
        keypoints_px=_read_only(pixels),
    )


def spread_keypoints(
    keypoints: Sequence[cv2.KeyPoint],
    shape: tuple[int, ...],
    count: int,
    grid: tuple[int, int] = SPREAD_GRID,
) -> list[cv2.KeyPoint]:
    """At most ``count`` of ``keypoints`` (of an image of ``shape``) spread over the image:
    the strongest ``count // cells`` of each cell of a ``grid`` (columns, rows), then the
    strongest of the rest up to ``count``; strongest first within each part.

    ORB keeps the image's strongest corners, which on a floor partly covered by something new
    (tape, a repair) sit on the new part: the known floor between keeps few features and a
    fit to the map finds too few matches. Spread, every part of the image keeps its share."""
    if not keypoints:
        return []
    columns, rows = grid
    height, width = shape[:2]
    pixels = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float64).reshape(-1, 2)
    response = np.fromiter((k.response for k in keypoints), np.float64, len(keypoints))
    column = np.clip((pixels[:, 0] * columns / width).astype(np.int64), 0, columns - 1)
    row = np.clip((pixels[:, 1] * rows / height).astype(np.int64), 0, rows - 1)
    cell = row * columns + column
    order = np.lexsort((-response, cell))  # by cell, strongest first within each
    first_of_cell = np.searchsorted(cell[order], np.arange(columns * rows))
    rank = np.arange(len(order)) - first_of_cell[cell[order]]
    quota = count // (columns * rows)
    share, rest = order[rank < quota], order[rank >= quota]
    rest = rest[np.argsort(-response[rest], kind="stable")][: max(count - len(share), 0)]
    chosen = np.concatenate([share[np.argsort(-response[share], kind="stable")], rest])
    return [keypoints[i] for i in chosen[:count]]
