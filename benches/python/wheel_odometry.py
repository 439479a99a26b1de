"""Wheel odometry on the floor that repeats (issue 19): for each seed, ``--preset`` (default
``small-aliased``) rendered with wheel odometry (``gtslam synth --wheel-odometry``: per-step
noise, a 1-2 % scale error, slips of 2-5 cm in 2 % of the steps), run with KLD (default
profile, each session's first frame at its ground truth) with and without the wheels, and
once more with a 5 cm slip put into one step of the last session's wheel odometry (the middle
step). Reports the frames that start a fragment after their session's first, the visual steps
accepted and wrong (more than 1 cm or 1° off), the frames joined by the wheels alone, the
position RMSE of the evaluation (per-session snapshots) and the slipped run's RMSE against the
run without the slip.

    python benches/python/wheel_odometry.py --seeds 0 1 2 3 --out /tmp/wheels
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import replace
from pathlib import Path

import numpy as np
from gtslam.config import Config
from gtslam.dataset import Dataset, Session
from gtslam.driver import DatasetSource, SessionSource, dataset_sources
from gtslam.runner import dataset_vocabulary, run_sources
from gtslam.se2 import between, compose
from gtslam.synthetic import generate_dataset
from run_scores import scored_run

#: The slip put into one step [m], along the step.
SLIP_M = 0.05


def slipped(session: Session, at: int, slip_m: float) -> Session:
    """``session`` with a slip of ``slip_m`` along the wheel step into its frame ``at``: every
    later odometry pose moves with it, as integrated odometry does."""
    before, after = (np.asarray(session[k].odometry) for k in (at - 1, at))
    step = between(before, after)
    step[:2] += slip_m * step[:2] / max(math.hypot(step[0], step[1]), 1e-9)
    slipped_at = compose(before, step)
    frames = []
    for frame in session:
        if frame.index >= at and frame.odometry is not None:
            x, y, theta = (float(v) for v in compose(slipped_at, between(after, frame.odometry)))
            frame = replace(frame, odometry=(x, y, theta))
        frames.append(frame)
    return replace(session, frames=tuple(frames))


def score(
    dataset: Dataset, sources: list[SessionSource], config: Config, out: Path
) -> dict[str, float]:
    """Run ``config`` over ``sources`` into ``out`` and score it."""
    vocabulary = dataset_vocabulary(dataset, config, progress=False)
    result = run_sources(sources, dataset.camera, config, vocabulary, progress=False)
    scores = scored_run(result, dataset, out)
    steps = scores["steps"]
    statuses = [record.odometry for record in result.frames]
    return {
        "rmse_mm": scores["rmse_mm"],
        "located": scores["located"],
        "fragments": statuses.count("fragment"),
        "wheel": steps["wheel"],
        "accepted": steps["accepted"],
        "wrong": steps["wrong"],
        "slips": sum(record.reason == "slip" for record in result.frames),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--preset", default="small-aliased")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    config = Config.default("kld")
    table: dict[str, list[dict[str, float]]] = {"wheels": [], "vision": [], "slip": []}
    for seed in args.seeds:
        root = args.out / f"seed{seed}"
        dataset = generate_dataset(
            root / "set", args.preset, seed, overwrite=True, progress=False, wheel_odometry=True
        )
        sources: list[SessionSource] = list(dataset_sources(dataset.sessions))
        last = dataset.sessions[-1]
        with_slip = [*sources[:-1], DatasetSource(slipped(last, len(last) // 2, SLIP_M))]
        rows = {
            "wheels": score(dataset, sources, config, root / "wheels"),
            "vision": score(dataset, sources, config.without_wheel_odometry(), root / "vision"),
            "slip": score(dataset, with_slip, config, root / "slip"),
        }
        for name, row in rows.items():
            table[name].append(row)
            print(f"seed {seed} {name}: {row}", flush=True)
        ratio = rows["slip"]["rmse_mm"] / rows["wheels"]["rmse_mm"]
        print(f"seed {seed}: RMSE with the 5 cm slip / without: {ratio:.3f}", flush=True)
    for name, results in table.items():
        print(
            f"{name}: median RMSE {statistics.median(r['rmse_mm'] for r in results):.2f} mm (max "
            f"{max(r['rmse_mm'] for r in results):.2f}), located "
            f"{statistics.median(r['located'] for r in results):.1f} %, fragments after the first "
            f"{sum(r['fragments'] for r in results)}, wrong visual steps "
            f"{sum(r['wrong'] for r in results)} of {sum(r['accepted'] for r in results)}, joined "
            f"by the wheels {sum(r['wheel'] for r in results)}, slips caught "
            f"{sum(r['slips'] for r in results)}"
        )
    ratios = [
        s["rmse_mm"] / w["rmse_mm"] for s, w in zip(table["slip"], table["wheels"], strict=True)
    ]
    print(f"slip / slip-free RMSE: median {statistics.median(ratios):.3f}, max {max(ratios):.3f}")


if __name__ == "__main__":
    main()
