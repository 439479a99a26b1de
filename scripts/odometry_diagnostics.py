"""Per-pair odometry diagnostics: how separable wrong fits are from right ones.

For every pair of frames ``gap`` apart in each session (``--gaps 1`` = successive frames, what
odometry fits), this runs the profile's matching and estimation exactly as the session loop
does (ORB on the floor, Hamming 2-NN ratio test, ``estimate_transform`` with the profile's
estimator settings, a fit is accepted when it exists and its covariance is positive definite)
and writes one CSV row per pair:

``session, frame, gap``; the true pose of the frame in the earlier one (``true_x, true_y``
[m], ``true_theta_deg``) and the estimate (``est_*``, empty without a fit); ``error_m``,
``error_deg``; ``accepted`` (1 when the session loop would add the fit as an odometry factor);
``wrong`` (1 when the fit is more than 1 cm or 1 deg off: ``WRONG_M``, ``WRONG_DEG``);
``matches``, ``inliers``, ``inlier_fraction``; ``runner_up_inliers`` (the support of the best
distinct RANSAC hypothesis); ``true_support`` (matches within the RANSAC threshold of the
true pose: what a careful method could register by); ``sigma_max_mm`` (root of the largest
eigenvalue of the position block of the covariance); ``overlap`` (ground-truth footprint
overlap fraction); ``ncc`` and ``ncc_overlap`` (photometric agreement of the thumbnails at
the estimated pose, :mod:`gtslam.photometric`) and ``ncc_detail`` (the same with the shading
removed, as the default profile's check judges it: ``checks.ncc_detail_px``).

Usage::

    python scripts/odometry_diagnostics.py DATASET --out pairs.csv [--profile default]
        [--gaps 1] [--sessions 0,1]
    python scripts/odometry_diagnostics.py --preset tiny-aliased --seed 0 --out pairs.csv

With ``--preset`` the frames are rendered in memory (nothing is written but the CSV). A
summary of how well each quantity separates wrong from right accepted fits is printed.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from gtslam import Camera, Config, Dataset, EstimationError
from gtslam.features import Features, extract_features
from gtslam.geometry import overlap_area
from gtslam.matching import match_features
from gtslam.photometric import Thumbnail, photometric_agreement, thumbnail
from gtslam.registration import robust_fit
from gtslam.se2 import between, transform_points
from numpy.typing import NDArray

#: A fit is wrong when it is farther than this from the true step (the issue's definition).
WRONG_M, WRONG_DEG = 0.01, 1.0

COLUMNS = (
    "session",
    "frame",
    "gap",
    "true_x",
    "true_y",
    "true_theta_deg",
    "est_x",
    "est_y",
    "est_theta_deg",
    "error_m",
    "error_deg",
    "accepted",
    "wrong",
    "matches",
    "inliers",
    "inlier_fraction",
    "runner_up_inliers",
    "true_support",
    "sigma_max_mm",
    "overlap",
    "ncc",
    "ncc_overlap",
    "ncc_detail",
)

Pose = tuple[float, float, float]
Frames = Iterator[tuple[int, Iterator[tuple[NDArray[np.uint8], Pose]]]]


def footprint_overlap(camera: Camera, a_from_b: NDArray[np.float64]) -> float:
    """Fraction of the footprint that frame b's footprint covers of frame a's."""
    polygon = camera.footprint()
    area = overlap_area(polygon, polygon)
    return overlap_area(polygon, transform_points(a_from_b, polygon)) / area


def pair_row(
    config: Config,
    camera: Camera,
    first: tuple[Features, Thumbnail, Pose],
    second: tuple[Features, Thumbnail, Pose],
) -> dict[str, float | int | str]:
    """The CSV row (without session, frame, gap) of one pair: ``first`` is the query
    (earlier) frame, as in odometry."""
    (query, thumb_a, pose_a), (train, thumb_b, pose_b) = first, second
    truth = between(pose_a, pose_b)
    row: dict[str, float | int | str] = {name: "" for name in COLUMNS}
    row.update(
        true_x=truth[0],
        true_y=truth[1],
        true_theta_deg=math.degrees(truth[2]),
        overlap=footprint_overlap(camera, truth),
        accepted=0,
        wrong=0,
    )
    matches = match_features(query, train, config.matcher.ratio, config.matcher.method)
    row["matches"] = len(matches)
    threshold = config.estimator.ransac_threshold_m
    if len(matches) >= 1:
        points_a, points_b = matches.points(query, train)
        residual = np.linalg.norm(points_a - transform_points(truth, points_b), axis=1)
        row["true_support"] = int(np.sum(residual < threshold))
    if len(matches) < config.loop.min_matches:
        return row
    try:
        estimate = robust_fit(points_a, points_b, config.estimator)
    except EstimationError:
        return row
    cov = np.asarray(estimate.cov, np.float64)
    accepted = bool(np.all(np.isfinite(cov)) and np.all(np.linalg.eigvalsh(cov) > 0))
    pose = estimate.pose
    error = between(truth, pose)
    error_m, error_deg = math.hypot(error[0], error[1]), abs(math.degrees(error[2]))
    agreement = photometric_agreement(thumb_a, thumb_b, pose, camera)
    detail = photometric_agreement(
        thumb_a, thumb_b, pose, camera, detail_sigma_px=config.checks.ncc_detail_px
    )
    row.update(
        est_x=pose[0],
        est_y=pose[1],
        est_theta_deg=math.degrees(pose[2]),
        error_m=error_m,
        error_deg=error_deg,
        accepted=int(accepted),
        wrong=int(error_m > WRONG_M or error_deg > WRONG_DEG),
        inliers=estimate.inliers,
        inlier_fraction=estimate.inliers / len(matches),
        runner_up_inliers=getattr(estimate, "runner_up_inliers", ""),
        sigma_max_mm=1e3 * math.sqrt(max(float(np.linalg.eigvalsh(cov[:2, :2]).max()), 0.0)),
        ncc=agreement.ncc,
        ncc_overlap=agreement.overlap_fraction,
        ncc_detail=detail.ncc,
    )
    return row


def dataset_frames(root: Path, sessions: Sequence[int] | None) -> tuple[Camera, Frames]:
    """The camera and each session's ``(image, pose)`` stream of a dataset on disk."""
    dataset = Dataset.open(root)

    def frames() -> Frames:
        for session in dataset.sessions:
            if sessions is None or session.session in sessions:
                yield session.session, ((f.image(), f.pose) for f in session)

    return dataset.camera, frames()


