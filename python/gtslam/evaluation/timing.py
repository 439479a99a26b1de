"""The timing profile (docs/method.md §7.5): average per-observation processing time against the
number of frames in the map.

As the paper times it, ``repeats`` independent :class:`gtslam.Slam` instances are fed each frame
in turn (the image decoded beforehand, session changes untimed) and the elapsed time divided by
``repeats`` is the time per observation at map size k = 1, 2, ... (the global running count).
Always run serially: parallel work would inflate the times.
"""

from __future__ import annotations

from time import perf_counter

import numpy as np
from numpy.typing import NDArray

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.driver import dataset_sources, first_frame_priors
from gtslam.place import Vocabulary
from gtslam.slam import Slam

__all__ = ["TIMING_COLUMNS", "time_per_frame"]

#: Columns of ``timing.csv``: result name, back end, frames in the map, mean seconds per frame
#: and the number of instances averaged.
TIMING_COLUMNS = ("name", "backend", "frames_in_map", "mean_s", "repeats")


def time_per_frame(
    dataset: Dataset,
    config: Config,
    vocabulary: Vocabulary | None,
    repeats: int = 1,
    progress: bool = True,
    desc: str = "timing",
) -> NDArray[np.float64]:
    """Seconds per observation for each frame of ``dataset`` in feeding order, averaged over
    ``repeats`` instances, fed as the paper's driver does (ground-truth prior on each
    session's first frame)."""
    from tqdm import tqdm

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    instances = [Slam(config, dataset.camera, vocabulary) for _ in range(repeats)]
    seconds: list[float] = []
    with tqdm(total=dataset.frame_count, desc=desc, unit="frame", disable=not progress) as bar:
        for source in dataset_sources(dataset.sessions):
            for slam in instances:
                slam.new_session(source.session)
            for position, frame in enumerate(source.frames()):
                image = frame.load()
                prior = first_frame_priors(position, frame)
                start = perf_counter()
                for slam in instances:
                    slam.insert_frame(image, prior)
                seconds.append((perf_counter() - start) / repeats)
                bar.update()
    return np.array(seconds)
