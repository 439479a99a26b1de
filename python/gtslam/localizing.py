"""``gtslam localize``'s work: localise a dataset's (or a recording's) frames on a stored map,
read only (:meth:`gtslam.Slam.localize`, docs/method.md §10.5), and write ``localized.csv`` and
``summary.json``.

Each frame is localised globally (place recognition and verified fits), or with ``track`` from
the previous frame's answer when there is one. With the dataset's ground truth each answer is
scored: the targets count the frames localised within 2 cm and those wrong by more than
10 cm.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from time import perf_counter

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.dataset import Dataset
from gtslam.driver import SessionSource, dataset_sources
from gtslam.localization import Localization
from gtslam.runner import chosen_sessions, write_csv
from gtslam.se2 import between
from gtslam.slam import Slam

__all__ = [
    "LOCALIZED_COLUMNS",
    "LocalizedFrames",
    "localize_dataset",
    "localize_sources",
    "write_localized",
]

#: ``localized.csv``: the frame, its pose (``nan`` where unknown), the share of verified
#: candidates that agree, how many map frames agree, and the error against the ground truth.
LOCALIZED_COLUMNS = (
    "session",
    "frame",
    "x",
    "y",
    "theta",
    "score",
    "map_frames",
    "err_m",
    "err_deg",
    "seconds",
)
#: Within this a localisation is right, beyond :data:`WRONG_M` wrong [m].
RIGHT_M = 0.02
WRONG_M = 0.10


@dataclass(frozen=True, slots=True, eq=False)
class LocalizedFrames:
    """The answers (``None``: unknown) for ``frames`` ((session, index) each), their ground
    truth, and each call's and each bare observation's time [s]."""

    frames: list[tuple[int, int]]
    answers: list[Localization | None]
    truth: NDArray[np.float64]
    seconds: NDArray[np.float64]
    observe_seconds: NDArray[np.float64]

    def errors(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position [m] and heading [deg] error per frame (NaN where unknown)."""
        err_m = np.full(len(self.answers), math.nan)
        err_deg = np.full(len(self.answers), math.nan)
        for row, answer in enumerate(self.answers):
            if answer is not None:
                error = between(self.truth[row], answer.pose)
                err_m[row] = math.hypot(error[0], error[1])
                err_deg[row] = abs(math.degrees(error[2]))
        return err_m, err_deg

    def summary(self) -> dict[str, float | int]:
        """Counts and rates: localised, with ground truth, within :data:`RIGHT_M` and wrong by
        more than :data:`WRONG_M` (of the frames with ground truth), and the median call time
        against the median bare observation."""
        err_m, _ = self.errors()
        count = len(self.answers)
        known = np.isfinite(err_m)
        with_truth = int(np.isfinite(self.truth).all(axis=1).sum())
        return {
            "frames": count,
            "localized": sum(answer is not None for answer in self.answers),
            "with_truth": with_truth,
            "within_2cm": int((err_m[known] <= RIGHT_M).sum()),
            "wrong_over_10cm": int((err_m[known] > WRONG_M).sum()),
            "within_2cm_fraction": float((err_m[known] <= RIGHT_M).sum() / max(with_truth, 1)),
            "median_call_s": float(np.median(self.seconds)) if count else math.nan,
            "median_observe_s": float(np.median(self.observe_seconds)) if count else math.nan,
        }


def localize_dataset(
    map_path: str | PathLike[str],
    dataset: Dataset,
    sessions: Sequence[int] | None = None,
    track: bool = False,
    progress: bool = True,
) -> LocalizedFrames:
    """Localise every frame of ``sessions`` of ``dataset`` (default: all) on the map file
    ``map_path``, opened read only (its camera must be the dataset's)."""
    sources = dataset_sources(chosen_sessions(dataset, sessions))
    return localize_sources(map_path, sources, dataset.camera, track, progress)


def localize_sources(
    map_path: str | PathLike[str],
    sources: Sequence[SessionSource],
    camera: Camera | None = None,
    track: bool = False,
    progress: bool = True,
) -> LocalizedFrames:
    """Localise every frame of ``sources`` (a dataset's sessions, videos, image folders, bags)
    on the map file ``map_path``, opened read only; ``camera`` (default: the map's) must be
    the map's. Frames without ground truth get NaN truth (and no error)."""
    from tqdm import tqdm

    frames, answers, truth, seconds, observed = [], [], [], [], []
    with Slam.open(map_path, camera=camera, readonly=True) as slam:
        total = sum(len(source) for source in sources)
        with tqdm(total=total, desc="localize", unit="frame", disable=not progress) as bar:
            for source in sources:
                previous: Localization | None = None
                for frame in source.frames():
                    image = frame.load()
                    start = perf_counter()
                    observation = slam.observe(image)
                    middle = perf_counter()
                    prior = previous.pose if (track and previous is not None) else None
                    previous = slam.localize(observation, prior=prior)
                    seconds.append(perf_counter() - start)
                    observed.append(middle - start)
                    frames.append(frame.source)
                    answers.append(previous)
                    truth.append(frame.truth or (math.nan,) * 3)
                    bar.update()
    return LocalizedFrames(
        frames,
        answers,
        np.array(truth, dtype=np.float64).reshape(-1, 3),
        np.array(seconds),
        np.array(observed),
    )


def write_localized(out: Path, result: LocalizedFrames) -> None:
    """Write ``localized.csv`` and ``summary.json`` into ``out`` (created if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    err_m, err_deg = result.errors()

    def rows() -> Iterator[tuple[object, ...]]:
        for row, ((session, index), answer) in enumerate(
            zip(result.frames, result.answers, strict=True)
        ):
            pose = (math.nan,) * 3 if answer is None else tuple(answer.pose)
            score = math.nan if answer is None else answer.score
            count = 0 if answer is None else len(answer.frames)
            numbers = (*pose, score)
            yield (
                session,
                index,
                *(repr(float(v)) for v in numbers),
                count,
                repr(float(err_m[row])),
                repr(float(err_deg[row])),
                repr(float(result.seconds[row])),
            )

    write_csv(out / "localized.csv", LOCALIZED_COLUMNS, rows())
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n", "utf-8")
