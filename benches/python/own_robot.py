"""A robot's own recordings without ground truth (issue 18): synthetic sets handed over as a
robot would, and scored against the truth the inputs do not carry.

1. **Multi-session, no ground truth**: each seed's ``--preset`` (default ``small``) written as
   one FFV1 video per session (``--as video``) or one ROS 2 bag per session with its
   ``CameraInfo`` and ``/tf_static`` (``--as bag``), run with KLD (default profile) as
   ``gtslam run s0.mkv s1.mkv ... --camera DATASET`` does: the first frame is the origin, later
   sessions are placed by place recognition. Scored: the share of frames located and the
   position RMSE of the final map against the truth expressed in the first frame's
   coordinates (no alignment).
2. **Single pass, odometry only**: session 0 of ``--floor-preset`` (default ``small-video``:
   300 frames over the aliased floor's printed tiles and quilted stone, which repeat, at a
   video's rate) as one video, ``--method odometry``: the share of frames located, and the
   path length of the floor point at the image centre against an independent estimate, phase
   correlation of successive frames (``cv2.phaseCorrelate`` on the gray images at a quarter
   size, Hanning window, the turn between them searched over ±12° in 0.5° steps, scaled by the
   ground pixel size at the image centre), and against the truth.

    python benches/python/own_robot.py --seeds 0 1 2 3 --out /tmp/own
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
from pathlib import Path

import cv2
import numpy as np
from gtslam.camera import Camera
from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.inputs import InputOptions, input_camera, open_inputs
from gtslam.inputs.recordings import even_camera, frame_times, write_image_bag, write_video
from gtslam.runner import run_sources, source_vocabulary
from gtslam.se2 import between
from gtslam.synthetic import generate_dataset
from numpy.typing import NDArray

#: Phase correlation's image scale-down and the turns it tries between frames [deg].
PHASE_SCALE = 4
PHASE_ANGLES_DEG = np.arange(-12.0, 12.01, 0.5)


def record(dataset: Dataset, kind: str, out: Path) -> list[Path]:
    """Each session of ``dataset`` as a video or a ROS 2 bag in ``out``."""
    paths = []
    for session in dataset.sessions:
        times = frame_times(len(session), session.session * 10**12)
        if kind == "video":  # 1266x711 images lose their last row: FFV1 stores even sizes
            path = out / f"s{session.session}.mkv"
            write_video(session, path, crop=True)
        else:
            path = out / f"s{session.session}_bag"
            write_image_bag(session, path, "ros2", times, dataset.camera)
        paths.append(path)
    return paths


def run_inputs(
    paths: list[Path], dataset: Dataset, config: Config, video: bool
) -> dict[int, NDArray[np.float64]]:
    """The final poses of a run over ``paths``: videos (the dataset's camera, cropped to even
    size) or bags (the camera they carry)."""
    inputs = open_inputs(paths, InputOptions())
    if video:
        camera = even_camera(dataset.camera)
        assert inputs[0].image_size == (camera.width, camera.height)
    else:
        camera = input_camera(inputs, None, None)
    vocabulary = source_vocabulary(inputs[0], camera, config, progress=False)
    return run_sources(inputs, camera, config, vocabulary, progress=False).final


def score(final: dict[int, NDArray[np.float64]], dataset: Dataset) -> dict[str, float]:
    """Located share [%] and position RMSE [mm] against the truth in the first frame's
    coordinates."""
    origin = dataset.sessions[0].poses()[0]
    errors, located, total = [], 0, 0
    for session in dataset.sessions:
        truth = session.poses()
        for estimate, true in zip(final[session.session], truth, strict=True):
            total += 1
            if not np.isfinite(estimate).all():
                continue
            located += 1
            relative = between(origin, true)
            errors.append((estimate[0] - relative[0]) ** 2 + (estimate[1] - relative[1]) ** 2)
    rmse = math.sqrt(sum(errors) / len(errors)) if errors else math.nan
    return {"located": 100 * located / total, "rmse_mm": 1000 * rmse}


def phase_path_length(dataset: Dataset, session: int = 0) -> float:
    """Path length [m] of the floor point at the image centre by phase correlation of
    successive gray images (a quarter of their size, Hanning window), the turn between them
    found by trying every angle in :data:`PHASE_ANGLES_DEG` about the principal point and
    keeping the one whose correlation peaks highest."""
    camera = dataset.camera  # about 0.78 mm per pixel at the image centre
    metres_per_px = PHASE_SCALE * float(camera.T_RC[2, 3]) / float(camera.K[0, 0])
    centre = (float(camera.K[0, 2]) / PHASE_SCALE, float(camera.K[1, 2]) / PHASE_SCALE)
    window, previous, length = None, None, 0.0
    for frame in dataset.session(session):
        full = cv2.cvtColor(frame.image(), cv2.COLOR_BGR2GRAY).astype(np.float32)
        gray = cv2.resize(
            full, None, fx=1 / PHASE_SCALE, fy=1 / PHASE_SCALE, interpolation=cv2.INTER_AREA
        )
        if window is None:
            window = cv2.createHanningWindow(gray.shape[::-1], cv2.CV_32F)
        if previous is not None:
            best = (-math.inf, 0.0)
            for angle in PHASE_ANGLES_DEG:
                turn = cv2.getRotationMatrix2D(centre, float(angle), 1.0)
                turned = cv2.warpAffine(gray, turn, gray.shape[::-1])
                (dx, dy), response = cv2.phaseCorrelate(previous, turned, window)
                best = max(best, (response, math.hypot(dx, dy)))
            length += best[1] * metres_per_px
        previous = gray
    return length


def centre_path_length(poses: NDArray[np.float64], camera: Camera) -> float:
    """Length [m] of the path of the floor point at the image centre, what phase correlation
    measures (it lies ahead of the robot's origin and sweeps wider in turns), over the located
    frames of ``poses``."""
    centre = camera.ground_points(np.array([[camera.K[0, 2], camera.K[1, 2]]]))[0]
    located = poses[np.isfinite(poses).all(axis=1)]
    x, y, theta = located.T
    points = np.column_stack(
        [
            x + np.cos(theta) * centre[0] - np.sin(theta) * centre[1],
            y + np.sin(theta) * centre[0] + np.cos(theta) * centre[1],
        ]
    )
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--preset", default="small")
    parser.add_argument("--floor-preset", default="small-video")
    parser.add_argument("--as", dest="kinds", nargs="+", default=["video", "bag"])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--parts", nargs="+", choices=("multi", "single"), default=["multi", "single"]
    )
    args = parser.parse_args()
    kld, odometry = Config.default("kld"), Config.default("odometry")
    rows: dict[str, list[dict[str, float]]] = {kind: [] for kind in args.kinds}
    passes = []
    for seed in args.seeds:
        root = args.out / f"seed{seed}"
        if root.exists():
            shutil.rmtree(root)
        root.mkdir(parents=True)
        kinds = args.kinds if "multi" in args.parts else []
        if kinds:
            dataset = generate_dataset(root / "set", args.preset, seed, progress=False)
        for kind in kinds:
            folder = root / kind
            folder.mkdir()
            paths = record(dataset, kind, folder)
            result = score(run_inputs(paths, dataset, kld, kind == "video"), dataset)
            rows[kind].append(result)
            print(f"seed {seed} {args.preset} as {kind}: {result}", flush=True)
        if "single" not in args.parts:
            continue
        floor = generate_dataset(root / "floor", args.floor_preset, seed, progress=False)
        write_video(floor.sessions[0], root / "floor.mkv", crop=True)
        final = run_inputs([root / "floor.mkv"], floor, odometry, True)
        estimate = final[floor.sessions[0].session]
        truth = floor.sessions[0].poses()
        row = {
            "located": 100 * float(np.isfinite(estimate).all(axis=1).mean()),
            "estimate_m": centre_path_length(estimate, floor.camera),
            "phase_m": phase_path_length(floor, floor.sessions[0].session),
            "truth_m": centre_path_length(truth, floor.camera),
        }
        row["vs_phase"] = row["estimate_m"] / row["phase_m"]
        row["vs_truth"] = row["estimate_m"] / row["truth_m"]
        passes.append(row)
        print(f"seed {seed} {args.floor_preset} session 0, odometry: {row}", flush=True)
    for kind, results in rows.items():
        if not results:
            continue
        print(
            f"{args.preset} as {kind}, medians over seeds {args.seeds}: located "
            f"{statistics.median(r['located'] for r in results):.1f} % (min "
            f"{min(r['located'] for r in results):.1f}), RMSE "
            f"{statistics.median(r['rmse_mm'] for r in results):.2f} mm (max "
            f"{max(r['rmse_mm'] for r in results):.2f})"
        )
    if not passes:
        return
    print(
        f"{args.floor_preset} single pass, odometry, medians: located "
        f"{statistics.median(r['located'] for r in passes):.1f} % (min "
        f"{min(r['located'] for r in passes):.1f}), path length / phase correlation "
        f"{statistics.median(r['vs_phase'] for r in passes):.3f} (range "
        f"{min(r['vs_phase'] for r in passes):.3f}-{max(r['vs_phase'] for r in passes):.3f}), "
        f"/ truth {statistics.median(r['vs_truth'] for r in passes):.3f}"
    )


if __name__ == "__main__":
    main()
