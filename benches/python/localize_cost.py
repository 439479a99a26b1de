"""Measure localisation on a stored map (docs/method.md §10.5): a map of the first
``--sessions - 1`` sessions of a long run on the ``--preset`` floor (KLD, default profile,
each session's first frame at its ground truth), then every frame of the last session
localised on it with global calls (``--track``: from the previous answer). Tape covers the
floor more from session to session, up to ``--final-coverage`` in the last, as in ``gtslam
bench``. Reports the rates (localised, within 2 cm, wrong by more than 10 cm) and a call's
time (its ORB included) against bare ORB (``cv2.ORB.detectAndCompute`` on the gray image)
timed on the same images in the same run, medians over the frames.

    python benches/python/localize_cost.py --frames 1400 --sessions 7
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from time import perf_counter

import cv2
import numpy as np
from gtslam.config import Config
from gtslam.driver import SourceFrame, drive
from gtslam.longrun.measure import scene_frames, train_vocabulary
from gtslam.longrun.scenario import LongRunScenario
from gtslam.se2 import between
from gtslam.slam import Slam
from gtslam.synthetic import Scene


class _SceneSource:
    """One session of a scene as a frame source of the session driver."""

    def __init__(self, scene: Scene, session: int, length: int) -> None:
        self._scene, self.session, self._length = scene, session, length

    def __len__(self) -> int:
        return self._length

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        for position, frame in enumerate(scene_frames(self._scene, self.session)):
            if position >= start:
                yield frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=1400)
    parser.add_argument("--sessions", type=int, default=7)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--final-coverage", type=float, default=0.4, help="tape in the last session (0.4)"
    )
    parser.add_argument("--track", action="store_true")
    args = parser.parse_args()
    scenario = LongRunScenario(
        args.frames, args.sessions, args.preset, args.final_coverage, args.seed
    )
    scene = scenario.scene()
    config = Config.default("kld")
    slam = Slam(config, scene.camera, train_vocabulary(scenario, config))
    lengths = scenario.session_frames()
    sources = [_SceneSource(scene, s, lengths[s]) for s in range(args.sessions - 1)]
    drive(slam, sources, "every", progress=True, label="map")
    orb = config.orb.create()
    rows = []
    previous = None
    for image, truth in scene.frames(args.sessions - 1):
        tick = perf_counter()  # bare ORB as gtslam bench times it: gray conversion included
        orb.detectAndCompute(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None)
        orb_s = perf_counter() - tick
        tick = perf_counter()
        prior = previous.pose if (args.track and previous is not None) else None
        previous = slam.localize(image, prior=prior)
        call_s = perf_counter() - tick
        error = math.nan
        if previous is not None:
            delta = between(np.asarray(truth, dtype=np.float64), previous.pose)
            error = math.hypot(delta[0], delta[1])
        rows.append((orb_s, call_s, error))
    orb_s, call_s, err = (np.array(column) for column in zip(*rows, strict=True))
    known = np.isfinite(err)
    count = len(err)
    print(
        f"map: {sum(lengths[:-1])} frames; queries: {count} frames of session "
        f"{args.sessions - 1}; {'tracked' if args.track else 'global'} calls"
    )
    print(
        f"localised {known.sum()} ({100 * known.mean():.1f} %), within 2 cm "
        f"{(err[known] <= 0.02).sum()} ({100 * (err[known] <= 0.02).sum() / count:.1f} %), "
        f"wrong by > 10 cm {(err[known] > 0.10).sum()}"
    )
    print(
        f"median bare ORB {1e3 * np.median(orb_s):.1f} ms, median call "
        f"{1e3 * np.median(call_s):.1f} ms: {np.median(call_s) / np.median(orb_s):.2f}x ORB "
        f"(ratio of medians; median of ratios {np.median(call_s / orb_s):.2f}x)"
    )


if __name__ == "__main__":
    main()
