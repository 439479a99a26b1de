"""Render ``docs/synthetic_sessions.png``: the first frame of the first and of the last session of
the small synthetic preset, side by side, so the README can show the floor before and after tape.

Run ``python scripts/make_synthetic_figure.py`` after changing the generator. The PNG is
written with a 256-colour palette (Pillow, which matplotlib brings) to stay small.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import matplotlib.pyplot as plt
from gtslam.synthetic import PRESETS, Scene
from PIL import Image

#: Largest file size for a figure kept in the repository [bytes].
MAX_BYTES = 300_000


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=root / "docs" / "synthetic_sessions.png")
    parser.add_argument("--seed", type=int, default=0, help="scene seed (default: 0)")
    args = parser.parse_args()

    preset = PRESETS["small"]
    scene = Scene(preset, args.seed)
    last = len(preset.frames) - 1
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.05), dpi=100)
    for axis, session in zip(axes, (0, last), strict=True):
        image, (x, y, _) = next(scene.frames(session))
        axis.imshow(image[..., ::-1], interpolation="antialiased")
        state = "carpet" if session == 0 else "tape laid before this session"
        axis.set_title(f"Session {session}, frame 0 ({state})", fontsize=10)
        axis.set_xlabel(f"robot at x = {x:.2f} m, y = {y:.2f} m", fontsize=8)
        axis.set_xticks([])
        axis.set_yticks([])
    figure.suptitle(
        f"Synthetic 'small' preset (seed {args.seed}): the camera's view, "
        f"{preset.rig.width}x{preset.rig.height} px, 0.72 m above the floor",
        fontsize=10,
    )
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    rgb = Image.open(buffer).convert("RGB")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rgb.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(args.out, optimize=True)
    size = args.out.stat().st_size
    print(f"wrote {args.out} ({rgb.width}x{rgb.height}, {size / 1000:.0f} kB)")
    if size > MAX_BYTES:
        raise SystemExit(f"{args.out} is larger than {MAX_BYTES} bytes")


if __name__ == "__main__":
    main()
