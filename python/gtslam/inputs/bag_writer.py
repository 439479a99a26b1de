"""ROS bags written with ``rosbags`` (``gtslam[ros]``): a run's trajectory for RViz and Foxglove
(:func:`write_trajectory_bag`), and image bags from images (:class:`BagWriter`, what the tests
and ``benches`` make their bag inputs with).

A ROS 1 bag is one ``.bag`` file (message types of ROS Noetic); a ROS 2 bag is a folder
(rosbag2 format 9, SQLite storage, message types of ROS 2 Humble), both with the message
definitions embedded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from gtslam.inputs.rosbag import TF_TYPE, rosbags_modules

__all__ = ["BagKind", "BagWriter", "write_trajectory_bag"]

BagKind = Literal["ros1", "ros2"]
#: ROS 1's ``tf2_msgs/TFMessage``.
TF_DEFINITION = "geometry_msgs/TransformStamped[] transforms"


class BagWriter:
    """A new bag at ``path`` (``"ros1"``: a ``.bag`` file, ``"ros2"``: a folder); ``with`` it,
    then :meth:`write` messages built with :meth:`message`, :meth:`header`, :meth:`image`,
    :meth:`pose`."""

    def __init__(self, path: str | Path, kind: BagKind):
        _, typesys = rosbags_modules()
        if kind == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            self._store = typesys.get_typestore(typesys.Stores.ROS1_NOETIC)
            if TF_TYPE not in self._store.types:  # Noetic's store lacks tf2_msgs
                self._store.register(typesys.get_types_from_msg(TF_DEFINITION, TF_TYPE))
            self._writer: Any = Writer1(Path(path))
        elif kind == "ros2":
            from rosbags.rosbag2 import Writer as Writer2

            self._store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
            self._writer = Writer2(Path(path), version=9)
        else:
            raise ValueError(f"kind must be 'ros1' or 'ros2', got {kind!r}")
        self.kind = kind
        self._connections: dict[str, Any] = {}

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._writer.close()

    def message(self, msgtype: str, **fields: Any) -> Any:
        """A message of type ``msgtype`` (e.g. ``"nav_msgs/msg/Path"``) with ``fields``."""
        return self._store.types[msgtype](**fields)

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/Header`` stamped ``stamp_ns``."""
        seconds, nanoseconds = divmod(int(stamp_ns), 1_000_000_000)
        stamp = self.message("builtin_interfaces/msg/Time", sec=seconds, nanosec=nanoseconds)
        if self.kind == "ros1":
            return self.message("std_msgs/msg/Header", seq=0, stamp=stamp, frame_id=frame_id)
        return self.message("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def image(self, stamp_ns: int, frame_id: str, bgr: NDArray[np.uint8]) -> Any:
        """A ``sensor_msgs/Image`` (``bgr8``) of the BGR image ``bgr``."""
        height, width = bgr.shape[:2]
        return self.message(
            "sensor_msgs/msg/Image",
            header=self.header(stamp_ns, frame_id),
            height=height,
            width=width,
            encoding="bgr8",
            is_bigendian=0,
            step=width * 3,
            data=np.ascontiguousarray(bgr, dtype=np.uint8).reshape(-1),
        )

    def pose(self, stamp_ns: int, frame_id: str, x: float, y: float, theta: float) -> Any:
        """A ``geometry_msgs/PoseStamped`` of the planar pose ``(x, y, theta)``."""
        point = self.message("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0)
        rotation = self.message(
            "geometry_msgs/msg/Quaternion",
            x=0.0,
            y=0.0,
            z=math.sin(theta / 2),
            w=math.cos(theta / 2),
        )
        return self.message(
            "geometry_msgs/msg/PoseStamped",
            header=self.header(stamp_ns, frame_id),
            pose=self.message("geometry_msgs/msg/Pose", position=point, orientation=rotation),
        )

    def write(self, topic: str, stamp_ns: int, message: Any) -> None:
        """Write ``message`` on ``topic`` at ``stamp_ns`` (the topic is added on first use)."""
        msgtype = message.__msgtype__
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(topic, msgtype, typestore=self._store)
            self._connections[topic] = connection
        if self.kind == "ros1":
            data = self._store.serialize_ros1(message, msgtype)
        else:
            data = self._store.serialize_cdr(message, msgtype)
        self._writer.write(connection, int(stamp_ns), data)


def write_trajectory_bag(
    path: str | Path,
    kind: BagKind,
    stamps_ns: Sequence[int],
    poses: NDArray[np.float64],
    frame_id: str = "map",
    topic: str = "/gtslam",
) -> None:
    """Write a trajectory to a new bag: each located row of ``poses`` (``(N, 3)`` x, y, theta;
    NaN rows are left out) as a ``geometry_msgs/PoseStamped`` on ``{topic}/pose`` at its
    ``stamps_ns``, and the whole path once, at the last pose's time, as a ``nav_msgs/Path`` on
    ``{topic}/path``; ``frame_id`` is the poses' frame."""
    with BagWriter(path, kind) as bag:
        stamped = []
        for stamp, (x, y, theta) in zip(stamps_ns, np.asarray(poses).tolist(), strict=True):
            if not math.isfinite(x):
                continue
            message = bag.pose(stamp, frame_id, x, y, theta)
            bag.write(f"{topic}/pose", stamp, message)
            stamped.append((stamp, message))
        if stamped:
            last = stamped[-1][0]
            path_message = bag.message(
                "nav_msgs/msg/Path",
                header=bag.header(last, frame_id),
                poses=[message for _, message in stamped],
            )
            bag.write(f"{topic}/path", last, path_message)
