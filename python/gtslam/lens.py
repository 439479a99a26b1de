"""Lens distortion: OpenCV's pinhole model and its fisheye model, on pixels.

``Distortion("pinhole", (k1, k2, p1, p2[, k3[, k4, k5, k6]]))`` is the model of
``cv2.undistortPoints`` (radial, rational and tangential terms); ``Distortion("fisheye",
(k1, k2, k3, k4))`` that of ``cv2.fisheye`` (equidistant). Both act on the normalised image
plane (``K⁻¹`` applied): :meth:`Distortion.undistort` takes observed pixels to the pixels of the
ideal pinhole image with the same ``K``, :meth:`Distortion.distort` goes back. The kernels run in
Rust (crate ``gtslam_geometry``, module ``lens``): the inverse by damped Newton iterations to
1e-12 on the normalised plane, refusing a pixel where the model folds over or whose solution
lies beyond the radius where the model first folds. ``K`` must have no skew (OpenCV's models
have none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from gtslam import _core
from gtslam._arrays import as_float64

__all__ = ["LENS_MODELS", "Distortion", "LensModel"]

LensModel = Literal["pinhole", "fisheye"]
#: The distortion models, named as in OpenCV (``cv2`` and ``cv2.fisheye``).
LENS_MODELS: tuple[LensModel, ...] = get_args(LensModel)
#: Coefficient counts each model takes, in OpenCV's order.
COEFFICIENT_COUNTS: dict[LensModel, tuple[int, ...]] = {"pinhole": (4, 5, 8), "fisheye": (4,)}


@dataclass(frozen=True, slots=True)
class Distortion:
    """A lens distortion model and its coefficients, in OpenCV's order.

    ``model`` is ``"pinhole"`` (coefficients ``k1 k2 p1 p2 [k3 [k4 k5 k6]]``: 4, 5 or 8) or
    ``"fisheye"`` (``k1 k2 k3 k4``). Pinhole coefficients are kept in their shortest form
    (trailing zeros that OpenCV's lengths allow dropping are dropped), so equal lenses compare
    equal however they were written.
    """

    model: LensModel
    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.model not in LENS_MODELS:
            raise ValueError(
                f"unknown distortion model {self.model!r}; choose one of {', '.join(LENS_MODELS)}"
            )
        values = tuple(float(c) for c in self.coefficients)
        counts = COEFFICIENT_COUNTS[self.model]
        if len(values) not in counts:
            order = "k1 k2 p1 p2 [k3 [k4 k5 k6]]" if self.model == "pinhole" else "k1 k2 k3 k4"
            raise ValueError(
                f"the {self.model} distortion model takes {' or '.join(map(str, counts))} "
                f"coefficients ({order}), got {len(values)}"
            )
        if not all(math.isfinite(c) for c in values):
            raise ValueError(f"distortion coefficients must be finite, got {values}")
        if self.model == "pinhole":
            padded = values + (0.0,) * (8 - len(values))
            length = next(n for n in counts if not any(padded[n:]))
            values = padded[:length]
        object.__setattr__(self, "coefficients", values)

    def as_array(self) -> NDArray[np.float64]:
        """The coefficients as OpenCV takes them (``distCoeffs`` / ``D``)."""
        return np.array(self.coefficients, np.float64)

    def undistort(self, pixels: Any, K: Any) -> NDArray[np.float64]:
        """The ideal pinhole pixels (same ``K``) of ``(N, 2)`` observed pixels.

        ``ValueError`` names the first pixel that is not finite or where the model folds over.
        """
        return self._map(pixels, K, undistort=True)

    def distort(self, pixels: Any, K: Any) -> NDArray[np.float64]:
        """The observed pixels of ``(N, 2)`` ideal pinhole pixels (the forward model)."""
        return self._map(pixels, K, undistort=False)

    def _map(self, pixels: Any, K: Any, undistort: bool) -> NDArray[np.float64]:
        return _core.lens_pixels(
            as_float64(pixels, "pixels"), as_float64(K, "K"), self.model, self.as_array(), undistort
        )

    def __str__(self) -> str:
        return f"{self.model} ({' '.join(f'{c:g}' for c in self.coefficients)})"
