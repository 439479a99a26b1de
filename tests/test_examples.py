"""The examples in examples/ run and print what the README says they print."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_quickstart_runs_and_recovers_the_pose(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "quickstart.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert (tmp_path / "demo-data" / "path0_meters.txt").is_file()
    kld = float(re.search(r"KLD of a last-session frame: (\S+)", result.stdout).group(1))
    assert kld > 0.1  # the last session's tape moved the histograms away from session 0
    area = float(re.search(r"footprint area \[m²\]: (\S+)", result.stdout).group(1))
    assert 0.4 < area < 0.7  # about 0.99 m x 0.55 m at 0.72 m height
    assert "pose of b in a (x, y, theta): [0.1      0.2      1.570796]" in result.stdout


def test_slam_quickstart_maps_every_session(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "slam_quickstart.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    match = re.search(r"position RMSE, final graph: (\S+) m", result.stdout)
    assert match is not None, result.stdout
    # The tiny preset's 320x180 frames leave odometry only (few matches, no loop past the
    # 30-frame window); its dead-reckoning error is about 0.41 m (measured), far below the
    # floor's 2.8 m extent, and a broken pipeline would give NaN or metres.
    assert 0.0 < float(match.group(1)) < 0.6
