"""Argument coercion shared by the typed wrappers over ``gtslam._core``.

Float inputs (points, matrices, distributions) may be any real-valued array-like and are
converted to float64; shapes, finiteness and ranges are checked in Rust, which names the
expected layout. Images are never converted: they must already be uint8 NumPy arrays, so no
silent copy or rescaling happens on the hot path.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def as_float64(value: Any, name: str) -> NDArray[np.float64]:
    """Return ``value`` as a float64 array, refusing non-real dtypes with ``TypeError``.

    Integers and other float widths are converted; booleans, complex numbers, strings and
    objects are rejected so that a mistaken argument never turns into silent garbage.
    """
    array = np.asarray(value)
    if array.dtype == np.float64:
        return array
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers (float64), got dtype {array.dtype}")
    return array.astype(np.float64)


def as_image(value: Any, name: str) -> NDArray[np.uint8]:
    """Return ``value`` unchanged if it is a uint8 NumPy array, else raise ``TypeError``."""
    if not isinstance(value, np.ndarray) or value.dtype != np.uint8:
        kind = f"dtype {value.dtype}" if isinstance(value, np.ndarray) else type(value).__name__
        raise TypeError(
            f"{name} must be a numpy uint8 image of shape (H, W) or (H, W, C), got {kind}"
        )
    return value