def preset_frames(name: str, seed: int, sessions: Sequence[int] | None) -> tuple[Camera, Frames]:
    """The camera and each session's ``(image, pose)`` stream of a preset, rendered."""
    from gtslam.synthetic import PRESETS, Scene

    scene = Scene(PRESETS[name], seed)

    def frames() -> Frames:
        for k in range(len(scene.preset.frames)):
            if sessions is None or k in sessions:
                yield k, scene.frames(k)
            else:
                scene.floor(k)  # later sessions need this one's floor changes painted

    return scene.camera, frames()


def diagnose(
    config: Config, camera: Camera, frames: Frames, gaps: Sequence[int]
) -> Iterator[dict[str, float | int | str]]:
    """One row per pair of frames ``gap`` apart, session by session."""
    for session, stream in frames:
        seen: list[tuple[Features, Thumbnail, Pose]] = []
        for index, (image, pose) in enumerate(stream):
            features = extract_features(image, camera, config.orb, config.ground.projection)
            seen.append((features, thumbnail(image), pose))
            for gap in gaps:
                if index - gap >= 0:
                    row = pair_row(config, camera, seen[index - gap], seen[index])
                    row.update(session=session, frame=index, gap=gap)
                    yield row


#: The quantities :func:`separability` judges, each with the direction that means "right".
QUANTITIES = (
    ("inliers", 1),
    ("inlier_fraction", 1),
    ("runner_up_inliers", -1),
    ("runner_up_ratio", -1),
    ("margin", 1),
    ("ncc", 1),
    ("ncc_detail", 1),
    ("sigma_max_mm", -1),
    ("overlap", 1),
)


