"""What one image yields before it meets the map: ORB features on the floor, the method's
texture-signal data and the photometric check's thumbnail (:meth:`gtslam.Slam.observe`)."""

from __future__ import annotations

from dataclasses import replace
from time import perf_counter

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.config import Config
from gtslam.errors import FrameError
from gtslam.features import Features, camera_gray, features_in
from gtslam.photometric import IdealThumbnails
from gtslam.records import Observation
from gtslam.rectify import feature_camera, feature_image

__all__ = ["Observer"]


class Observer:
    """Observes images for one configuration and camera; thread-safe (reads no map state)."""

    def __init__(self, config: Config, camera: Camera) -> None:
        self._config = config
        self._camera = camera
        # Features are found in this camera's pixels: the ideal image when images are
        # rectified, else the raw one (gtslam.rectify).
        self._view = feature_camera(camera, config.ground.undistort)
        self._thumbnails = IdealThumbnails(self._view)
        # What an Observation depends on: only one made with equal settings may be inserted.
        self._key = (
            config.method,
            config.orb,
            config.ground,
            config.checks.enabled,
            camera,
        )

    def observe(self, image_bgr: NDArray[np.uint8], features_only: bool = False) -> Observation:
        """The image's observation (``TypeError`` for a non-uint8 array, :class:`FrameError`
        for a wrong shape or size); with ``features_only`` the ORB features alone, completed
        by :meth:`take`."""
        start = perf_counter()
        try:
            self._config.policy.signal.check(image_bgr)
            features, gray = self._features(image_bgr)
        except ValueError as error:
            raise FrameError(str(error)) from error
        seconds = perf_counter() - start
        found = Observation(features, None, None, seconds, self._key, None, image_bgr, gray)
        return found if features_only else self._completed(found)

    def second_look(self, observation: Observation) -> Observation | None:
        """``observation`` with its features found again spread over the image
        (:func:`gtslam.features.spread_keypoints`), for a localisation the first features
        could not answer; ``None`` when it keeps no image."""
        if observation.image is None:
            return None
        return replace(observation, features=self._features(observation.image, spread=True)[0])

    def _features(
        self, image_bgr: NDArray[np.uint8], spread: bool = False
    ) -> tuple[Features, NDArray[np.uint8]]:
        """The image's features and the gray image ORB looked at (converted and rectified
        once, for ORB and the thumbnail)."""
        gray, mask = feature_image(camera_gray(image_bgr, self._camera), self._camera, self._view)
        projection = self._config.ground.projection
        features = features_in(gray, self._view, self._config.orb, projection, mask, spread)
        return features, gray

    def take(self, image_bgr: NDArray[np.uint8] | Observation) -> Observation:
        """``image_bgr``'s complete observation, or ``image_bgr`` itself (completed) when it is
        one made with this observer's settings (``ValueError`` otherwise)."""
        if not isinstance(image_bgr, Observation):
            return self.observe(image_bgr)
        if image_bgr.maker != self._key:
            raise ValueError(
                "the observation was made for a different method, ORB, ground projection "
                "or camera than this map's"
            )
        return self._completed(image_bgr)

    def _completed(self, found: Observation) -> Observation:
        """``found`` with the texture signal's data and the thumbnail (itself if it has them)."""
        if found.feature_gray is None:
            return found
        assert found.image is not None, "an observation of features only keeps its image"
        start = perf_counter()
        counts, gray_png = self._config.policy.signal.observe(found.image)
        small = self._thumbnails(found.feature_gray) if self._config.checks.enabled else None
        seconds = found.seconds + perf_counter() - start
        return replace(
            found,
            counts=counts,
            gray_png=gray_png,
            seconds=seconds,
            thumbnail=small,
            feature_gray=None,
        )
