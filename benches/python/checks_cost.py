"""What the fit checks of docs/method.md §10 cost: a frame's work with and without them, and
one photometric check, each over bare ORB measured in the same run.

    python benches/python/checks_cost.py DATASET [--method kld] [--repeats 3] [--out FILE.md]

The dataset's sessions are fed to two :class:`gtslam.Slam` of the default profile, one with
``checks.enabled = false`` (every fit used, the odometry fallback), in lockstep: each frame goes
to both, in alternating order, so that machine drift hits both alike; a frame's work is its
``times.total_s``. Bare ORB is
``extract_features`` on the same images, timed in the same repetition. The photometric check
is :func:`gtslam.photometric.photometric_agreement` (shading removed, as the check does) on
successive frames at their true relative pose. Medians over every frame and repetition.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace
from pathlib import Path
from time import perf_counter

import numpy as np
from gtslam import Config, Dataset, Slam
from gtslam.features import extract_features
from gtslam.photometric import photometric_agreement, thumbnail
from gtslam.place import Vocabulary
from gtslam.runner import dataset_vocabulary
from gtslam.se2 import between


def frame_work(
    configs: tuple[Config, Config],
    dataset: Dataset,
    images: list[list[np.ndarray]],
    vocabulary: Vocabulary | None,
) -> tuple[list[float], list[float]]:
    """Each frame's ``total_s`` under both ``configs``, the maps built in lockstep."""
    maps = [Slam(config, dataset.camera, vocabulary) for config in configs]
    turn = 0
    for session, session_images in zip(dataset.sessions, images, strict=True):
        for slam in maps:
            slam.new_session(session.session)
        for frame, image in zip(session, session_images, strict=True):
            prior = frame.pose if frame.index == 0 else None
            for k in (turn, 1 - turn):
                maps[k].insert_frame(image, prior)
            turn = 1 - turn
    first, second = ([r.times.total_s for r in slam.frames()] for slam in maps)
    return first, second


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--method", default="kld")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args()

    dataset = Dataset.open(args.dataset)
    images = [[frame.image() for frame in session] for session in dataset.sessions]
    checked = Config.default(args.method)
    unchecked = replace(checked, checks=replace(checked.checks, enabled=False))
    thumbs = [[thumbnail(image) for image in session] for session in images]
    vocabulary = dataset_vocabulary(dataset, checked, None, progress=False)
    work: dict[str, list[float]] = {"checked": [], "unchecked": []}
    orb: list[float] = []
    check: list[float] = []
    for _ in range(args.repeats):
        checked_s, unchecked_s = frame_work((checked, unchecked), dataset, images, vocabulary)
        work["checked"] += checked_s
        work["unchecked"] += unchecked_s
        for session_images in images:
            for image in session_images:
                tick = perf_counter()
                extract_features(image, dataset.camera, checked.orb, checked.ground.projection)
                orb.append(perf_counter() - tick)
        for session, session_thumbs in zip(dataset.sessions, thumbs, strict=True):
            poses = session.poses()
            for k in range(1, len(session_thumbs)):
                a_from_b = between(poses[k - 1], poses[k])
                tick = perf_counter()
                photometric_agreement(
                    session_thumbs[k - 1],
                    session_thumbs[k],
                    a_from_b,
                    dataset.camera,
                    detail_sigma_px=checked.checks.ncc_detail_px,
                )
                check.append(perf_counter() - tick)
    bare = statistics.median(orb)
    on, off = statistics.median(work["checked"]), statistics.median(work["unchecked"])
    one = statistics.median(check)
    table = "\n".join(
        [
            f"Medians over {args.repeats} repetitions of {len(orb) // args.repeats} frames "
            f"({args.dataset.name}, {args.method}, default profile):",
            "",
            "| measure | ms | over bare ORB |",
            "|---|---|---|",
            f"| bare ORB (`extract_features`) | {1e3 * bare:.2f} | 1.00 |",
            f"| a frame's work, checks off | {1e3 * off:.2f} | {off / bare:.2f} |",
            f"| a frame's work, checks on | {1e3 * on:.2f} | {on / bare:.2f} |",
            f"| one photometric check | {1e3 * one:.3f} | {one / bare:.3f} |",
            "",
            f"The checks add {100 * (on / off - 1):+.1f} % to a frame's work.",
        ]
    )
    print(table)
    if args.out is not None:
        args.out.write_text(table + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
