"""A ROS 1 or ROS 2 bag as one session: :class:`BagSession` (``gtslam[ros]``: ``rosbags``,
``rosbags-image``; no ROS install).

- **Images**: the bag's one ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` topic, or
  the one ``--image-topic`` names; frames are its messages in bag order, timestamped by their
  header stamps (the receive time where a stamp is zero). Any encoding ``rosbags-image``
  converts becomes 8-bit BGR.
- **Calibration**: the first ``sensor_msgs/CameraInfo`` message of the image topic's namespace
  (``/cam/image_raw`` and ``/cam/camera_info``), or of the bag's only such topic.
- **Mounting**: ``/tf_static`` (and ``/tf``'s first messages) chained from ``--base-frame``
  (default ``base_link``) to the images' ``frame_id``, an optical frame (x right, y down, z
  along the axis).
- **Odometry**: the one ``nav_msgs/Odometry`` topic, or ``--odom-topic``; its planar pose
  (x, y, yaw) is kept as an :class:`~gtslam.inputs.OdometryTrack`, and each frame carries the
  pose at its time (interpolated): the session driver gives the steps between frames to the
  map as wheel odometry (docs/method.md §13).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.errors import ConfigError, DatasetError
from gtslam.inputs import InputKind, InputOptions, InputSession, OdometryTrack

if TYPE_CHECKING:
    from gtslam.calibration import Calibration
    from gtslam.driver import SourceFrame

__all__ = ["IMAGE_TYPES", "TF_TYPE", "BagSession", "rosbags_modules"]

log = logging.getLogger(__name__)

#: The message types a bag's images may have.
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"


def rosbags_modules() -> tuple[Any, Any]:
    """``(rosbags.highlevel, rosbags.typesys)``, or a :class:`ConfigError` saying to install
    the extra."""
    try:
        import rosbags.highlevel as highlevel
        import rosbags.typesys as typesys
    except ImportError:
        raise ConfigError(
            "reading and writing ROS bags needs the rosbags packages: pip install 'gtslam[ros]'"
        ) from None
    return highlevel, typesys


class BagSession(InputSession):
    """The image messages of the bag at ``path`` chosen by ``options``, as session
    ``session``; ``kind`` is ``"ros1"`` (a ``.bag`` file) or ``"ros2"`` (a bag folder).

    Raises
    ------
    DatasetError
        The bag cannot be read, or its chosen first image cannot be converted.
    ConfigError
        The bag has no image topic, several and no ``--image-topic``, or a topic option names
        none of the right type (the message lists those there are); or rosbags is missing.
    """

    def __init__(self, path: Path, session: int, options: InputOptions, kind: InputKind):
        self.kind, self.path = kind, path
        with self._opened() as reader:
            topic = _choose(reader, IMAGE_TYPES, options.image_topic, "--image-topic", path)
            self._topic = topic
            count = sum(c.msgcount for c in reader.connections if c.topic == topic)
            numbers = options.chosen(count, f"{path} ({topic})")
            first_message, _ = next(self._messages(reader, numbers[:1]))
            image = _image(first_message, path, topic, numbers[0])
            self._frame_id = str(first_message.header.frame_id)
            self._calibration = _camera_info(reader, topic, path)
            self._mounting = _mounting(reader, options.base_frame, self._frame_id, path)
            self._odometry = _odometry(reader, options.odom_topic, path)
        super().__init__(path, session, numbers, (image.shape[1], image.shape[0]))

    @property
    def calibration(self) -> Calibration | None:
        return self._calibration

    @property
    def mounting(self) -> NDArray[np.float64] | None:
        return self._mounting

    @property
    def odometry(self) -> OdometryTrack | None:
        return self._odometry

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        from gtslam.driver import SourceFrame

        wanted = self.numbers[start:]
        if not wanted:
            return
        with self._opened() as reader:
            for (message, received), number in zip(
                self._messages(reader, wanted), wanted, strict=True
            ):
                image = self.checked(_image(message, self.path, self._topic, number), number)
                stamp = _stamp(message, received)
                ids = (self.session, number)
                yield SourceFrame(image, None, stamp, ids, self._odometry_at(stamp))

    def _odometry_at(self, stamp: int) -> tuple[float, float, float] | None:
        """The robot's odometry pose at ``stamp`` (``None`` without odometry, or outside the
        span it was recorded in)."""
        if self._odometry is None:
            return None
        x, y, theta = (float(v) for v in self._odometry.at([stamp])[0])
        return None if math.isnan(x) else (x, y, theta)

    @contextmanager
    def _opened(self) -> Iterator[Any]:
        """An open ``AnyReader`` of the bag, with the kind's message types as the default."""
        highlevel, typesys = rosbags_modules()
        store = typesys.Stores.ROS1_NOETIC if self.kind == "ros1" else typesys.Stores.ROS2_HUMBLE
        try:
            reader = highlevel.AnyReader(
                [self.path], default_typestore=typesys.get_typestore(store)
            )
            reader.open()
        except Exception as error:  # rosbags raises its own errors, OSError and KeyError
            raise DatasetError(f"{self.path}: cannot read the bag ({error})") from None
        try:
            yield reader
        finally:
            reader.close()

    def _messages(self, reader: Any, numbers: Sequence[int]) -> Iterator[tuple[Any, int]]:
        """The image messages ``numbers`` (increasing), deserialised, with receive times."""
        connections = [c for c in reader.connections if c.topic == self._topic]
        wanted = iter(numbers)
        target = next(wanted, None)
        for position, (connection, received, raw) in enumerate(
            reader.messages(connections=connections)
        ):
            if position != target:
                continue
            yield reader.deserialize(raw, connection.msgtype), received
            target = next(wanted, None)
            if target is None:
                return
        if target is not None:
            raise DatasetError(f"{self.path}: {self._topic} ended before message {target}")


