"""Descriptor matching with Lowe's ratio test, as the authors' matcher (docs/method.md §3).

The default is exact brute-force Hamming kNN (k = 2) in Rust (``gtslam_place``: hardware
popcount, query rows split over threads), deterministic and equal to OpenCV's
``BFMatcher(NORM_HAMMING).knnMatch`` with its tie rule (the lowest train index first).
``method="flann"`` reproduces the authors' published 1.0.2 matcher for comparison only:
FLANN's randomised KD-trees over the descriptors cast to float32 (so L2 over the 32 byte
values, not Hamming), approximate and not deterministic. Matching is one-directional: no
cross-check, several query descriptors may match the same train descriptor.

:func:`match_guided` searches only near a predicted motion (docs/method.md §15): each query
descriptor among the train descriptors whose floor point, moved into the query frame by the
prediction, lies within a radius of its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam import _core
from gtslam.features import Features
from gtslam.se2 import transform_points

__all__ = ["Matches", "match_features", "match_guided"]


@dataclass(frozen=True, slots=True, eq=False)
class Matches:
    """Matches between a query and a train descriptor set, in query order.

    Attributes
    ----------
    query_idx, train_idx : ndarray of intp, shape (M,)
        Row of each match in the query and train sets (query_idx increasing).
    distances : ndarray of float64, shape (M,)
        Distance to the best train descriptor: Hamming bits, or L2 for ``method="flann"``.
    """

    query_idx: NDArray[np.intp]
    train_idx: NDArray[np.intp]
    distances: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.query_idx.shape[0])

    def points(
        self, query: Features, train: Features
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The matched floor points ``(query.points_m[query_idx], train.points_m[train_idx])``,
        ready for :func:`gtslam.estimate_transform` (``points_a`` = query)."""
        return query.points_m[self.query_idx], train.points_m[self.train_idx]


def _descriptors(value: Features | NDArray[np.uint8], name: str) -> NDArray[np.uint8]:
    array = value.descriptors if isinstance(value, Features) else value
    if not isinstance(array, np.ndarray) or array.dtype != np.uint8:
        kind = f"dtype {array.dtype}" if isinstance(array, np.ndarray) else type(array).__name__
        raise TypeError(f"{name} must be Features or a uint8 array of shape (N, 32), got {kind}")
    if array.ndim != 2 or array.shape[1] != 32:
        raise ValueError(f"{name} descriptors must have shape (N, 32), got {array.shape}")
    return np.ascontiguousarray(array)


def _flann(query: NDArray[np.uint8], train: NDArray[np.uint8]) -> tuple[NDArray[Any], NDArray[Any]]:
    """Two approximate nearest train rows per query row: a default ``cv2.FlannBasedMatcher``
    (4 randomised KD-trees, 32 checks) over float32 descriptors, index rebuilt per call."""
    pairs = cv2.FlannBasedMatcher().knnMatch(
        query.astype(np.float32), train.astype(np.float32), k=2
    )
    distances = np.array([[m.distance for m in pair] for pair in pairs], dtype=np.float64)
    indices = np.array([[m.trainIdx for m in pair] for pair in pairs], dtype=np.intp)
    return distances.reshape(-1, 2), indices.reshape(-1, 2)


def match_features(
    query: Features | NDArray[np.uint8],
    train: Features | NDArray[np.uint8],
    ratio: float = 0.5,
    method: Literal["bruteforce", "flann"] = "bruteforce",
) -> Matches:
    """Match each query descriptor to its nearest train descriptor, keeping distinct ones.

    A query descriptor is matched when its nearest train descriptor is strictly closer than
    ``ratio`` times the second nearest (``d1 < ratio * d2``; the paper uses 0.5). With fewer
    than two train descriptors the test is undefined and nothing is matched (the authors' code
    reads out of bounds there).

    Parameters
    ----------
    query, train : Features or ndarray of uint8, shape (N, 32)
        The descriptor sets; the query is the current frame.
    ratio : float
        Lowe ratio in [0, 1].
    method : {"bruteforce", "flann"}
        Exact Hamming kNN (deterministic; the default and what gtslam uses), or the authors'
        published FLANN-on-float matcher (approximate, randomised; for comparison only).

    Returns
    -------
    Matches
        In query order.

    Raises
    ------
    TypeError
        Descriptors are not uint8.
    ValueError
        A shape is not (N, 32), ``ratio`` is outside [0, 1] or ``method`` is unknown.
    """
    q = _descriptors(query, "query")
    t = _descriptors(train, "train")
    if not 0.0 <= ratio <= 1.0:
        raise ValueError(f"ratio must be in [0, 1], got {ratio}")
    if method not in ("bruteforce", "flann"):
        raise ValueError(f'method must be "bruteforce" or "flann", got {method!r}')
    if method == "bruteforce":
        query_idx, train_idx, distances = _core.match_ratio(q, t, ratio)
        return Matches(query_idx.astype(np.intp), train_idx.astype(np.intp), distances)
    if len(q) == 0 or len(t) < 2:
        empty = np.empty(0, dtype=np.intp)
        return Matches(empty, empty.copy(), np.empty(0, dtype=np.float64))
    distances, indices = _flann(q, t)
    keep = distances[:, 0] < ratio * distances[:, 1]
    return Matches(
        query_idx=np.flatnonzero(keep).astype(np.intp),
        train_idx=indices[keep, 0],
        distances=distances[keep, 0],
    )


def match_guided(
    query: Features,
    train: Features,
    query_from_train: ArrayLike,
    radius_m: float,
    ratio: float = 0.5,
    max_distance: int = 64,
) -> Matches:
    """Match each query descriptor among the train descriptors predicted near it.

    The train floor points are moved into the query frame by ``query_from_train``; a query
    descriptor's candidates are the train descriptors within ``radius_m`` of its floor point.
    It is matched to the nearest candidate (Hamming, the lowest index first among equals) when
    that is at most ``max_distance`` bits away and, with two or more candidates, strictly
    closer than ``ratio`` times the second (a lone candidate is judged by ``max_distance``
    alone).

    Raises
    ------
    TypeError
        Descriptors are not uint8.
    ValueError
        A shape is wrong, the pose or a point is not finite, ``radius_m`` is not positive,
        ``ratio`` is outside [0, 1] or ``max_distance`` outside [0, 256].
    """
    q = _descriptors(query, "query")
    t = _descriptors(train, "train")
    pose = np.asarray(query_from_train, dtype=np.float64)
    if pose.shape != (3,) or not np.isfinite(pose).all():
        raise ValueError(f"query_from_train must be 3 finite numbers (x, y, theta), got {pose}")
    if isinstance(max_distance, bool) or not 0 <= int(max_distance) <= 256:
        raise ValueError(f"max_distance must be an integer in [0, 256], got {max_distance!r}")
    predicted = transform_points(pose, train.points_m)
    query_idx, train_idx, distances = _core.match_guided(
        q,
        np.ascontiguousarray(query.points_m),
        t,
        np.ascontiguousarray(predicted),
        float(radius_m),
        float(ratio),
        int(max_distance),
    )
    return Matches(query_idx.astype(np.intp), train_idx.astype(np.intp), distances)
