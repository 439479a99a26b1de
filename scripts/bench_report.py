"""Summarise a pytest-benchmark JSON file as a Markdown table of medians and ratios.

Usage: ``python scripts/bench_report.py BENCH.json [BENCH2.json ...]``. Each group's rows are
listed with their median, and the ratio of every row's median to the group's gtslam row(s)
(``> 1`` means gtslam is faster). Several files (repeated runs) are pooled per benchmark by
taking the median of the per-run medians.
"""

from __future__ import annotations

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def load(paths: list[Path]) -> tuple[dict[str, dict[str, float]], dict[str, object]]:
    """Median-of-medians per (group, benchmark name), and the machine info of the first run."""
    medians: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    machine: dict[str, object] = {}
    for path in paths:
        data = json.loads(path.read_text())
        machine = machine or data.get("machine_info", {})
        for bench in data["benchmarks"]:
            medians[bench["group"] or "-"][bench["name"]].append(bench["stats"]["median"])
    pooled = {
        group: {name: statistics.median(values) for name, values in rows.items()}
        for group, rows in medians.items()
    }
    return pooled, machine


def is_gtslam(name: str) -> bool:
    """Whether a benchmark times gtslam's own code (by its test name)."""
    lowered = name.lower()
    return "gtslam" in lowered or "extract_features" in lowered or "match_features" in lowered


def main(argv: list[str]) -> int:
    pooled, machine = load([Path(p) for p in argv])
    print(f"Machine: {machine.get('cpu', {}).get('brand_raw', '?')}, runs pooled: {len(argv)}\n")
    print("| group | benchmark | median | ratio to gtslam |")
    print("|---|---|---|---|")
    for group in sorted(pooled):
        rows = pooled[group]
        ours = [v for n, v in rows.items() if is_gtslam(n)]
        reference = min(ours) if ours else None
        for name, median in sorted(rows.items(), key=lambda item: item[1]):
            ratio = f"{median / reference:.2f}x" if reference else "—"
            print(f"| {group} | `{name}` | {median * 1e6:,.1f} µs | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