def _choose(reader: Any, types: Sequence[str], wanted: str | None, flag: str, path: Path) -> str:
    """The topic of one of ``types``: ``wanted``, or the bag's only one."""
    topics = sorted({c.topic for c in reader.connections if c.msgtype in types})
    kinds = " or ".join(t.replace("/msg/", "/") for t in types)
    listed = ", ".join(topics) or "none"
    if wanted is not None:
        if wanted not in topics:
            every = ", ".join(sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections}))
            raise ConfigError(
                f"{path}: {flag} {wanted} is not a {kinds} topic of the bag (those: {listed}; "
                f"all topics: {every or 'none'})"
            )
        return wanted
    if len(topics) != 1:
        if not topics:
            every = ", ".join(sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections}))
            raise ConfigError(f"{path}: the bag has no {kinds} topic (topics: {every or 'none'})")
        raise ConfigError(
            f"{path}: the bag has several {kinds} topics ({listed}); choose with {flag}"
        )
    return str(topics[0])


def _image(message: Any, path: Path, topic: str, number: int) -> NDArray[np.uint8]:
    """The message's image as 8-bit BGR: a compressed image decoded by OpenCV, a raw one
    converted by ``rosbags-image`` from any encoding it knows (mono, RGB, BGRA, Bayer,
    16-bit)."""
    from rosbags.image import ImageError, image_to_cvimage

    try:
        if message.__msgtype__ == "sensor_msgs/msg/CompressedImage":
            data = np.frombuffer(bytes(message.data), dtype=np.uint8)
            image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
        else:
            image = image_to_cvimage(message, "bgr8")
    except (ImageError, ValueError, TypeError, cv2.error) as error:
        raise DatasetError(
            f"{path}: {topic} message {number}: cannot convert the image to 8-bit BGR ({error})"
        ) from None
    if image is None or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise DatasetError(f"{path}: {topic} message {number}: an empty or undecodable image")
    return np.ascontiguousarray(image, dtype=np.uint8)


def _stamp(message: Any, received: int) -> int:
    """The header stamp [ns], or ``received`` when it is zero."""
    stamp = message.header.stamp
    nanoseconds = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return nanoseconds or int(received)


def _first(reader: Any, topic: str) -> Any | None:
    """The first message of ``topic``, deserialised (``None`` when it has none)."""
    connections = [c for c in reader.connections if c.topic == topic]
    for connection, _, raw in reader.messages(connections=connections):
        return reader.deserialize(raw, connection.msgtype)
    return None


