"""Render what the downward camera sees of a floor, through the exact floor-to-image mapping.

A pixel ``(u, v)`` sees the floor point where its ray meets z = 0, so the floor plane and the
image are related by a homography built from ``K`` and ``T_RC`` (docs/method.md §1.3): world
``(X, Y, 0)`` -> robot frame (inverse robot pose) -> camera body frame (``T_RC⁻¹``) -> optical
frame (``R_COᵀ``) -> pixels (``K``). The floor is sampled on a grid finer than its texels and
box-filtered down to the sensor's pixels (anti-aliasing), then blurred by the optics, vignetted,
exposed with a per-frame jitter and given sensor noise. Through a distorted lens each sample
looks up the floor at its undistorted (ideal) pixel, so straight floor lines bend as the lens
bends them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.synthetic.glare import CeilingMap
from gtslam.synthetic.surface import Floor

#: 256 equally likely values of a unit normal variable (its quantiles at (i + 0.5) / 256),
#: rescaled to unit variance: drawing bytes and looking them up is much faster than sampling.
_QUANTILES = np.array([NormalDist().inv_cdf((i + 0.5) / 256) for i in range(256)])
_UNIT_NORMAL = (_QUANTILES / _QUANTILES.std()).astype(np.float32)

#: Sub-samples per texel (at least) along each axis when sampling the floor before box-filtering
#: to pixels.
SAMPLES_PER_TEXEL = 1.5


def pixel_from_world(
    camera: Camera, pose: tuple[float, float, float], plane_z_m: float = 0.0
) -> NDArray[np.float64]:
    """:meth:`Camera.pixel_from_plane` of ``camera`` with the robot at ``pose``."""
    return camera.pixel_from_plane(pose, plane_z_m)


@dataclass(frozen=True, slots=True)
class Photometry:
    """Optics and sensor effects applied to every rendered frame.

    ``blur_px`` is the optics' Gaussian point-spread (standard deviation, pixels);
    ``vignetting`` the relative brightness lost at the image corners; ``dust`` the number of
    out-of-focus specks on the lens window, each dimming a blob (standard deviation a fraction
    ``dust_size`` of the image width) by a fraction ``dust_darkness``; ``glare`` the brightness
    (DN) a mirror-like floor adds where it reflects a ceiling light; ``exposure_sd`` and
    ``white_balance_sd`` the per-frame log-gain jitter of all channels and of each channel;
    ``read_noise`` (DN) and ``shot_noise`` (DN per DN of signal, a variance) the sensor noise.
    """

    blur_px: float = 0.55
    vignetting: float = 0.3
    dust: int = 10
    dust_size: tuple[float, float] = (0.0012, 0.004)
    dust_darkness: tuple[float, float] = (0.15, 0.45)
    glare: float = 100.0
    exposure_sd: float = 0.04
    white_balance_sd: float = 0.015
    read_noise: float = 1.5
    shot_noise: float = 0.05


class Renderer:
    """Renders views of floors with ``texel_m`` texels seen by ``camera``.

    ``ceiling`` (optional) supplies the lights that glossy floor reflects; ``lens_rng`` places
    the dust on the lens (default: a fixed seed). ``photometry=None`` renders the geometry only
    (box-filtered floor samples: no glare, blur, vignetting, dust or noise), which is what
    tests of the mapping need.
    """

    def __init__(
        self,
        camera: Camera,
        texel_m: float,
        photometry: Photometry | None = Photometry(),
        ceiling: CeilingMap | None = None,
        lens_rng: np.random.Generator | None = None,
    ) -> None:
        self.camera = camera
        self.ceiling = ceiling
        self.supersample = max(1, math.ceil(SAMPLES_PER_TEXEL * _ground_pixel_m(camera) / texel_m))
        self._fine = _Sampler(camera, self.supersample)
        self._pixels = _Sampler(camera, 1)
        if photometry is None:
            self._sensor = None
        else:
            lens = np.random.default_rng(0) if lens_rng is None else lens_rng
            self._sensor = _Sensor(photometry, camera, lens)

    def render(
        self,
        floor: Floor,
        pose: tuple[float, float, float],
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.uint8]:
        """The ``(height, width, 3)`` BGR uint8 image of ``floor`` seen from robot ``pose``.

        ``rng`` draws the frame's exposure jitter and noise; it is required unless the renderer
        has no photometry.
        """
        camera, ss = self.camera, self.supersample
        size = (camera.width, camera.height)
        texel_from_pixel = floor.texel_from_world() @ np.linalg.inv(pixel_from_world(camera, pose))
        samples = self._fine.sample(floor.texels, texel_from_pixel)
        if ss > 1:
            samples = cv2.resize(samples, size, interpolation=cv2.INTER_AREA)
        image = np.asarray(samples, np.uint8)
        if self._sensor is None:
            return image
        if rng is None:
            raise ValueError("rendering with photometry needs an rng for exposure and noise")
        signal = image.astype(np.float32)
        if self.ceiling is not None:
            gloss = self._pixels.sample(floor.gloss, texel_from_pixel)
            if gloss.any():
                ceiling_height = self.ceiling.ceiling.height_m
                light = self._pixels.sample(
                    self.ceiling.radiance,
                    self.ceiling.map_from_world()
                    @ np.linalg.inv(pixel_from_world(camera, pose, -ceiling_height)),
                )
                light *= gloss
                glare = self._sensor.photometry.glare / 255
                cv2.scaleAdd(cv2.merge([light] * 3), glare, signal, dst=signal)
        return self._sensor.expose(signal, rng)


class _Sensor:
    """The optics and sensor of :class:`Photometry` for one camera."""

    def __init__(self, photometry: Photometry, camera: Camera, rng: np.random.Generator) -> None:
        self.photometry = photometry
        self.transmission = _transmission(camera, photometry, rng)

    def expose(self, signal: NDArray[np.float32], rng: np.random.Generator) -> NDArray[np.uint8]:
        """Optics blur, vignetting and dust, exposure and white-balance jitter, sensor noise."""
        photometry = self.photometry
        signal = np.asarray(cv2.GaussianBlur(signal, (0, 0), photometry.blur_px), np.float32)
        gains = np.exp(
            photometry.exposure_sd * rng.standard_normal()
            + photometry.white_balance_sd * rng.standard_normal(3)
        )
        cv2.multiply(signal, self.transmission, dst=signal)
        cv2.multiply(signal, (*gains, 0.0), dst=signal)
        # Sensor noise: variance read² + shot·signal, Gaussian.
        sd = cv2.sqrt(
            cv2.add(cv2.multiply(signal, photometry.shot_noise), photometry.read_noise**2)
        )
        noise = _UNIT_NORMAL[rng.integers(0, 256, signal.shape, dtype=np.uint8)]
        cv2.multiply(noise, sd, dst=noise)
        cv2.add(signal, noise, dst=signal)
        cv2.max(signal, 0.0, dst=signal)
        return np.asarray(cv2.convertScaleAbs(signal), np.uint8)


class _Sampler:
    """Samples a source image at every point of a grid of ``supersample`` x ``supersample``
    samples per pixel of ``camera``'s image, given the homography from the ideal (undistorted)
    image's pixels to the source's.

    Sample ``(U, V)`` lies at pixel ``((U - (ss - 1) / 2) / ss, ...)``: the mean of the ss x ss
    samples a pixel averages is the pixel's centre. Without distortion one perspective warp does
    it; with distortion the samples' ideal pixels are found once and each call maps them.
    """

    def __init__(self, camera: Camera, supersample: int) -> None:
        ss = supersample
        self.size = (camera.width * ss, camera.height * ss)
        self.pixel_from_sample = np.array(
            [[1 / ss, 0.0, -(ss - 1) / (2 * ss)], [0.0, 1 / ss, -(ss - 1) / (2 * ss)], [0, 0, 1]]
        )
        self.ideal: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None
        if camera.distortion is not None:
            u, v = np.meshgrid(np.arange(self.size[0]), np.arange(self.size[1]))
            observed = _apply(self.pixel_from_sample, np.column_stack([u.ravel(), v.ravel()]))
            ideal = camera.undistort(observed).astype(np.float32)
            self.ideal = (
                ideal[:, 0].reshape(self.size[::-1]),
                ideal[:, 1].reshape(self.size[::-1]),
            )

    def sample(
        self,
        source: NDArray[np.uint8] | NDArray[np.float32],
        source_from_ideal: NDArray[np.float64],
    ) -> NDArray[Any]:
        """``source`` bilinearly sampled at every grid point (0 outside it)."""
        if self.ideal is None:
            warped = cv2.warpPerspective(
                source,
                source_from_ideal @ self.pixel_from_sample,
                self.size,
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT,
            )
            return np.asarray(warped)
        h = source_from_ideal.astype(np.float32)
        u, v = self.ideal
        w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
        map_u = (h[0, 0] * u + h[0, 1] * v + h[0, 2]) / w
        map_v = (h[1, 0] * u + h[1, 1] * v + h[1, 2]) / w
        remapped = cv2.remap(source, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return np.asarray(remapped)


def _ground_pixel_m(camera: Camera) -> float:
    """The largest floor distance between neighbouring pixels at the image corners [m] (through
    the lens: a distorted image's pixels see the most floor there)."""
    w, h = camera.width - 1, camera.height - 1
    corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], np.float64)
    largest = 0.0
    at_corners = camera.ground_points(corners)
    for step in ((1.0, 0.0), (0.0, 1.0)):
        beside = camera.ground_points(corners + np.array(step))
        largest = max(largest, float(np.linalg.norm(beside - at_corners, axis=1).max()))
    return largest


