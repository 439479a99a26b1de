"""What the live view costs (issue 20, docs/method.md §17): the time a
:class:`gtslam.view.RerunObserver` recording everything to an ``.rrd`` file at default settings
(images at a quarter of their size) takes per frame, over the frame's work, and the file's size
per 1 000 frames; and a frame's work with the view against without it (off, nothing runs).

    python benches/python/view_cost.py DATASET [--method kld] [--repeats 3] [--out FILE.md]

Each repetition feeds the dataset's sessions to two :class:`gtslam.Slam` of the default
profile, one with the observer and one without, in lockstep (each frame to both, in
alternating order, so that machine drift hits both alike). A frame's work is its
``times.total_s``; the view's share of a frame is the observer's time on that frame over the
observed map's work on it. Medians over every frame and repetition. The totals add what the
view costs beyond the inserting thread: its final flush (``close``) and the CPU time of
rerun's own threads (batching, encoding, the file writer; read from ``/proc/self/task`` by
their names), over the frames' total work.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path
from time import perf_counter

import numpy as np
from gtslam import Config, Dataset, Slam
from gtslam.evaluation.rundata import ground_truth
from gtslam.place import Vocabulary
from gtslam.records import FrameEvent
from gtslam.runner import dataset_vocabulary
from gtslam.view import RerunObserver

#: Name prefixes of the threads the rerun SDK starts (``/proc/self/task/*/comm``).
RERUN_THREADS = (
    "tokio-rt-worker",
    "jemalloc_bg_thd",
    "ChunkBatcher",
    "RecordingStream",
    "file_writer",
)


def rerun_thread_seconds() -> float:
    """CPU time [s] the rerun SDK's threads of this process have used so far (Linux)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as handle:
                name = handle.read().strip()
            with open(f"/proc/self/task/{tid}/stat", encoding="utf-8") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended meanwhile
            continue
        if name.startswith(RERUN_THREADS):
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


class Timed:
    """A live view whose time on each frame is kept."""

    def __init__(self, view: RerunObserver) -> None:
        self.view = view
        self.seconds: list[float] = []

    def frame_inserted(self, event: FrameEvent) -> None:
        start = perf_counter()
        self.view.frame_inserted(event)
        self.seconds.append(perf_counter() - start)


def repetition(
    dataset: Dataset,
    config: Config,
    vocabulary: Vocabulary | None,
    images: list[list[np.ndarray]],
    path: Path,
) -> tuple[list[float], list[float], list[float], float, int]:
    """One lockstep run: the observed map's frame work, the view's time per frame, the bare
    map's frame work, the view's time beyond the frames (its close and rerun's threads) and
    the ``.rrd`` size in bytes."""
    truth = ground_truth(dataset)
    timed = Timed(RerunObserver(dataset.camera, path=path, truth=truth))
    maps = [
        Slam(config, dataset.camera, vocabulary, observer=timed),
        Slam(config, dataset.camera, vocabulary),
    ]
    turn = 0
    for session, session_images in zip(dataset.sessions, images, strict=True):
        for slam in maps:
            slam.new_session(session.session)
        for index, image in enumerate(session_images):
            prior = session.poses()[0] if index == 0 else None
            for k in (turn, 1 - turn):
                maps[k].insert_frame(image, prior, source=(session.session, index))
            turn = 1 - turn
    threads = rerun_thread_seconds()
    start = perf_counter()
    timed.view.close()
    beyond = perf_counter() - start + threads
    observed, bare = ([r.times.total_s for r in slam.frames()] for slam in maps)
    return observed, timed.seconds, bare, beyond, path.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--method", default="kld")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args()

    dataset = Dataset.open(args.dataset)
    config = Config.default(args.method)
    vocabulary = dataset_vocabulary(dataset, config, progress=False)
    images = [[frame.image() for frame in session] for session in dataset.sessions]
    frames = dataset.frame_count
    shares, view_ms, work_on, work_off, sizes = [], [], [], [], []
    beyond_s = 0.0
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats):
            observed, view, bare, beyond, size = repetition(
                dataset, config, vocabulary, images, Path(folder) / f"view{repeat}.rrd"
            )
            shares += [v / w for v, w in zip(view, observed, strict=True)]
            view_ms += [1e3 * v for v in view]
            work_on += observed
            work_off += bare
            sizes.append(size)
            beyond_s += beyond
    total_share = sum(view_ms) / 1e3 / sum(work_on)
    beyond_share = beyond_s / sum(work_on)
    lines = [
        f"{dataset.root.name}: {frames} frames, method {args.method}, {args.repeats} repetitions",
        "",
        "| quantity | median |",
        "|---|---|",
        f"| frame work with the view [ms] | {1e3 * statistics.median(work_on):.1f} |",
        f"| frame work without it [ms] | {1e3 * statistics.median(work_off):.1f} |",
        f"| with / without | {statistics.median(work_on) / statistics.median(work_off):.3f} |",
        f"| the view's time per frame [ms] | {statistics.median(view_ms):.2f} |",
        f"| the view's share of a frame's work (target ≤ 0.05) | {statistics.median(shares):.3f} |",
        f"| the view's total over the frames' total work | {total_share:.3f} |",
        f"| its close and rerun's threads over the frames' total work | {beyond_share:.3f} |",
        f"| all of the view over the frames' total work | {total_share + beyond_share:.3f} |",
        f"| .rrd per 1 000 frames [MB] | {statistics.median(sizes) / frames * 1000 / 1e6:.1f} |",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
