"""Localisation on a stored map without changing it (docs/method.md §10.5).

:class:`Localizer` places one observed image in the world of a map: it verifies candidate map
frames with the checks of registration (docs/method.md §10.1) and answers only when enough
verified fits agree on one pose; otherwise it answers ``None`` ("I don't know"). A *global*
call takes its candidates from place recognition; a *tracked* call (a ``prior`` pose, with the
wheel odometry since it when known) takes the map frames nearest the predicted pose and needs
fewer fits, each within the prediction's uncertainty. Nothing of the map is changed.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.config import Config
from gtslam.errors import FrameError
from gtslam.fragments import agreeing_links
from gtslam.loop_closing import covariance_gate
from gtslam.mapstate import MapState
from gtslam.observation import Observer
from gtslam.records import Observation, StageTimes
from gtslam.registration import MotionPrior, Registrar, View
from gtslam.se2 import as_array, between, compose, inverse, pose2

__all__ = ["Localization", "Localizer", "localization_inputs"]

#: How many times ``loop.max_candidates`` a global call verifies at most (measured on `small`:
#: 3 left a third of the frames that register with some map frame without a candidate that
#: does).
_GLOBAL_WIDEN = 8
#: Map frames a tracked call verifies at most, nearest the prediction first.
_TRACKED_CANDIDATES = 5
#: The best place-recognition candidates of a global call followed by their nearest frames.
_EXPANDED = 5
_NEIGHBOURS = 2


def localization_inputs(
    prior: ArrayLike | gtsam.Pose2 | None, wheel_odometry: ArrayLike | gtsam.Pose2 | None
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """:meth:`gtslam.Slam.localize`'s ``prior`` and ``wheel_odometry`` as pose arrays (each
    ``None`` when not given); :class:`FrameError` for one that is not a valid pose, or wheel
    odometry without a prior."""
    try:
        start = None if prior is None else as_array(pose2(prior))
        wheel = None if wheel_odometry is None else as_array(pose2(wheel_odometry))
    except ValueError as error:
        raise FrameError(str(error)) from error
    if wheel is not None and start is None:
        raise FrameError("wheel_odometry is the motion since a prior: pass the prior too")
    return start, wheel


@dataclass(frozen=True, slots=True, eq=False)
class Localization:
    """Where an image was taken: ``pose`` (x, y, theta) [m, rad] in the map's world, ``cov``
    its 3x3 covariance (the tightest agreeing fit's, in the robot frame), ``frames`` the map
    frames whose verified fits agree on it, and ``score``: the share of verified candidates
    that agree."""

    pose: NDArray[np.float64]
    cov: NDArray[np.float64]
    frames: tuple[int, ...]
    score: float


class Localizer:
    """Localises images on a map.

    Parameters
    ----------
    config : Config
        The map's configuration: its loop settings (candidates, covariance gate), its checks
        (``checks.localize_fits`` agreeing fits for a global answer, the tolerances of their
        agreement, ``checks.motion_sigmas`` for a tracked one).
    registrar : Registrar
        Registration with the configuration's checks.
    observer : Observer, optional
        The map's observer: it finds the features of a second look.
    """

    def __init__(
        self, config: Config, registrar: Registrar, observer: Observer | None = None
    ) -> None:
        self._config = config
        self._registrar = registrar
        self._observer = observer
        self._table: tuple[int, dict[int, NDArray[np.float64]]] = (-1, {})

    def localize(
        self,
        state: MapState,
        observation: Observation,
        prior: NDArray[np.float64] | None,
        wheel_odometry: NDArray[np.float64] | None,
        times: StageTimes,
    ) -> Localization | None:
        """The pose of ``observation`` in ``state``'s world, or ``None`` when the verified fits
        do not agree on one. With ``prior`` (a world pose, e.g. the previous answer) and
        ``wheel_odometry`` (the motion since it, ``prior_from_now``) the call is tracked, and
        global when tracking finds nothing. A global search that finds no answer is made
        once more with the image's features spread over it (``checks.localize_second_look``,
        given the observer and an observation that keeps its image).

        Candidates are verified in order; a verified fit at a place not seen yet puts the map
        frames nearest that place first in the queue (they see the same floor, and confirm
        or refute it). The call stops once enough fits agree."""
        where = self._world_poses(state)
        if prior is not None:
            predicted = prior if wheel_odometry is None else compose(prior, wheel_odometry)
            queue = deque(self._nearest(where, predicted))
            tracked = self._search(state, observation, where, queue, predicted, 1, times)
            if tracked is not None:
                return tracked
        needed = self._config.checks.localize_fits
        found = self._global(state, observation, where, needed, times)
        if found is None and self._observer and self._config.checks.localize_second_look:
            again = self._observer.second_look(observation)
            if again is not None:
                # One fit more: with three, the second look answered 2 of 300 frames of
                # another floor of the same tiles, with four none (benches/RESULTS.md).
                found = self._global(state, again, where, needed + 1, times)
        return found

    def _global(
        self,
        state: MapState,
        observation: Observation,
        where: dict[int, NDArray[np.float64]],
        needed: int,
        times: StageTimes,
    ) -> Localization | None:
        """A global search: place recognition's candidates, ``needed`` fits agreeing."""
        queue = deque(self._global_candidates(state, observation, where))
        return self._search(state, observation, where, queue, None, needed, times)

    def _search(
        self,
        state: MapState,
        observation: Observation,
        where: dict[int, NDArray[np.float64]],
        queue: deque[int],
        predicted: NDArray[np.float64] | None,
        needed: int,
        times: StageTimes,
    ) -> Localization | None:
        """Verify ``queue`` (growing it around each new place) until ``needed`` fits agree
        (each fit's motion judged against ``predicted`` when given)."""
        checks = self._config.checks
        budget = self._global_budget(len(where)) if predicted is None else 2 * _TRACKED_CANDIDATES
        view = View(observation.features, observation.thumbnail)
        poses: list[NDArray[np.float64]] = []
        covs: list[NDArray[np.float64]] = []
        frames: list[int] = []
        tried: set[int] = set()
        places: list[NDArray[np.float64]] = []  # the places whose neighbours were queued
        while queue and len(tried) < budget:
            candidate = queue.popleft()
            if candidate in tried:
                continue
            tried.add(candidate)
            found = self._fit(state, view, candidate, where[candidate], predicted, times)
            if found is None:
                continue
            pose, cov = found
            poses.append(pose)
            covs.append(cov)
            frames.append(candidate)
            tolerance = (checks.attach_tolerance_m, checks.attach_tolerance_rad)
            if len(agreeing_links(poses, *tolerance)) >= needed:
                break
            if not any(len(agreeing_links([place, pose], *tolerance)) == 2 for place in places):
                places.append(pose)
                near = [f for f in self._nearest(where, pose) if f not in tried]
                queue.extendleft(reversed(near))
                budget += len(near)  # a verified place's neighbours are tried beyond the budget
        return self._verdict(poses, covs, frames, len(tried), needed)

    def _fit(
        self,
        state: MapState,
        view: View,
        candidate: int,
        world_from_candidate: NDArray[np.float64],
        predicted: NDArray[np.float64] | None,
        times: StageTimes,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The world pose and covariance that a verified fit to ``candidate`` gives (its
        motion judged against ``predicted`` when given), or ``None``."""
        motion = None
        if predicted is not None:
            x, y, theta = (float(v) for v in between(predicted, world_from_candidate))
            sx, sy, st = self._config.checks.motion_sigmas
            motion = MotionPrior((x, y, theta), (sx, sy, st))
        fit = self._registrar.register(view, state.view(candidate), times, motion, loose=True)
        if not fit.usable or fit.estimate is None:
            return None
        cov = np.asarray(fit.estimate.cov, dtype=np.float64)
        lambda_max = float(np.log10(np.linalg.eigvalsh(cov).max()))
        if not covariance_gate(lambda_max, self._config.loop.max_log10_lambda):
            return None
        frame_from_candidate = np.asarray(fit.estimate.pose, dtype=np.float64)
        return compose(world_from_candidate, inverse(frame_from_candidate)), cov

    def _verdict(
        self,
        poses: list[NDArray[np.float64]],
        covs: list[NDArray[np.float64]],
        frames: list[int],
        verified: int,
        needed: int,
    ) -> Localization | None:
        """The answer of the fits that agree, when ``needed`` do and no rival set is as
        large."""
        checks = self._config.checks
        agreeing = agreeing_links(poses, checks.attach_tolerance_m, checks.attach_tolerance_rad)
        if len(agreeing) < needed:
            return None
        rest = [i for i in range(len(poses)) if i not in agreeing]
        rival = agreeing_links(
            [poses[i] for i in rest], checks.attach_tolerance_m, checks.attach_tolerance_rad
        )
        if len(rival) >= len(agreeing):
            return None  # two places fit as well: no answer rather than a guess
        tightest = min(agreeing, key=lambda i: float(np.trace(covs[i])))
        return Localization(
            poses[tightest].copy(),
            covs[tightest].copy(),
            tuple(frames[i] for i in agreeing),
            len(agreeing) / max(verified, 1),
        )

    def _global_candidates(
        self, state: MapState, observation: Observation, where: dict[int, NDArray[np.float64]]
    ) -> list[int]:
        """Map frames with a pose, best place-recognition score first. No score threshold:
        a floor that changed between sessions scores low, and the verified fits decide."""
        vector = state.places.vector(observation.features)
        if vector is None:
            return []
        results = state.places.query(vector, top_k=None, min_score=0.0)
        located = [frame for frame, _ in results if frame in where]
        best = located[: self._global_budget(len(located))]
        # Each of the best few is followed by the map frames nearest it: they see the same
        # floor, and one of them may register where the best-scoring frame does not.
        queue: list[int] = []
        for rank, frame in enumerate(best):
            near = self._nearest(where, where[frame], _NEIGHBOURS + 1) if rank < _EXPANDED else []
            queue += [f for f in dict.fromkeys([frame, *near]) if f not in queue]
        return queue

    def _global_budget(self, frames: int) -> int:
        """Fits a global call tries at most: ``_GLOBAL_WIDEN`` times ``loop.max_candidates``
        (every frame without a cap)."""
        most = self._config.loop.max_candidates
        return frames if most is None else most * _GLOBAL_WIDEN

    @staticmethod
    def _nearest(
        where: dict[int, NDArray[np.float64]],
        predicted: NDArray[np.float64],
        count: int = _TRACKED_CANDIDATES,
    ) -> list[int]:
        """The ``count`` map frames nearest the predicted position, nearest first."""
        if not where:
            return []
        frames = list(where)
        positions = np.array([where[frame][:2] for frame in frames])
        distance = np.hypot(*(positions - predicted[:2]).T)
        order = np.argsort(distance, kind="stable")[:count]
        return [frames[i] for i in order]

    def _world_poses(self, state: MapState) -> dict[int, NDArray[np.float64]]:
        """Every map frame with a pose in the world (``original-many``'s finished sessions
        included), computed once per map size."""
        size, table = self._table
        if size != len(state.records):
            table = {}
            for session_id, poses in state.poses().items():
                for frame, pose in zip(state.sessions[session_id].frames, poses, strict=True):
                    if np.isfinite(pose).all():
                        table[frame] = pose
            self._table = (len(state.records), table)
        return table