def _apply(homography: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Apply a 3x3 homography to ``(N, 2)`` points."""
    mapped = np.column_stack([points, np.ones(len(points))]) @ homography.T
    return mapped[:, :2] / mapped[:, 2:]


def _transmission(
    camera: Camera, photometry: Photometry, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Fraction of the light reaching each pixel, ``(height, width, 3)``: vignetting (1 at the
    principal point, about ``1 - vignetting`` at the corners) times the lens dust."""
    cx, cy = camera.K[0, 2], camera.K[1, 2]
    u = np.arange(camera.width, dtype=np.float64)
    v = np.arange(camera.height, dtype=np.float64)
    radius2 = ((u[None, :] - cx) ** 2 + (v[:, None] - cy) ** 2) / (cx**2 + cy**2)
    gain = 1.0 - photometry.vignetting * radius2**1.5
    for _ in range(photometry.dust):
        x, y = rng.uniform(0, camera.width), rng.uniform(0, camera.height)
        sigma = rng.uniform(*photometry.dust_size) * camera.width
        blob = np.exp(-((u[None, :] - x) ** 2 + (v[:, None] - y) ** 2) / (2 * sigma**2))
        gain *= 1.0 - rng.uniform(*photometry.dust_darkness) * blob
    return np.repeat(gain.astype(np.float32)[..., None], 3, axis=2)
