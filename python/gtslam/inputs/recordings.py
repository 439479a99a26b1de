"""A dataset session recorded as a robot would hand it over: a video, an image folder or a bag
(what the tests and benchmarks make their inputs with, from synthetic sets with a known truth).

Every writer stamps frame ``n`` at ``start_ns + n * period_ns`` and writes the images
unchanged: FFV1 video (lossless; even image sizes only, as every 4:2:0 codec), PNG files with
a ``timestamps.txt``, ``bgr8`` images in a bag, with the camera's ``CameraInfo`` and the
mounting on ``/tf_static`` when asked.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.calibration import optical_mount
from gtslam.camera import Camera
from gtslam.dataset import Session
from gtslam.inputs.image_folder import TIMESTAMPS_FILE
from gtslam.rotations import matrix_quaternion

if TYPE_CHECKING:
    from gtslam.inputs.bag_writer import BagKind, BagWriter

__all__ = ["even_camera", "frame_times", "write_image_bag", "write_image_folder", "write_video"]

#: The default frame period: 10 frames per second.
PERIOD_NS = 100_000_000


def frame_times(count: int, start_ns: int = 0, period_ns: int = PERIOD_NS) -> list[int]:
    """The timestamps [ns] of ``count`` frames recorded every ``period_ns`` from
    ``start_ns``."""
    return [start_ns + n * period_ns for n in range(count)]


def write_video(session: Session, path: str | Path, fps: float = 10.0, crop: bool = False) -> None:
    """Write ``session``'s images as an FFV1 video at ``fps`` (lossless). OpenCV stores even
    sizes only: an odd-sized image is refused, or with ``crop`` loses its last row or column
    (the calibration must then say the cropped size, :func:`even_camera`)."""
    first = session[0].image()
    height, width = first.shape[:2]
    if (width % 2 or height % 2) and not crop:
        raise ValueError(f"FFV1 through OpenCV stores even sizes only, not {width}x{height}")
    size = (width - width % 2, height - height % 2)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"FFV1"), fps, size)
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot write an FFV1 video here")
    try:
        for frame in session:
            writer.write(np.ascontiguousarray(frame.image()[: size[1], : size[0]]))
    finally:
        writer.release()


def even_camera(camera: Camera) -> Camera:
    """``camera`` with its image cropped to even width and height (the last row or column
    dropped: ``K`` stays), as :func:`write_video` with ``crop`` records it."""
    width, height = camera.width - camera.width % 2, camera.height - camera.height % 2
    return Camera(camera.K, camera.T_RC, width, height, camera.distortion)


def write_image_folder(
    session: Session, folder: str | Path, times_ns: Sequence[int] | None = None
) -> None:
    """Write ``session``'s images as ``frame_{n}.png`` into ``folder`` and, with ``times_ns``,
    a ``timestamps.txt``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for n, frame in enumerate(session):
        if not cv2.imwrite(str(folder / f"frame_{n}.png"), frame.image()):
            raise OSError(f"{folder}: cannot write frame_{n}.png")
    if times_ns is not None:
        lines = (
            f"frame_{n}.png {t // 1_000_000_000}.{t % 1_000_000_000:09d}\n"
            for n, t in enumerate(times_ns)
        )
        (folder / TIMESTAMPS_FILE).write_text("".join(lines), encoding="utf-8")


