"""Fragments (docs/method.md §10): the parts of a session that no verified step joins to the
rest. A fragment keeps its own pose graph, in the frame of its first pose, and floats until
enough verified loops agree on where it lies; then its frames and factors join the map (or an
older fragment). This module holds the plain pieces: the fragment, the verified loop between
two parts (:class:`Link`) and the search for the loops that agree."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gtslam.graph import PoseGraph
from gtslam.se2 import between, compose, inverse

__all__ = ["Fragment", "Link", "agreeing_links", "part_from_part"]


@dataclass(slots=True, eq=False)
class Fragment:
    """A floating part of session ``session``: its number, its graph (poses relative to its
    first frame) and its frames in order."""

    fragment_id: int
    session: int
    graph: PoseGraph
    frames: list[int] = field(default_factory=list)


@dataclass(frozen=True, slots=True, eq=False)
class Link:
    """A verified loop between two parts of the map that are not joined: the pose of frame
    ``candidate`` in frame ``frame`` (x, y, theta) with its (scaled) covariance."""

    frame: int
    candidate: int
    pose: tuple[float, float, float]
    cov: NDArray[np.float64]


def part_from_part(
    link: Link, part_from_frame: NDArray[np.float64], other_from_candidate: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Where the candidate's part lies in the frame's part, by one link: ``part_from_other =
    part_from_frame ∘ frame_from_candidate ∘ candidate_from_other``."""
    part_from_candidate = compose(part_from_frame, np.asarray(link.pose, dtype=np.float64))
    return compose(part_from_candidate, inverse(other_from_candidate))


def agreeing_links(
    transforms: Sequence[NDArray[np.float64]], tolerance_m: float, tolerance_rad: float
) -> list[int]:
    """The indices of the largest set of ``transforms`` (each link's ``part_from_other``)
    within ``tolerance_m`` and ``tolerance_rad`` of one of them (the first such set on ties;
    empty for no transforms)."""
    best: list[int] = []
    for hypothesis in transforms:
        members = [
            index
            for index, transform in enumerate(transforms)
            if _within(between(hypothesis, transform), tolerance_m, tolerance_rad)
        ]
        if len(members) > len(best):
            best = members
    return best


def _within(error: NDArray[np.float64], tolerance_m: float, tolerance_rad: float) -> bool:
    return bool(np.hypot(error[0], error[1]) <= tolerance_m and abs(error[2]) <= tolerance_rad)
