"""KLD accuracy through a distorted lens (issue 17): for each seed, ``small-distorted`` (or
``--preset``) run with the lens known and images rectified before ORB (the default), with the
keypoints undistorted instead (``ground.undistort = "keypoints"``), with the lens ignored
(``camera_distortion.txt`` removed), and the same set rendered through the rectified pinhole
camera with the same ``K`` (``gtslam synth --rectified``); ``image-opencv`` rectifies with
``cv2.remap``'s fixed-point maps instead of the Rust ``RemapTable`` (``gtslam.rectify``'s
fallback without AVX2, and what gtslam did before), to show the table loses nothing;
``--variants`` picks some. Reports the evaluation's position RMSE (per-session snapshots, as the
README's tables), the share of frames located, the share of true odometry steps accepted and
the median position error of the accepted steps (a measure with far less spread than the RMSE,
which one session's drift dominates), per seed and as medians; the ratio of each variant's
RMSE and step error to the rectified set's.

    python benches/python/lens_accuracy.py --seeds 0 1 2 3 --out /tmp/lens
"""

from __future__ import annotations

import argparse
import csv
import math
import shutil
import statistics
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from gtslam import rectify
from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.evaluation.rundata import ground_truth
from gtslam.layout import CAMERA_DISTORTION_FILE
from gtslam.runner import dataset_vocabulary, run_dataset
from gtslam.se2 import between
from gtslam.synthetic import generate_dataset
from numpy.typing import NDArray
from run_scores import scored_run

VARIANTS = ("image", "image-opencv", "keypoints", "ignored", "rectified")


@contextmanager
def opencv_rectification() -> Iterator[None]:
    """``gtslam.rectify``'s fallback meanwhile (``cv2.remap`` with fixed-point maps, what runs
    on a CPU without AVX2, and what gtslam used before the Rust table)."""
    original = rectify.RemapTable
    setattr(rectify, "RemapTable", SimpleNamespace(accelerated=lambda: False))  # noqa: B010
    rectify._tables.cache_clear()
    try:
        yield
    finally:
        setattr(rectify, "RemapTable", original)  # noqa: B010
        rectify._tables.cache_clear()


def run_variant(dataset: Dataset, config: Config, out: Path) -> dict[str, float]:
    """Run KLD over ``dataset`` into ``out`` and score it."""
    vocabulary = dataset_vocabulary(dataset, config, progress=False)
    result = run_dataset(dataset, config, vocabulary, progress=False)
    scores = scored_run(result, dataset, out)
    return {
        "rmse_mm": scores["rmse_mm"],
        "located": scores["located"],
        "steps_ok": 100 * scores["steps"]["true_accepted_fraction"],
        "step_mm": 1000 * median_step_error_m(out / "frames.csv", ground_truth(dataset)),
    }


def median_step_error_m(frames_csv: Path, truth: dict[int, NDArray[np.float64]]) -> float:
    """Median position error [m] of the accepted odometry steps of a run's ``frames.csv``."""
    errors = []
    with frames_csv.open(newline="") as file:
        for row in csv.DictReader(file):
            if row["odometry"] != "ok":
                continue
            session = truth[int(row["session"])]
            true = between(session[int(row["step_from"])], session[int(row["frame"])])
            step = (float(row["step_x"]), float(row["step_y"]))
            errors.append(math.hypot(step[0] - true[0], step[1] - true[1]))
    return statistics.median(errors) if errors else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--preset", default="small-distorted")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    args = parser.parse_args()
    if "rectified" not in args.variants:
        parser.error("--variants must include rectified (the ratios' reference)")
    base = Config.default("kld")
    keypoints = Config.from_dict({"ground": {"undistort": "keypoints"}}, base)
    table: dict[str, list[dict[str, float]]] = {v: [] for v in args.variants}
    for seed in args.seeds:
        root = args.out / f"seed{seed}"
        lens = generate_dataset(root / "lens", args.preset, seed, overwrite=True, progress=False)
        rectified = generate_dataset(
            root / "rectified", args.preset, seed, overwrite=True, progress=False, rectified=True
        )
        ignored_root = root / "ignored"
        if ignored_root.exists():
            shutil.rmtree(ignored_root)
        shutil.copytree(lens.root, ignored_root)
        (ignored_root / CAMERA_DISTORTION_FILE).unlink()
        runs = {
            "image": (lens, base),
            "image-opencv": (lens, base),
            "keypoints": (lens, keypoints),
            "ignored": (Dataset.open(ignored_root), base),
            "rectified": (rectified, base),
        }
        for variant in args.variants:
            dataset, config = runs[variant]
            swap = opencv_rectification() if variant == "image-opencv" else nullcontext()
            with swap:
                scores = run_variant(dataset, config, root / f"run_{variant}")
            table[variant].append(scores)
            print(
                f"seed {seed} {variant:12s} RMSE {scores['rmse_mm']:6.2f} mm, located "
                f"{scores['located']:5.1f} %, true steps accepted {scores['steps_ok']:5.1f} %, "
                f"median step error {scores['step_mm']:.3f} mm",
                flush=True,
            )

    def median(variant: str, key: str) -> float:
        return statistics.median(s[key] for s in table[variant])

    print(f"\nmedians over seeds {args.seeds} ({args.preset}):")
    print(
        "| variant | RMSE [mm] | / rectified | located [%] | true steps accepted [%] "
        "| step error [mm] | / rectified |"
    )
    print("|---|---|---|---|---|---|---|")
    for variant in args.variants:
        rmse, step = median(variant, "rmse_mm"), median(variant, "step_mm")
        print(
            f"| {variant} | {rmse:.2f} | {rmse / median('rectified', 'rmse_mm'):.2f} "
            f"| {median(variant, 'located'):.1f} | {median(variant, 'steps_ok'):.1f} "
            f"| {step:.3f} | {step / median('rectified', 'step_mm'):.2f} |"
        )


if __name__ == "__main__":
    main()
