"""TUM trajectory files (``time x y z qx qy qz qw`` per line, what evo and most SLAM tools
read): the planar poses of a session at its frames' times."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["tum_time", "write_tum"]


def tum_time(nanoseconds: int) -> str:
    """A timestamp [ns] as a TUM file's seconds, exactly (nine decimals)."""
    sign, magnitude = ("-" if nanoseconds < 0 else ""), abs(int(nanoseconds))
    seconds, rest = divmod(magnitude, 1_000_000_000)
    return f"{sign}{seconds}.{rest:09d}"


def write_tum(path: Path, times: Sequence[str], poses: NDArray[np.float64]) -> None:
    """Write a TUM trajectory file: ``time x y z qx qy qz qw`` per located row of ``poses``
    (``(N, 3)`` planar x, y, theta; rows with NaN are left out), ``times`` the rows' first
    column (seconds, or frame numbers where a source has no times)."""
    lines = [
        f"{time} {x!r} {y!r} 0.0 0.0 0.0 {math.sin(theta / 2)!r} {math.cos(theta / 2)!r}\n"
        for time, (x, y, theta) in zip(times, np.asarray(poses).tolist(), strict=True)
        if math.isfinite(x)  # TUM files list the located frames only
    ]
    path.write_text("".join(lines), encoding="utf-8")