def quantity(row: dict[str, float | int | str], name: str) -> float:
    """One fit's value of a :data:`QUANTITIES` entry (NaN when missing)."""
    if name == "runner_up_ratio":
        return float(row["runner_up_inliers"]) / max(float(row["inliers"]), 1.0)
    if name == "margin":
        return float(row["inliers"]) - float(row["runner_up_inliers"])
    value = row[name]
    return float(value) if value != "" else math.nan


def separability(rows: Sequence[dict[str, float | int | str]]) -> str:
    """How well each quantity tells right from wrong accepted fits (lines of text): the AUC,
    the ranges, and the share of right fits kept by the strictest threshold that rejects
    every wrong fit."""
    fits = [r for r in rows if r["accepted"] == 1]
    wrong = np.array([r["wrong"] == 1 for r in fits])
    lines = [
        f"{len(fits)} accepted fits of {len(rows)} pairs; {int(wrong.sum())} wrong "
        f"(> {WRONG_M * 100:.0f} cm or > {WRONG_DEG:.0f} deg)"
    ]
    if wrong.all() or not wrong.any():
        return "\n".join(lines)
    for name, sign in QUANTITIES:
        values = np.array([quantity(r, name) for r in fits])
        ok = np.isfinite(values)
        right_v, wrong_v = values[ok & ~wrong], values[ok & wrong]
        if len(right_v) == 0 or len(wrong_v) == 0:
            continue
        auc = roc_auc(sign * right_v, sign * wrong_v)
        # Keep a fit when sign * value > the best wrong fit's: the share of right fits kept.
        kept = float(np.mean(sign * right_v > (sign * wrong_v).max()))
        lines.append(
            f"{name:>17}: AUC {auc:.3f}; right {right_v.min():.3g}..{right_v.max():.3g} "
            f"(median {np.median(right_v):.3g}), wrong {wrong_v.min():.3g}..{wrong_v.max():.3g} "
            f"(median {np.median(wrong_v):.3g}); rejecting every wrong fit keeps {kept:.0%} of "
            f"the right ones"
        )
    return "\n".join(lines)


def roc_auc(positive: NDArray[np.float64], negative: NDArray[np.float64]) -> float:
    """Probability that a random positive scores above a random negative (ties count half)."""
    if len(positive) == 0 or len(negative) == 0:
        return math.nan
    greater = (positive[:, None] > negative[None, :]).sum()
    ties = (positive[:, None] == negative[None, :]).sum()
    return float((greater + 0.5 * ties) / (len(positive) * len(negative)))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", nargs="?", type=Path, help="dataset directory")
    parser.add_argument("--preset", help="render this synthetic preset instead (in memory)")
    parser.add_argument("--seed", type=int, default=0, help="the preset's seed (default: 0)")
    parser.add_argument("--profile", choices=("default", "paper"), default="default")
    parser.add_argument("--method", default="kld", help="method of the config (default: kld)")
    parser.add_argument("--gaps", default="1", help="frame gaps to pair, e.g. 1,2 (default: 1)")
    parser.add_argument("--sessions", help="sessions to diagnose, e.g. 0,2 (default: all)")
    parser.add_argument("--out", type=Path, required=True, help="CSV file to write")
    args = parser.parse_args(argv)
    if (args.dataset is None) == (args.preset is None):
        parser.error("give a dataset directory or --preset, not both")
    sessions = None if args.sessions is None else [int(s) for s in args.sessions.split(",")]
    gaps = [int(g) for g in args.gaps.split(",")]
    config = Config.for_profile(args.profile, args.method)
    camera, frames = (
        preset_frames(args.preset, args.seed, sessions)
        if args.preset is not None
        else dataset_frames(args.dataset, sessions)
    )
    rows = []
    with args.out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, COLUMNS)
        writer.writeheader()
        for row in diagnose(config, camera, frames, gaps):
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})
            rows.append(row)
    print(separability(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
