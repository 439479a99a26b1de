"""Measure how the pose graph heals (docs/method.md §10.3): a run of DATASET (KLD, default
profile) without a fault, then with a wrong odometry factor (0.5 m / 30°) into each of
``--frames`` and with a false loop for each ``--loops`` pair, all put in past the checks
(:mod:`gtslam.evaluation.faults`). Prints the position RMSE of the snapshots and of the final
graph against the clean run's, and how often the graph healed.

``--variant`` chooses what is measured: ``heal`` (the default profile), ``no-heal``
(``backend.heal = false``: the kernel on loops only) or ``odometry-kernel`` (no healing, and a
Cauchy kernel on every odometry factor as well).

    python benches/python/healing_faults.py DATASET --frames 60,85,125 --loops 75:40,120:10
"""

from __future__ import annotations

import argparse
import math
from contextlib import AbstractContextManager, nullcontext
from dataclasses import replace
from typing import Any
from unittest import mock

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.driver import dataset_sources, drive
from gtslam.evaluation.faults import false_loop, wrong_odometry
from gtslam.graph import PoseGraph
from gtslam.metrics import position_rmse_m
from gtslam.runner import dataset_vocabulary
from gtslam.slam import Slam

WRONG = (0.5, 0.0, math.radians(30))


def _robust_odometry() -> AbstractContextManager[object]:
    """Every odometry factor with a Cauchy kernel (c = 1)."""
    add_between = PoseGraph.add_between

    def robust(
        graph: PoseGraph, a: int, b: int, step: Any, cov: Any, *args: Any, **kwargs: Any
    ) -> None:
        if not kwargs.get("loop", False) and not args:
            args = ("cauchy", 1.0)
        add_between(graph, a, b, step, cov, *args, **kwargs)

    return mock.patch.object(PoseGraph, "add_between", robust)


def _run(dataset: Dataset, config: Config, fault: AbstractContextManager[object]) -> str:
    slam = Slam(config, dataset.camera, dataset_vocabulary(dataset, config, progress=False))
    with fault:
        snapshots = drive(slam, dataset_sources(dataset.sessions), progress=False)
    truth = {s.session: s.poses() for s in dataset.sessions}
    snapshot, final = position_rmse_m(snapshots, truth), position_rmse_m(slam.poses(), truth)
    return f"{1000 * snapshot:9.1f} | {1000 * final:9.1f} | {slam._state.graph.heals}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--frames", default="", help="global frames: wrong odometry into each")
    parser.add_argument("--loops", default="", help="frame:candidate pairs: a false loop each")
    parser.add_argument("--variant", choices=("heal", "no-heal", "odometry-kernel"), default="heal")
    args = parser.parse_args()
    dataset = Dataset.open(args.dataset)
    config = Config.default("kld")
    extra: AbstractContextManager[object] = nullcontext()
    if args.variant != "heal":
        config = replace(config, backend=replace(config.backend, heal=False))
    if args.variant == "odometry-kernel":
        extra = _robust_odometry()
    faults: list[tuple[str, AbstractContextManager[object]]] = [("none", nullcontext())]
    faults += [
        (f"odometry into {f}", wrong_odometry(int(f), WRONG)) for f in args.frames.split(",") if f
    ]
    for pair in (p for p in args.loops.split(",") if p):
        frame, candidate = (int(v) for v in pair.split(":"))
        faults.append((f"false loop {frame}-{candidate}", false_loop(frame, candidate, (0, 0, 0))))
    print(f"{args.dataset}, variant {args.variant}")
    print("| fault | snapshots [mm] | final [mm] | healings |\n|---|---|---|---|")
    for name, fault in faults:
        with extra:
            print(f"| {name} | {_run(dataset, config, fault)} |", flush=True)


if __name__ == "__main__":
    main()
