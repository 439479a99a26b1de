"""Where to remove lens distortion, measured on its own (docs/method.md §11): consecutive frames
of a dataset's first two sessions registered alone (ORB, ratio test, the default profile's
robust fit, no checks, no graph) and compared with the ground-truth steps. Variants:
``keypoints`` (ORB on the raw image, keypoints undistorted), ``inner`` (the same, keeping only
the keypoints inside the rectified image's view), ``image`` (the gray image rectified
bilinearly before ORB, the default) and ``nearest`` (rectified with nearest-neighbour
sampling). Run it on a ``--rectified`` twin for the reference (every variant is then the same).

    gtslam synth /tmp/lens --preset small-distorted --seed 1
    python benches/python/lens_steps.py /tmp/lens
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

import cv2
import numpy as np
from gtslam.config import Config
from gtslam.dataset import Dataset, Frame
from gtslam.features import Features, extract_features
from gtslam.matching import match_features
from gtslam.rectify import rectified
from gtslam.registration import robust_fit
from gtslam.se2 import between

VARIANTS = ("keypoints", "inner", "image", "nearest")


def features_of(frame: Frame, dataset: Dataset, variant: str, config: Config) -> Features:
    """The frame's floor features as ``variant`` finds them."""
    camera = dataset.camera
    if variant in ("keypoints", "inner") or camera.distortion is None:
        found = extract_features(frame.image(), camera, config.orb, undistort="keypoints")
        if variant == "keypoints" or camera.distortion is None:
            return found
        ideal = camera.undistort(found.keypoints_px)
        keep = ((ideal >= 0) & (ideal < (camera.width, camera.height))).all(axis=1)
        return Features(found.points_m[keep], found.descriptors[keep], found.keypoints_px[keep])
    gray = cv2.cvtColor(frame.image(), cv2.COLOR_BGR2GRAY)
    if variant == "image":
        ideal_gray = rectified(gray, camera)  # what gtslam does
    else:  # the same map, sampled at the nearest pixel
        u, v = np.meshgrid(
            np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float)
        )
        observed = camera.distortion.distort(np.column_stack([u.ravel(), v.ravel()]), camera.K)
        map_u = observed[:, 0].reshape(u.shape).astype(np.float32)
        map_v = observed[:, 1].reshape(u.shape).astype(np.float32)
        ideal_gray = np.asarray(cv2.remap(gray, map_u, map_v, cv2.INTER_NEAREST), np.uint8)
    return extract_features(ideal_gray, replace(camera, distortion=None), config.orb)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset")
    args = parser.parse_args()
    dataset = Dataset.open(args.dataset)
    config = Config.default("kld")
    for variant in VARIANTS:
        errors = []
        for session in dataset.sessions[:2]:
            previous: tuple[Features, Frame] | None = None
            for frame in session:
                current = features_of(frame, dataset, variant, config)
                if previous is not None:
                    matches = match_features(current, previous[0], config.matcher.ratio)
                    if len(matches) >= 6:
                        fit = robust_fit(*matches.points(current, previous[0]), config.estimator)
                        true = between(np.array(frame.pose), np.array(previous[1].pose))
                        errors.append(float(np.hypot(*(np.array(fit.pose[:2]) - true[:2]))))
                previous = (current, frame)
        print(
            f"{variant:9s}: {len(errors)} steps, median step error "
            f"{1000 * statistics.median(errors):.3f} mm"
        )


if __name__ == "__main__":
    main()
