"""A robot's own recordings as sessions: videos, image folders and ROS bags (docs/method.md §12).

Each input is one session, numbered in the order given, without ground truth. It is a
:class:`gtslam.driver.SessionSource` that also knows its image size, its frames' timestamps and,
for a bag, the camera's calibration and mounting the bag carries (``CameraInfo``,
``/tf_static``) and the robot's wheel odometry (``nav_msgs/Odometry``):

- a **video** (:mod:`gtslam.inputs.video`): anything OpenCV decodes; timestamps are the
  container's presentation times;
- an **image folder** (:mod:`gtslam.inputs.image_folder`): PNG and JPEG files in natural sort
  order, or the order and times of a ``timestamps.txt`` of ``NAME SECONDS`` lines;
- a **ROS 1 bag** (a ``.bag`` file) or a **ROS 2 bag** (a folder with ``metadata.yaml``), read
  with ``rosbags`` (:mod:`gtslam.inputs.rosbag`, the ``gtslam[ros]`` extra); timestamps are the
  images' header stamps.

:class:`InputOptions` chooses frames (``start``, ``end``, ``stride``: source frame numbers, so
``frames.csv`` names the video frame or bag message each row is) and a bag's topics.
:func:`open_input` tells the kinds apart; :func:`input_camera` builds the camera from a
calibration, a mounting and what the inputs say.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import Camera
from gtslam.errors import DatasetError
from gtslam.layout import find_path_files

if TYPE_CHECKING:
    from gtslam.calibration import Calibration
    from gtslam.driver import SourceFrame

__all__ = [
    "InputKind",
    "InputOptions",
    "InputSession",
    "OdometryTrack",
    "input_camera",
    "input_kind",
    "open_input",
    "open_inputs",
]

InputKind = Literal["dataset", "video", "images", "ros1", "ros2"]


@dataclass(frozen=True, slots=True)
class InputOptions:
    """Which frames of an input to use and, for a bag, which topics.

    ``start`` and ``end`` are source frame numbers (video frames, the images in their order,
    a bag's image messages): frames ``start, start + stride, ...`` before ``end`` (``None``:
    to the last). ``image_topic`` and ``odom_topic`` choose a bag's topics (``None``: the only
    one of its type), ``base_frame`` the robot frame that ``/tf_static`` mounts the camera on.
    """

    stride: int = 1
    start: int = 0
    end: int | None = None
    image_topic: str | None = None
    odom_topic: str | None = None
    base_frame: str = "base_link"

    def __post_init__(self) -> None:
        if self.stride < 1:
            raise ValueError(f"stride must be at least 1, got {self.stride}")
        if self.start < 0:
            raise ValueError(f"start must be at least 0, got {self.start}")
        if self.end is not None and self.end <= self.start:
            raise ValueError(f"end ({self.end}) must be after start ({self.start})")

    def chosen(self, count: int, where: str) -> list[int]:
        """The source frame numbers chosen of ``count`` frames; :class:`DatasetError` naming
        ``where`` when none is."""
        end = count if self.end is None else min(self.end, count)
        numbers = list(range(self.start, end, self.stride))
        if not numbers:
            raise DatasetError(
                f"{where}: no frame chosen: it has {count} frames and --start is {self.start}"
            )
        return numbers


@dataclass(frozen=True, slots=True, eq=False)
class OdometryTrack:
    """A robot's odometry as recorded: ``times_ns`` (increasing) and ``poses`` ``(N, 3)``
    (x, y, yaw in the odometry frame [m, rad]); ``topic`` names where it came from."""

    times_ns: NDArray[np.int64]
    poses: NDArray[np.float64]
    topic: str

    def at(self, times_ns: Sequence[int]) -> NDArray[np.float64]:
        """The poses interpolated at ``times_ns`` (linear in position, shortest way in yaw);
        NaN rows outside the recorded span."""
        query = np.asarray(times_ns, dtype=np.float64)
        known = self.times_ns.astype(np.float64)
        yaw = np.unwrap(self.poses[:, 2])
        out = np.column_stack(
            [np.interp(query, known, column) for column in (*self.poses[:, :2].T, yaw)]
        )
        out[:, 2] = np.arctan2(np.sin(out[:, 2]), np.cos(out[:, 2]))
        out[(query < known[0]) | (query > known[-1])] = np.nan
        return out


class InputSession(ABC):
    """One input as a session (a :class:`gtslam.driver.SessionSource`): its ``session``
    number, the ``path`` it reads, its ``kind``, the chosen source frame ``numbers`` and the
    ``image_size`` ``(width, height)`` of its first chosen frame, which every frame must have."""

    kind: InputKind

    def __init__(self, path: Path, session: int, numbers: list[int], size: tuple[int, int]):
        self.path = path
        self._session = session
        self.numbers = numbers
        self.image_size = size

    @property
    def session(self) -> int:
        return self._session

    def __len__(self) -> int:
        return len(self.numbers)

    @abstractmethod
    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        """The chosen frames from position ``start`` on (images decoded as they are read)."""

    @property
    def calibration(self) -> Calibration | None:
        """The calibration the input carries (a bag's ``CameraInfo``), else ``None``."""
        return None

    @property
    def mounting(self) -> NDArray[np.float64] | None:
        """``T_RC`` (camera body frame) the input carries (a bag's ``/tf_static``), else
        ``None``."""
        return None

    @property
    def odometry(self) -> OdometryTrack | None:
        """The robot's odometry the input carries (a bag's ``nav_msgs/Odometry``), else
        ``None``."""
        return None

    def checked(self, image: NDArray[np.uint8], number: int) -> NDArray[np.uint8]:
        """``image`` (source frame ``number``) if it has this input's size, else a
        :class:`DatasetError` naming the file, the frame and both sizes."""
        height, width = image.shape[:2]
        if (width, height) != self.image_size:
            raise DatasetError(
                f"{self.path}: frame {number} is {width}x{height} pixels but the first frame is "
                f"{self.image_size[0]}x{self.image_size[1]}; every frame of an input must have "
                "one size"
            )
        return image


def input_kind(path: str | Path) -> InputKind:
    """What ``path`` holds: a dataset in the authors' layout (a folder with path files), a
    ROS 2 bag (a folder with ``metadata.yaml``), an image folder (any other folder), a ROS 1
    bag (a ``.bag`` file) or a video (any other file). :class:`DatasetError` when it does not
    exist."""
    path = Path(path)
    if path.is_dir():
        if find_path_files(path):
            return "dataset"
        return "ros2" if (path / "metadata.yaml").is_file() else "images"
    if not path.exists():
        raise DatasetError(f"{path}: no such file or folder")
    return "ros1" if path.suffix.lower() == ".bag" else "video"


def open_input(path: str | Path, session: int, options: InputOptions) -> InputSession:
    """The input at ``path`` as session ``session`` (see :func:`input_kind`).

    Raises
    ------
    DatasetError
        The input cannot be read (the message names the file and what is wrong), or is a
        dataset folder (open those with :meth:`gtslam.Dataset.open`).
    ConfigError
        A bag needs ``rosbags`` (``pip install gtslam[ros]``), or a topic option names no
        usable topic.
    """
    kind = input_kind(path)
    path = Path(path)
    if kind == "dataset":
        raise DatasetError(
            f"{path}: a dataset in the authors' layout is a run's only input (gtslam run "
            "DATASET); videos, image folders and bags may be given several at a time"
        )
    if kind == "video":
        from gtslam.inputs.video import VideoSession

        return VideoSession(path, session, options)
    if kind == "images":
        from gtslam.inputs.image_folder import ImageFolderSession

        return ImageFolderSession(path, session, options)
    from gtslam.inputs.rosbag import BagSession

    return BagSession(path, session, options, kind)


def open_inputs(
    paths: Sequence[str | Path], options: InputOptions, first_session: int = 0
) -> list[InputSession]:
    """The inputs ``paths`` as sessions ``first_session, first_session + 1, ...``."""
    return [open_input(path, first_session + n, options) for n, path in enumerate(paths)]


def input_camera(
    inputs: Sequence[InputSession],
    calibration: Calibration | None,
    mounting: NDArray[np.float64] | None,
    default: Camera | None = None,
) -> Camera:
    """The camera of a run over ``inputs``: ``calibration`` (``--camera``), else the first
    input's own (a bag's ``CameraInfo``), else ``default`` (a stored map's camera); mounted at
    ``mounting`` (``--mount``), else the calibration's ``mount``, else the first input's (a
    bag's ``/tf_static``). A camera that agrees with ``default`` up to the rounding of a file
    or a message (1e-9) is ``default``, so that the map accepts it.

    Raises
    ------
    DatasetError
        No calibration at all (the message says how to give one), the inputs' image sizes
        differ, or the calibration's size is not the images' (for a video of odd size it says
        that codecs with 4:2:0 chroma store even sizes only), or no mounting is known.
    """
    if not inputs:
        raise ValueError("no inputs")
    first = inputs[0]
    for other in inputs[1:]:
        if other.image_size != first.image_size:
            raise DatasetError(
                f"{other.path}: its frames are {_size(other.image_size)} pixels but those of "
                f"{first.path} are {_size(first.image_size)}; one camera records every session"
            )
    chosen = calibration or next((i.calibration for i in inputs if i.calibration), None)
    if chosen is None and default is not None:
        if (default.width, default.height) != first.image_size:
            raise DatasetError(
                f"{first.path}: its frames are {_size(first.image_size)} pixels but the map's "
                f"camera is for {default.width}x{default.height}; pass --camera FILE"
            )
        if mounting is None:
            return default
        return Camera(default.K, mounting, default.width, default.height, default.distortion)
    if chosen is None:
        raise DatasetError(
            f"{first.path}: no camera calibration: pass --camera FILE (a ROS camera_info YAML, "
            "an OpenCV FileStorage file or a folder of the layout's camera files), or record "
            "a sensor_msgs/CameraInfo topic in the bag"
        )
    if chosen.size is not None and chosen.size != first.image_size:
        video = next((i for i in inputs if i.kind == "video"), None)
        if video is not None and _even_crop(chosen.size, first.image_size):
            raise DatasetError(
                f"{video.path}: the video decodes to {_size(first.image_size)} pixels but the "
                f"calibration ({chosen.source}) is for {_size(chosen.size)}: video codecs with "
                "4:2:0 chroma store even sizes only (and OpenCV's writer drops an odd last row "
                "or column), so record the video from even-sized images or calibrate at the "
                "video's size; gtslam does not crop or pad silently"
            )
    camera = _mounted(chosen, inputs, mounting)
    if default is not None and _agree(camera, default):
        return default  # the map's, which a file or a bag's CameraInfo repeats up to rounding
    return camera


def _mounted(
    chosen: Calibration, inputs: Sequence[InputSession], mounting: NDArray[np.float64] | None
) -> Camera:
    """The camera of ``chosen`` mounted at ``mounting``, else the calibration's, else the
    first input's (a bag's ``/tf_static``); :class:`DatasetError` when none is known."""
    T_RC = mounting
    if T_RC is None and chosen.T_RC is None:
        T_RC = next((i.mounting for i in inputs if i.mounting is not None), None)
        if T_RC is None:
            bag = any(i.kind in ("ros1", "ros2") for i in inputs)
            raise DatasetError(
                f"{chosen.source}: nothing says how the camera is mounted on the robot: pass "
                "--mount X,Y,Z,ROLL,PITCH,YAW (the optical frame in the robot frame, m and "
                "deg) or add a 'mount' block to the calibration"
                + (
                    ", or record /tf_static from the robot frame (--base-frame) to the "
                    "images' frame_id in the bag"
                    if bag
                    else ""
                )
            )
    return chosen.camera(inputs[0].image_size, T_RC)


def _agree(a: Camera, b: Camera) -> bool:
    """Whether two cameras are the same up to the rounding of a file or a message (a
    nanometre, a nanoradian, 1e-9 of the intrinsics)."""
    lens = (a.distortion is None) == (b.distortion is None)
    if a.distortion is not None and b.distortion is not None:
        lens = a.distortion.model == b.distortion.model and bool(
            np.allclose(a.distortion.as_array(), b.distortion.as_array(), rtol=0, atol=1e-12)
        )
    return (
        (a.width, a.height) == (b.width, b.height)
        and lens
        and bool(np.allclose(a.K, b.K, rtol=1e-9, atol=0))
        and bool(np.allclose(a.T_RC, b.T_RC, rtol=0, atol=1e-9))
    )


def _even_crop(calibrated: tuple[int, int], decoded: tuple[int, int]) -> bool:
    """Whether ``decoded`` is ``calibrated`` with odd dimensions rounded down to even."""
    return all(d == c - c % 2 for c, d in zip(calibrated, decoded, strict=True))


def _size(size: tuple[int, int]) -> str:
    return f"{size[0]}x{size[1]}"
