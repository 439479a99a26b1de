"""ROC of the photometric agreement check and its cost against bare ORB.

Reads the CSV of ``scripts/odometry_diagnostics.py`` (one row per fitted pair, with the NCC of
the thumbnails at the estimated pose and whether the fit is wrong; pairs two frames apart add
the wrong fits that trying a frame against an older one gives) and draws the ROC of telling
true fits (positives) from wrong ones (negatives) by the NCC (``--column``: ``ncc_detail``,
shading removed as the default profile's check judges it, or the plain ``ncc``), with the
distributions beside it, into a PNG. Prints the AUC, the suggested threshold and, with
``--dataset``, the cost of one check against bare ORB on the same full-size image (gray
conversion plus ``detectAndCompute`` with the config's ORB settings), each the median of
``--repeats`` runs in this process.

Usage::

    python scripts/odometry_diagnostics.py DATA --gaps 1,2 --out pairs.csv
    python scripts/photometric_report.py pairs.csv --out docs/photometric_roc.png --dataset DATA
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def roc(
    positive: NDArray[np.float64], negative: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """False and true positive rates of the rule "score >= t" for every distinct threshold t
    (descending), and the thresholds."""
    thresholds = np.unique(np.concatenate([positive, negative]))[::-1]
    tpr = np.array([np.mean(positive >= t) for t in thresholds])
    fpr = np.array([np.mean(negative >= t) for t in thresholds])
    return (
        np.concatenate([[0.0], fpr, [1.0]]),
        np.concatenate([[0.0], tpr, [1.0]]),
        np.concatenate([[np.inf], thresholds, [-np.inf]]),
    )


def auc(positive: NDArray[np.float64], negative: NDArray[np.float64]) -> float:
    """Probability that a positive scores above a negative (ties count half)."""
    greater = (positive[:, None] > negative[None, :]).sum()
    ties = (positive[:, None] == negative[None, :]).sum()
    return float((greater + 0.5 * ties) / (len(positive) * len(negative)))


def suggest_threshold(positive: NDArray[np.float64], negative: NDArray[np.float64]) -> float:
    """Midway between the best wrong and the worst true fit when they separate; otherwise the
    threshold of the largest Youden index (true minus false positive rate)."""
    if positive.min() > negative.max():
        return float((positive.min() + negative.max()) / 2)
    fpr, tpr, thresholds = roc(positive, negative)
    return float(thresholds[int(np.argmax(tpr - fpr))])


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``run`` (after one warm-up call)."""
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def cost(dataset_root: Path, repeats: int) -> str:
    """The check's cost against bare ORB on the dataset's first two frames (lines of text)."""
    import cv2
    from gtslam import Config, Dataset
    from gtslam.photometric import photometric_agreement, thumbnail

    dataset = Dataset.open(dataset_root)
    camera = dataset.camera
    first, second = dataset.sessions[0][0], dataset.sessions[0][1]
    image_a, image_b = first.image(), second.image()
    orb = Config.default().orb.create()

    def bare_orb() -> object:
        return orb.detectAndCompute(cv2.cvtColor(image_b, cv2.COLOR_BGR2GRAY), None)

    thumb_a, thumb_b = thumbnail(image_a), thumbnail(image_b)
    x0, y0, t0 = first.pose
    x1, y1, t1 = second.pose
    c, s = math.cos(t0), math.sin(t0)
    a_from_b = (c * (x1 - x0) + s * (y1 - y0), -s * (x1 - x0) + c * (y1 - y0), t1 - t0)
    orb_s = median_seconds(bare_orb, repeats)
    detail = Config.default().checks.ncc_detail_px
    check_s = median_seconds(
        lambda: photometric_agreement(thumb_a, thumb_b, a_from_b, camera, detail_sigma_px=detail),
        repeats,
    )
    thumb_s = median_seconds(lambda: thumbnail(image_b), repeats)
    gray = np.asarray(cv2.cvtColor(image_b, cv2.COLOR_BGR2GRAY), np.uint8)
    thumb_gray_s = median_seconds(lambda: thumbnail(gray), repeats)
    return "\n".join(
        [
            f"bare ORB (gray + detectAndCompute, {image_b.shape[1]}x{image_b.shape[0]}): "
            f"{orb_s * 1e3:.2f} ms (median of {repeats})",
            f"one photometric check: {check_s * 1e6:.0f} us = {100 * check_s / orb_s:.2f} % of ORB",
            f"thumbnail per frame from BGR: {thumb_s * 1e6:.0f} us = "
            f"{100 * thumb_s / orb_s:.2f} % of ORB; from the gray image ORB already has: "
            f"{thumb_gray_s * 1e6:.0f} us = {100 * thumb_gray_s / orb_s:.2f} %",
            f"thumbnail: {thumb_a.pixels.shape[1]}x{thumb_a.pixels.shape[0]} at factor "
            f"{thumb_a.factor}, {thumb_a.nbytes} bytes",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pairs", type=Path, help="CSV of scripts/odometry_diagnostics.py")
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    parser.add_argument("--gaps", default="1,2", help="frame gaps to include (default: 1,2)")
    parser.add_argument("--dataset", type=Path, help="measure the cost on this dataset")
    parser.add_argument("--repeats", type=int, default=21, help="timing repetitions")
    parser.add_argument(
        "--column", choices=("ncc_detail", "ncc"), default="ncc_detail", help="the score"
    )
    args = parser.parse_args(argv)
    column = args.column
    gaps = {g.strip() for g in args.gaps.split(",")}
    with args.pairs.open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["est_x"] and r["gap"] in gaps]
    judged = [r for r in rows if r[column] not in ("", "nan")]
    ncc = np.array([float(r[column]) for r in judged])
    wrong = np.array([r["wrong"] == "1" for r in judged])
    accepted = np.array([r["accepted"] == "1" and r["gap"] == "1" for r in judged])
    positive, negative = ncc[~wrong], ncc[wrong]
    if len(positive) == 0 or len(negative) == 0:
        print("need both true and wrong fits with a judged NCC", file=sys.stderr)
        return 1
    area = auc(positive, negative)
    threshold = suggest_threshold(positive, negative)
    unjudged = len(rows) - len(judged)
    lines = [
        f"{len(rows)} fits (gaps {','.join(sorted(gaps))}): {len(positive)} true, "
        f"{len(negative)} wrong ({int((wrong & accepted).sum())} of them successive-frame fits "
        f"that today's odometry accepts) with a judged NCC; {unjudged} not judged (overlap < "
        f"minimum)",
        f"AUC {area:.3f}; true NCC {positive.min():.3f}..{positive.max():.3f} "
        f"(median {np.median(positive):.3f}), wrong {negative.min():.3f}..{negative.max():.3f} "
        f"(median {np.median(negative):.3f})",
        f"suggested threshold {threshold:.3f}: keeps {np.mean(positive >= threshold):.1%} of "
        f"the true fits, passes {np.mean(negative >= threshold):.1%} of the wrong ones",
    ]
    for gap in sorted(gaps):
        in_gap = np.array([r["gap"] == gap for r in judged])
        p, n = ncc[in_gap & ~wrong], ncc[in_gap & wrong]
        if len(p) and len(n):
            lines.append(
                f"gap {gap}: {len(p)} true, {len(n)} wrong, AUC {auc(p, n):.3f}; above the best "
                f"wrong NCC ({n.max():.3f}) {np.mean(p > n.max()):.1%} of the true fits remain"
            )
    print("\n".join(lines))
    if args.dataset is not None:
        print(cost(args.dataset, args.repeats))
    plot(positive, negative, ncc[wrong & accepted], area, threshold, args.out, column)
    return 0


def plot(
    positive: NDArray[np.float64],
    negative: NDArray[np.float64],
    accepted_wrong: NDArray[np.float64],
    area: float,
    threshold: float,
    out: Path,
    column: str,
) -> None:
    """The ROC and the NCC distributions, side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fpr, tpr, _ = roc(positive, negative)
    figure, (left, right) = plt.subplots(1, 2, figsize=(9.0, 3.6), dpi=110)
    left.plot(fpr, tpr, drawstyle="steps-post", color="C0")
    left.plot([0, 1], [0, 1], ls=":", color="0.6")
    left.set(
        xlabel="wrong fits passed (false positive rate)",
        ylabel="true fits kept (true positive rate)",
        title=f"ROC of the photometric check, AUC {area:.3f}",
        xlim=(-0.02, 1.02),
        ylim=(-0.02, 1.02),
    )
    bins = np.linspace(-0.4, 1.0, 36)
    right.hist(positive, bins, alpha=0.6, label=f"true fits ({len(positive)})", color="C2")
    right.hist(negative, bins, alpha=0.6, label=f"wrong fits ({len(negative)})", color="C3")
    if len(accepted_wrong):
        right.plot(
            accepted_wrong,
            np.full(len(accepted_wrong), 1.0),
            "kv",
            ms=5,
            label=f"wrong odometry fits the paper's gates accept ({len(accepted_wrong)})",
        )
    right.axvline(threshold, color="k", ls="--", lw=1, label=f"threshold {threshold:.2f}")
    shading = ", shading removed" if column == "ncc_detail" else ""
    right.set(xlabel=f"zero-mean NCC at the fit{shading}", ylabel="fits")
    right.legend(fontsize=7, loc="upper left")
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(main())