def _camera_info(reader: Any, image_topic: str, path: Path) -> Calibration | None:
    """The calibration of the image topic's ``CameraInfo``, if the bag has one."""
    from gtslam.calibration import calibration_from_camera_info

    topics = sorted({c.topic for c in reader.connections if c.msgtype == CAMERA_INFO_TYPE})
    namespace = image_topic.rsplit("/", 1)[0]
    near = [t for t in topics if t.rsplit("/", 1)[0] == namespace]
    chosen = near[0] if len(near) == 1 else topics[0] if len(topics) == 1 else None
    if chosen is None:
        if topics:
            log.warning("%s: several CameraInfo topics (%s); none used", path, ", ".join(topics))
        return None
    info = _first(reader, chosen)
    if info is None:
        return None

    def field(name: str) -> NDArray[np.float64]:
        value = getattr(info, name, None)
        return np.asarray(getattr(info, name.upper()) if value is None else value, dtype=float)

    return calibration_from_camera_info(
        field("k").reshape(3, 3),
        field("d"),
        str(info.distortion_model or "plumb_bob"),
        (int(info.width), int(info.height)),
        f"{path} ({chosen})",
    )


def _transform(translation: Any, rotation: Any) -> NDArray[np.float64]:
    """The 4x4 of a ROS translation and quaternion."""
    from gtslam.rotations import quaternion_matrix

    T = np.eye(4)
    T[:3, :3] = quaternion_matrix(rotation.w, rotation.x, rotation.y, rotation.z)
    T[:3, 3] = (translation.x, translation.y, translation.z)
    return T


def _mounting(
    reader: Any, base_frame: str, camera_frame: str, path: Path
) -> NDArray[np.float64] | None:
    """``T_RC`` (camera body frame) from the bag's static transforms, ``None`` without a chain
    from ``base_frame`` to ``camera_frame``."""
    from gtslam.calibration import mount_from_optical

    parents: dict[str, tuple[str, NDArray[np.float64]]] = {}
    static = [c for c in reader.connections if c.msgtype == TF_TYPE and c.topic == "/tf_static"]
    for connection, _, raw in reader.messages(connections=static) if static else ():
        for stamped in reader.deserialize(raw, connection.msgtype).transforms:
            child = str(stamped.child_frame_id).lstrip("/")
            parent = str(stamped.header.frame_id).lstrip("/")
            parents[child] = (
                parent,
                _transform(stamped.transform.translation, stamped.transform.rotation),
            )
    frame, T_BO = camera_frame.lstrip("/"), np.eye(4)
    seen = set()
    while frame != base_frame.lstrip("/"):
        if frame not in parents or frame in seen:
            if parents:
                log.info(
                    "%s: /tf_static has no chain from %s to %s", path, base_frame, camera_frame
                )
            return None
        seen.add(frame)
        parent, T_PC = parents[frame]
        T_BO = T_PC @ T_BO
        frame = parent
    return mount_from_optical(T_BO)


def _odometry(reader: Any, wanted: str | None, path: Path) -> OdometryTrack | None:
    """The odometry topic's planar poses, ``None`` when the bag has none (and none is asked)."""
    topics = {c.topic for c in reader.connections if c.msgtype == ODOMETRY_TYPE}
    if wanted is None and len(topics) != 1:
        if topics:
            log.warning(
                "%s: several odometry topics (%s); choose with --odom-topic",
                path,
                ", ".join(sorted(topics)),
            )
        return None
    from gtslam.rotations import quaternion_yaw

    topic = _choose(reader, (ODOMETRY_TYPE,), wanted, "--odom-topic", path)
    times, poses = [], []
    for connection, received, raw in reader.messages(
        connections=[c for c in reader.connections if c.topic == topic]
    ):
        message = reader.deserialize(raw, connection.msgtype)
        pose = message.pose.pose
        q = pose.orientation
        yaw = quaternion_yaw(q.w, q.x, q.y, q.z)
        times.append(_stamp(message, received))
        poses.append((pose.position.x, pose.position.y, yaw))
    if not times:
        return None
    order = np.argsort(times, kind="stable")
    return OdometryTrack(
        np.asarray(times, dtype=np.int64)[order], np.asarray(poses, dtype=np.float64)[order], topic
    )
