"""Texture signals: what a method measures of the floor's appearance besides its geometry, and
how that scales a loop's covariance (docs/method.md §6.2).

A signal is a small frozen policy object held by a :class:`gtslam.methods.Method`:

- :meth:`observe` computes what it needs from one image alone (thread-safe, no map state);
- :meth:`tracker` starts the per-map state that scores frames and candidates.

The session core calls these and never asks which method it runs. This module imports
neither OpenCV nor GTSAM at import time (the method table imports it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from gtslam.texture import HistogramAccumulator, histogram_counts, jih_score, kld_score_counts

__all__ = [
    "JihSignal",
    "KldSignal",
    "NoSignal",
    "SignalData",
    "SignalTracker",
    "TextureSettings",
    "TextureSignal",
]


class TextureSettings(Protocol):
    """The settings the signals read (:class:`gtslam.config.TextureConfig`)."""

    @property
    def kld_eps(self) -> float: ...
    @property
    def kld_skip_empty(self) -> bool: ...
    @property
    def jih_bins(self) -> int: ...


#: What a signal keeps of one image: the intensity counts (KLD) and the PNG gray image (JIH).
SignalData = tuple[NDArray[np.uint64] | None, bytes | None]


class SignalTracker:
    """A signal's state in one map. This base keeps nothing: frames score NaN and loops keep
    their covariance; each signal's tracker overrides what it measures."""

    def add_frame(self, session: int, data: SignalData) -> float:
        """Take a new frame's data; returns its per-frame score (NaN when there is none)."""
        return math.nan

    def restore_frame(self, gray_png: bytes | None) -> None:
        """Take a stored frame's data back when a map is reopened."""

    def restore_baseline(self, session: int, counts: NDArray[np.uint64]) -> None:
        """Take a stored baseline back when a map is reopened."""

    def baseline_to_store(self, session: int) -> NDArray[np.uint64] | None:
        """The baseline counts to store with a frame of ``session`` (``None``: nothing)."""
        return None

    def cov_scale(
        self, frame: int, session: int, candidate: int, cand_session: int, score: float
    ) -> float:
        """The factor a loop's covariance is multiplied by (``score`` is the frame's own)."""
        return 1.0


@dataclass(frozen=True, slots=True)
class TextureSignal:
    """A method's texture signal. This base is no signal (loops keep the estimator's
    covariance); :class:`KldSignal` and :class:`JihSignal` override what they measure."""

    @property
    def scores_frames(self) -> bool:
        """Whether the signal scores every frame (per-frame scores, wear maps)."""
        return False

    def check(self, image: object) -> None:
        """Raise ``ValueError`` if the signal cannot use ``image`` (e.g. colour needed)."""

    def observe(self, image: NDArray[np.uint8]) -> SignalData:
        """What the signal keeps of one image."""
        return None, None

    def tracker(self, texture: TextureSettings) -> SignalTracker:
        """Fresh per-map state."""
        return SignalTracker()


#: The methods without a texture signal hold this one.
NoSignal = TextureSignal


class _KldTracker(SignalTracker):
    """The pooled baseline of the first session a frame arrived in, and each frame's KLD
    against it (0 inside the baseline session)."""

    def __init__(self, texture: TextureSettings) -> None:
        self._texture = texture
        self._baseline = HistogramAccumulator()
        self._baseline_session: int | None = None

    def add_frame(self, session: int, data: SignalData) -> float:
        counts = data[0]
        if counts is None:
            return math.nan
        if self._baseline_session is None:
            self._baseline_session = session
        if session == self._baseline_session:
            self._baseline.add_counts(counts)
            return 0.0
        texture = self._texture
        return float(
            kld_score_counts(counts, self._baseline, texture.kld_eps, texture.kld_skip_empty)
        )

    def restore_baseline(self, session: int, counts: NDArray[np.uint64]) -> None:
        self._baseline_session = session
        self._baseline = HistogramAccumulator.from_counts(counts)

    def baseline_to_store(self, session: int) -> NDArray[np.uint64] | None:
        return self._baseline.counts() if session == self._baseline_session else None

    def cov_scale(
        self, frame: int, session: int, candidate: int, cand_session: int, score: float
    ) -> float:
        return 1.0 + score


@dataclass(frozen=True, slots=True)
class KldSignal(TextureSignal):
    """Paper §III-B: the KL divergence of a frame's intensity histogram (per BGR channel, or
    of the gray image with ``gray``) from the pooled histogram of the map's first session;
    a loop's covariance is scaled by ``1 + KLD``."""

    gray: bool = False

    @property
    def scores_frames(self) -> bool:
        return True

    def check(self, image: object) -> None:
        if (
            not self.gray
            and isinstance(image, np.ndarray)
            and image.dtype == np.uint8
            and image.ndim != 3
        ):
            raise ValueError(
                f"the kld methods need a BGR image of shape (H, W, 3), got {image.shape}"
            )

    def observe(self, image: NDArray[np.uint8]) -> SignalData:
        if self.gray:
            from gtslam.imaging import to_gray  # OpenCV only once a frame is observed

            image = to_gray(image)
        return histogram_counts(image), None

    def tracker(self, texture: TextureSettings) -> SignalTracker:
        return _KldTracker(texture)


class _JihTracker(SignalTracker):
    """Every frame's gray image, for the joint-intensity histogram of a candidate pair."""

    def __init__(self, texture: TextureSettings) -> None:
        self._bins = texture.jih_bins
        self._grays: list[bytes] = []

    def add_frame(self, session: int, data: SignalData) -> float:
        self.restore_frame(data[1])
        return math.nan

    def restore_frame(self, gray_png: bytes | None) -> None:
        if gray_png is None:
            raise ValueError("a jih frame has no gray image")
        self._grays.append(gray_png)

    def cov_scale(
        self, frame: int, session: int, candidate: int, cand_session: int, score: float
    ) -> float:
        if session == cand_session:
            return 1.0
        from gtslam.imaging import decode_gray_png

        jih = jih_score(
            decode_gray_png(self._grays[frame]), decode_gray_png(self._grays[candidate]), self._bins
        )
        return 1.0 / (jih + 1e-20)


@dataclass(frozen=True, slots=True)
class JihSignal(TextureSignal):
    """Paper §III-D: the symmetry of the joint intensity histogram of the two gray images of a
    loop between sessions; the loop's covariance is divided by ``JIH + 1e-20``."""

    def observe(self, image: NDArray[np.uint8]) -> SignalData:
        from gtslam.imaging import encode_gray_png

        return None, encode_gray_png(image)

    def tracker(self, texture: TextureSettings) -> SignalTracker:
        return _JihTracker(texture)
