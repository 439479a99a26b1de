"""What a floor mosaic costs (issue 20, docs/method.md §16): the peak memory and the time of
``gtslam mosaic`` on a dataset (the ``paper`` preset for the issue's 2 GB limit), per session
and of every session, at the poses of a run or at ground truth.

    python benches/python/mosaic_memory.py DATASET [--poses CSV] [--mm-per-px 1.0] [--out F.md]

Each measurement runs in a fresh process (``gtslam mosaic``), so its peak resident memory
(``ru_maxrss`` of that child) is the mosaic's alone, with the interpreter and the libraries
gtslam loads. The baseline row is a process that only opens the dataset and reads the poses.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gtslam import Dataset

BASELINE = (
    "import sys; from gtslam import Dataset; from gtslam.mosaic import read_poses; "
    "read_poses(sys.argv[2], Dataset.open(sys.argv[1]))"
)


def measured(argv: list[str]) -> tuple[float, float]:
    """Run ``argv`` in a child process: its wall time [s] and its own peak resident memory
    [MB] (``os.wait4``'s resource usage of that child)."""
    start = time.perf_counter()
    child = subprocess.Popen(argv)
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed with exit code {child.returncode}")
    return seconds, usage.ru_maxrss / 1024


def truth_csv(dataset: Dataset, path: Path) -> Path:
    """Write the dataset's ground-truth poses as a poses file (``poses_final.csv``'s columns)."""
    lines = ["session,frame,x,y,theta"]
    for session in dataset.sessions:
        for index, (x, y, theta) in enumerate(session.poses().tolist()):
            lines.append(f"{session.session},{index},{x},{y},{theta}")
    path.write_text("\n".join(lines) + "\n", "utf-8")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--poses", type=Path, help="a run's poses_final.csv (default: truth)")
    parser.add_argument("--mm-per-px", type=float, default=1.0)
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args()
    dataset = Dataset.open(args.dataset)
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        poses = args.poses or truth_csv(dataset, folder / "poses_final.csv")
        command = [sys.executable, "-m", "gtslam", "mosaic", str(args.dataset)]
        command += ["--poses", str(poses), "--mm-per-px", str(args.mm_per_px), "--no-progress"]
        rows = [
            (
                "baseline: open the dataset, read the poses",
                *measured([sys.executable, "-c", BASELINE, str(args.dataset), str(poses)]),
            )
        ]
        first = dataset.sessions[0].session
        last = dataset.sessions[-1].session
        for what, extra in (
            (f"session {first}", ["--session", str(first)]),
            ("every session", []),
            (f"--compare {first} {last}", ["--compare", str(first), str(last)]),
        ):
            out = folder / f"mosaic_{len(rows)}.png"
            rows.append((what, *measured([*command, "--out", str(out), *extra])))
            size = out.stat().st_size / 2**20
            print(f"{what}: {rows[-1][1]:.1f} s, {rows[-1][2]:.0f} MB peak, PNG {size:.1f} MB")
    frames = sum(len(s) for s in dataset.sessions)
    lines = [
        f"Dataset {args.dataset} ({len(dataset.sessions)} sessions, {frames} frames), "
        f"{args.mm_per_px:g} mm/px, poses {'of ' + str(args.poses) if args.poses else 'truth'}.",
        "",
        "| mosaic | wall [s] | peak resident memory [MB] |",
        "|---|---:|---:|",
    ]
    lines += [f"| {what} | {seconds:.1f} | {peak:.0f} |" for what, seconds, peak in rows]
    table = "\n".join(lines) + "\n"
    print(table)
    if args.out is not None:
        args.out.write_text(table, "utf-8")


if __name__ == "__main__":
    main()