def write_image_bag(
    session: Session,
    path: str | Path,
    kind: BagKind,
    times_ns: Sequence[int],
    camera: Camera | None = None,
    topic: str = "/camera/image_raw",
    frame_id: str = "camera_optical_frame",
    base_frame: str = "base_link",
    odometry: NDArray[np.float64] | None = None,
) -> None:
    """Write ``session``'s images as a ``kind`` (``"ros1"``, ``"ros2"``) bag: ``bgr8`` images
    on ``topic`` stamped ``times_ns``; with ``camera`` also its ``CameraInfo`` (on the topic's
    namespace) and its mounting on ``/tf_static`` (``base_frame`` to ``frame_id``); with
    ``odometry`` (``(N, 3)`` x, y, theta per frame) a ``nav_msgs/Odometry`` on ``/odom``."""
    from gtslam.inputs.bag_writer import BagWriter

    with BagWriter(path, kind) as bag:
        if camera is not None:
            _write_camera(bag, camera, times_ns[0], topic.rsplit("/", 1)[0], frame_id, base_frame)
        for n, frame in enumerate(session):
            bag.write(topic, times_ns[n], bag.image(times_ns[n], frame_id, frame.image()))
            if odometry is not None:
                x, y, theta = (float(v) for v in odometry[n])
                pose = bag.pose(times_ns[n], "odom", x, y, theta).pose
                message = bag.message(
                    "nav_msgs/msg/Odometry",
                    header=bag.header(times_ns[n], "odom"),
                    child_frame_id=base_frame,
                    pose=bag.message(
                        "geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=np.zeros(36)
                    ),
                    twist=_zero_twist(bag),
                )
                bag.write("/odom", times_ns[n], message)


def _write_camera(
    bag: BagWriter, camera: Camera, stamp: int, namespace: str, frame_id: str, base_frame: str
) -> None:
    """The camera's ``CameraInfo`` on ``{namespace}/camera_info`` and its mounting on
    ``/tf_static``."""
    coefficients = np.zeros(5) if camera.distortion is None else camera.distortion.as_array()
    model = "plumb_bob"
    if camera.distortion is not None and camera.distortion.model == "fisheye":
        model = "equidistant"
    elif len(coefficients) > 5:
        model = "rational_polynomial"
        coefficients = np.pad(coefficients, (0, 8 - len(coefficients)))
    else:  # plumb_bob has five: k1 k2 p1 p2 k3
        coefficients = np.pad(coefficients, (0, 5 - len(coefficients)))
    P = np.zeros((3, 4))
    P[:, :3] = camera.K
    matrices = {"d": coefficients, "k": np.asarray(camera.K).ravel(), "r": np.eye(3).ravel()}
    matrices["p"] = P.ravel()
    if bag.kind == "ros1":
        matrices = {name.upper(): value for name, value in matrices.items()}
    roi = bag.message(
        "sensor_msgs/msg/RegionOfInterest",
        x_offset=0,
        y_offset=0,
        height=0,
        width=0,
        do_rectify=False,
    )
    info = bag.message(
        "sensor_msgs/msg/CameraInfo",
        header=bag.header(stamp, frame_id),
        height=camera.height,
        width=camera.width,
        distortion_model=model,
        binning_x=0,
        binning_y=0,
        roi=roi,
        **{name: np.asarray(value, dtype=np.float64) for name, value in matrices.items()},
    )
    bag.write(f"{namespace}/camera_info", stamp, info)
    T_RO = optical_mount(camera.T_RC)
    w, x, y, z = matrix_quaternion(T_RO[:3, :3])
    transform = bag.message(
        "geometry_msgs/msg/Transform",
        translation=bag.message(
            "geometry_msgs/msg/Vector3", x=T_RO[0, 3], y=T_RO[1, 3], z=T_RO[2, 3]
        ),
        rotation=bag.message("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w),
    )
    stamped = bag.message(
        "geometry_msgs/msg/TransformStamped",
        header=bag.header(stamp, base_frame),
        child_frame_id=frame_id,
        transform=transform,
    )
    bag.write("/tf_static", stamp, bag.message("tf2_msgs/msg/TFMessage", transforms=[stamped]))


def _zero_twist(bag: BagWriter) -> Any:
    zero = bag.message("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=0.0)
    twist = bag.message("geometry_msgs/msg/Twist", linear=zero, angular=zero)
    return bag.message(
        "geometry_msgs/msg/TwistWithCovariance", twist=twist, covariance=np.zeros(36)
    )
