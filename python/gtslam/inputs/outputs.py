"""What a run over videos, image folders and bags writes beside ``gtslam run``'s files.

- ``odometry_s{K}.tum``: an input's recorded odometry (a bag's ``nav_msgs/Odometry``) at the
  times of its frames, in the odometry frame: what the robot's wheels said, for comparing with
  ``poses_s{K}.tum`` (e.g. ``evo_ape tum``, after alignment);
- for a bag input, ``trajectory_s{K}.bag`` (ROS 1) or the folder ``trajectory_s{K}`` (ROS 2):
  the final poses of its frames as ``geometry_msgs/PoseStamped`` on ``/gtslam/pose`` and the
  whole path as a ``nav_msgs/Path`` on ``/gtslam/path``, frame ``map``, at the images' times
  (:func:`gtslam.inputs.bag_writer.write_trajectory_bag`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gtslam.tum import tum_time, write_tum

if TYPE_CHECKING:
    from gtslam.inputs import InputSession
    from gtslam.runner import RunResult

__all__ = ["trajectory_bag_name", "write_input_outputs"]


def trajectory_bag_name(session: int, kind: str) -> str:
    """The name of session ``session``'s trajectory bag for an input bag of ``kind``."""
    return f"trajectory_s{session}.bag" if kind == "ros1" else f"trajectory_s{session}"


def write_input_outputs(out: Path, result: RunResult, inputs: Sequence[InputSession]) -> None:
    """Write the odometry TUM files and trajectory bags of the ``inputs`` fed in ``result``."""
    frames: dict[int, list[int]] = {}
    for session, index in result.frame_index:
        frames.setdefault(session, []).append(index)
    for source in inputs:
        numbers = frames.get(source.session, [])
        stamps = [result.timestamps.get((source.session, n)) for n in numbers]
        if not numbers or any(stamp is None for stamp in stamps):
            continue  # not fed in this run (an earlier run's session of the map)
        times = [int(stamp) for stamp in stamps if stamp is not None]
        if source.odometry is not None:
            write_tum(
                out / f"odometry_s{source.session}.tum",
                [tum_time(t) for t in times],
                source.odometry.at(times),
            )
        if source.kind in ("ros1", "ros2"):
            from gtslam.inputs.bag_writer import write_trajectory_bag

            write_trajectory_bag(
                out / trajectory_bag_name(source.session, source.kind),
                "ros1" if source.kind == "ros1" else "ros2",
                times,
                np.asarray(result.final[source.session]),
            )
