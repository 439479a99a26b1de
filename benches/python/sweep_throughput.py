"""Sweep throughput (issue 21): one sweep of ``--runs`` runs of the ``--preset`` preset (KLD
and Original (Single), default profile, seeds and covariance gates varied) executed on one
local worker, on the local process pool (one worker per core), on a Ray instance started on
this machine, and one run at a time with the default per-run settings (lookahead thread on,
OpenCV's own threads: what ``gtslam run`` does). The first three give each run one core
(``cpus_per_run = 1``: no lookahead, one OpenCV thread).

The datasets are rendered into one cache before anything is timed; each executor's sweep is
timed whole (runs per hour), ``--repeats`` times in rotating order, and medians are reported,
with every sweep's table checked equal to the first one's but for the timing columns (the
lookahead thread and OpenCV's threads change no result).

    python benches/python/sweep_throughput.py --repeats 3 --out /tmp/sweep-bench
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import time
from contextlib import closing
from pathlib import Path
from typing import Any

from gtslam.executors import Executor, LocalExecutor, RayExecutor
from gtslam.sweep import read_spec, sweep
from gtslam.sweep.results import ResultsTable
from gtslam.sweep.task import dataset_of

SPEC = """\
presets = ["{preset}"]
seeds = [{seeds}]
methods = ["kld", "original-single"]
cpus_per_run = {cpus}

[set]
loop.max_log10_lambda = [-3.5, -3.0]
"""


def table(out: Path) -> list[dict[str, Any]]:
    """The results without the timing columns."""
    with closing(ResultsTable(out / "results.sqlite")) as results:
        rows = results.rows()
    return [{k: v for k, v in row.items() if not k.endswith("_s")} for row in rows]


def timed(spec: Path, out: Path, executor: Executor, cache: Path) -> float:
    """Seconds to run the whole sweep into a fresh ``out``."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    summary = sweep(spec, out, executor, progress=False, data_cache=cache)
    seconds = time.perf_counter() - start
    assert not summary.failed, summary.failed
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="small")
    parser.add_argument("--runs", type=int, default=12, help="a multiple of 4")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("/tmp/sweep-bench"))
    args = parser.parse_args()
    seeds = ", ".join(str(s) for s in range(args.runs // 4))
    args.out.mkdir(parents=True, exist_ok=True)
    specs = {}
    for cpus in (1, 2):
        specs[cpus] = args.out / f"spec{cpus}.toml"
        specs[cpus].write_text(SPEC.format(preset=args.preset, seeds=seeds, cpus=cpus), "utf-8")
    cache = args.out / "datasets"
    for run in read_spec(specs[1]).runs()[::4]:  # one run per seed
        dataset_of(run, cache)
    ray = RayExecutor(None, 1.0)
    executors: dict[str, tuple[Path, Executor]] = {
        "one worker": (specs[1], LocalExecutor(1, isolated=True)),
        "local pool (2 workers)": (specs[1], LocalExecutor(2, isolated=True)),
        "Ray (local instance, 2 CPUs)": (specs[1], ray),
        "one default run at a time": (specs[2], LocalExecutor(1, isolated=True)),
    }
    ray.capacity  # noqa: B018 (starts the Ray instance before any timing)
    seconds: dict[str, list[float]] = {name: [] for name in executors}
    reference = None
    for repeat in range(args.repeats):
        names = list(executors)
        names = names[repeat % len(names) :] + names[: repeat % len(names)]
        for name in names:
            spec, executor = executors[name]
            out = args.out / f"sweep-{list(executors).index(name)}"
            seconds[name].append(timed(spec, out, executor, cache))
            rows = table(out)
            reference = reference or rows
            assert rows == reference, f"{name}: the table differs"
            print(f"repeat {repeat}: {name}: {seconds[name][-1]:.1f} s", flush=True)
    base = statistics.median(seconds["one worker"])
    default = statistics.median(seconds["one default run at a time"])
    local = statistics.median(seconds["local pool (2 workers)"])
    print(f"\n{args.runs} runs of {args.preset}, medians of {args.repeats}:")
    print("| Executor | Sweep [s] | Runs per hour | vs one worker | vs one default run |")
    print("|---|---|---|---|---|")
    for name, values in seconds.items():
        median = statistics.median(values)
        print(
            f"| {name} | {median:.1f} | {3600 * args.runs / median:.0f} | {base / median:.2f}x "
            f"| {default / median:.2f}x |"
        )
    ray_ratio = local / statistics.median(seconds["Ray (local instance, 2 CPUs)"])
    print(f"\nRay's throughput / the local pool's: {ray_ratio:.3f}")


if __name__ == "__main__":
    main()
