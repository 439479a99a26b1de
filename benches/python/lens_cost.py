"""Cost of removing lens distortion (issue 17) against bare ORB (gray conversion +
``cv2.ORB.detectAndCompute`` with the default profile's settings) on the same images in the same
run: the keypoints undistorted (``ground.undistort = "keypoints"``: the Rust Newton inverse of
every keypoint) and the gray image rectified before ORB (``"image"``: the Rust
``RemapTable``, one core), plus what the photometric check's thumbnail costs in the ideal
geometry beyond a plain one; beside the same rectification by ``cv2.remap`` with its fixed-point
and its float maps (what gtslam used before; OpenCV's thread pool). Work is CPU time of all
threads, wall time beside it; medians of ``--repeats`` passes over the frames.

    python benches/python/lens_cost.py --preset small-distorted --frames 20
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Callable
from time import perf_counter, process_time

import cv2
import numpy as np
from gtslam.config import Config
from gtslam.photometric import IdealThumbnails, thumbnail
from gtslam.rectify import rectified
from gtslam.synthetic import Scene
from gtslam.synthetic.presets import PRESETS


def timed(step: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median CPU and wall seconds of ``step``."""
    cpu, wall = [], []
    for _ in range(repeats):
        start_cpu, start_wall = process_time(), perf_counter()
        step()
        cpu.append(process_time() - start_cpu)
        wall.append(perf_counter() - start_wall)
    return statistics.median(cpu), statistics.median(wall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="small-distorted")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    scene = Scene(PRESETS[args.preset], 0)
    camera = scene.camera
    images = [image for image, _ in scene.frames(0)][: args.frames]
    grays = [np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)) for image in images]
    orb = Config.default("kld").orb.create()
    keypoints = [
        np.asarray(cv2.KeyPoint.convert(orb.detect(gray, None)), np.float64) for gray in grays
    ]
    rectified(grays[0], camera)  # the table is built once per camera, before timing
    ideal = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height))
    observed = camera.distortion.distort(np.column_stack([c.ravel() for c in ideal]), camera.K)
    map_u, map_v = (
        observed[:, k].reshape(camera.height, camera.width).astype(np.float32) for k in (0, 1)
    )
    fixed = cv2.convertMaps(map_u, map_v, cv2.CV_16SC2)

    def bare_orb() -> None:
        for image in images:
            orb.detectAndCompute(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), None)

    def undistort_keypoints() -> None:
        for pixels in keypoints:
            camera.undistort(pixels)

    def rectify_images() -> None:
        for gray in grays:
            rectified(gray, camera)

    ideal_thumbnails = IdealThumbnails(camera)

    def plain_thumbnails() -> None:
        for image in images:
            thumbnail(image)

    def lens_thumbnails() -> None:
        for image in images:
            ideal_thumbnails(image)

    def opencv(maps: tuple[np.ndarray, np.ndarray]) -> Callable[[], None]:
        def rectify() -> None:
            for gray in grays:
                cv2.remap(gray, *maps, cv2.INTER_LINEAR)

        return rectify

    steps = {
        "bare ORB": bare_orb,
        "keypoints": undistort_keypoints,
        "image": rectify_images,
        "thumbnail": plain_thumbnails,
        "thumbnail in ideal geometry": lens_thumbnails,
        "image, cv2.remap fixed-point maps": opencv(fixed),
        "image, cv2.remap float maps": opencv((map_u, map_v)),
    }
    results = {name: timed(step, args.repeats) for name, step in steps.items()}
    orb_cpu, orb_wall = results["bare ORB"]
    count = len(images)
    print(
        f"{args.preset}: {count} frames of {camera.width}x{camera.height}, "
        f"{statistics.median(len(k) for k in keypoints)} keypoints per frame (median), "
        f"{cv2.getNumThreads()} OpenCV threads, medians of {args.repeats} passes"
    )
    print("| step | work per frame [ms] | / bare ORB | wall per frame [ms] | / bare ORB |")
    print("|---|---|---|---|---|")
    thumbnail_cpu = results["thumbnail in ideal geometry"][0] - results["thumbnail"][0]
    results["the thumbnail's lens work (difference)"] = (
        thumbnail_cpu,
        results["thumbnail in ideal geometry"][1] - results["thumbnail"][1],
    )
    for name, (cpu, wall) in results.items():
        print(
            f"| {name} | {1000 * cpu / count:.3f} | {cpu / orb_cpu:.3f} | "
            f"{1000 * wall / count:.3f} | {wall / orb_wall:.3f} |"
        )


if __name__ == "__main__":
    main()
