"""Regenerate the README's evaluation results in ``docs/``: the accuracy table and two figures
from ``gtslam evaluate`` on the small synthetic preset (seed 0, every method, default profile),
and the example sweeps' figures (``gtslam sweep examples/sweeps/*.toml``).

Writes ``docs/evaluation_table.md``, ``docs/kld_trajectories.png`` (KLD's end-of-session
estimates against ground truth), ``docs/loop_confusion.png`` (every method's loop decisions
against ground truth), ``docs/floor_mosaics.png`` and ``docs/floor_change.png`` (the floor
mosaics and the change map of the first session against the last, at one run's final
poses), ``docs/sweep_false_loops.png`` (false loops and RMSE per seed) and
``docs/sweep_kld_threshold.png`` (against KLD's gate, checks on and off). Run
``python scripts/make_readme_figures.py`` (about 15 minutes); pass ``--report DIR`` to reuse a
finished report, e.g. ``gtslam demo``'s ``gtslam-demo/report``, and ``--sweeps DIR`` to keep
(or continue) the example sweeps' folders there.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from gtslam.evaluation import paths
from gtslam.evaluation.pipeline import EvaluationOptions, evaluate
from gtslam.sweep import sweep
from gtslam.synthetic import generate_dataset

#: Largest file size for a figure kept in the repository [bytes].
MAX_BYTES = 300_000
#: docs/ file name -> the report's file it copies.
COPIES = {
    "evaluation_table.md": paths.TABLE_MD,
    "kld_trajectories.png": paths.maps_png("kld"),
    "loop_confusion.png": paths.CONFUSION_PNG,
    "floor_mosaics.png": paths.MOSAICS_PNG,
    "floor_change.png": paths.CHANGE_PNG,
}
#: The example sweeps (examples/sweeps/<name>.toml) and the figure of each the README shows.
SWEEPS = {"false_loops": "seed.png", "kld_threshold": "loop.max_log10_lambda.png"}


def copy_figure(source: Path, target: Path) -> int:
    """Copy ``source`` to ``target``; a PNG above :data:`MAX_BYTES` (the floor mosaics: carpet
    texture does not compress) is stored with a 256-colour palette instead. Returns the size."""
    if source.stat().st_size <= MAX_BYTES or source.suffix != ".png":
        shutil.copyfile(source, target)
    else:
        from PIL import Image

        with Image.open(source) as image:
            image.convert("RGB").quantize(256, dither=Image.Dither.NONE).save(target, optimize=True)
    size = target.stat().st_size
    if size > MAX_BYTES:
        raise SystemExit(f"{target} is {size} bytes (> {MAX_BYTES})")
    return size


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--docs", type=Path, default=root / "docs", help="output directory")
    parser.add_argument("--report", type=Path, help="reuse this finished report directory")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    parser.add_argument(
        "--sweeps", type=Path, help="folder of the example sweeps' folders (continued there)"
    )
    parser.add_argument("--skip-sweeps", action="store_true", help="copy the report's figures only")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as scratch:
        report = args.report
        if report is None:
            data = generate_dataset(Path(scratch) / "data", "small", seed=0)
            report = Path(scratch) / "report"
            evaluate(data.root, report, EvaluationOptions(jobs=args.jobs, timing_methods=()))
        args.docs.mkdir(parents=True, exist_ok=True)
        for name, source in COPIES.items():
            size = copy_figure(report / source, args.docs / name)
            print(f"{args.docs / name} ({size // 1000} KB)")
        if args.skip_sweeps:
            return
        for name, figure in SWEEPS.items():
            folder = (args.sweeps or Path(scratch)) / name
            study = sweep(root / "examples" / "sweeps" / f"{name}.toml", folder)
            target = args.docs / f"sweep_{name}.png"
            shutil.copyfile(study.out / "figures" / figure, target)
            print(f"{target} ({len(study.failed)} failed runs)")


if __name__ == "__main__":
    main()
