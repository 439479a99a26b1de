"""Camera calibration files: ROS ``camera_info`` YAML, OpenCV FileStorage (YAML or XML) and the
dataset layout's camera files, read and written.

A calibration gives the intrinsics ``K``, the lens distortion and the image size. Its mounting on
the robot (``T_RC``), which intrinsics-only formats lack, comes from a ``mount`` block: keys
``x, y, z`` [m] and ``roll, pitch, yaw`` [deg], the camera's *optical* frame (x right, y down,
z along the axis) in the robot frame, rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` as in ROS. A
camera looking straight down with the image's top towards the robot's front is
``roll = 180, pitch = 0, yaw = -90``. The same six numbers are ``--mount X,Y,Z,ROLL,PITCH,YAW``.

ROS distortion models map to :class:`~gtslam.lens.Distortion`: ``plumb_bob`` (5 coefficients)
and ``rational_polynomial`` (8) to ``pinhole``, ``equidistant`` (4) to ``fisheye``. OpenCV
files use the keys of OpenCV's calibration sample (``camera_matrix``,
``distortion_coefficients``, ``image_width``, ``image_height``) plus ``distortion_model``
(``pinhole`` or ``fisheye``; default ``pinhole``) and the ``mount`` map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from gtslam.camera import R_CO, Camera
from gtslam.errors import DatasetError
from gtslam.layout import (
    CAMERA_DISTORTION_FILE,
    CAMERA_MATRIX_FILE,
    CAMERA_POSE_FILE,
    file_problem,
    intrinsics_problem,
    mounting_problem,
    read_distortion,
    read_intrinsics,
    read_mounting,
    write_camera_files,
)
from gtslam.lens import Distortion
from gtslam.rotations import rot_x, rot_y, rot_z

__all__ = [
    "Calibration",
    "calibration_from_camera_info",
    "mount_from_optical",
    "mount_from_values",
    "mount_values",
    "optical_mount",
    "parse_mount",
    "read_calibration",
    "write_calibration",
]

CalibrationFormat = Literal["ros", "opencv", "layout"]

#: ROS ``distortion_model`` names and the gtslam model each means.
ROS_MODELS = {"plumb_bob": "pinhole", "rational_polynomial": "pinhole", "equidistant": "fisheye"}
MOUNT_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True, slots=True, eq=False)
class Calibration:
    """What a calibration file says: ``K`` (3x3, pixels), the lens ``distortion`` (``None``:
    rectified), the image ``size`` ``(width, height)`` (``None`` when the file has none: the
    layout's) and the mounting ``T_RC`` (4x4, camera body frame in the robot frame; ``None``
    when the file has no ``mount``)."""

    K: NDArray[np.float64]
    distortion: Distortion | None
    size: tuple[int, int] | None
    T_RC: NDArray[np.float64] | None
    source: str = "<memory>"

    def camera(
        self,
        image_size: tuple[int, int] | None = None,
        T_RC: NDArray[np.float64] | None = None,
    ) -> Camera:
        """The :class:`Camera`; ``image_size`` (the images', ``(width, height)``) must match the
        calibration's, ``T_RC`` (e.g. from ``--mount``) replaces the file's mounting.

        Raises :class:`DatasetError` naming what is missing (a mounting, a size) or the two
        sizes that differ, and for a camera the numbers do not make.
        """
        if self.size is not None and image_size is not None and self.size != image_size:
            raise DatasetError(
                f"{self.source}: the calibration is for {self.size[0]}x{self.size[1]} images "
                f"but the images are {image_size[0]}x{image_size[1]} pixels; calibrate at the "
                "images' size or scale K"
            )
        size = self.size or image_size
        if size is None:
            raise DatasetError(f"{self.source}: the calibration has no image size")
        mounting = self.T_RC if T_RC is None else T_RC
        if mounting is None:
            raise DatasetError(
                f"{self.source}: the calibration says nothing of the camera's mounting on the "
                "robot; add a 'mount' block (x, y, z [m], roll, pitch, yaw [deg] of the optical "
                "frame in the robot frame) or pass --mount X,Y,Z,ROLL,PITCH,YAW"
            )
        problem = mounting_problem(mounting, "body")
        if problem is not None:
            raise DatasetError(f"{self.source}: the mounting: {problem}")
        try:
            return Camera(self.K, mounting, *size, self.distortion)
        except ValueError as error:
            raise DatasetError(f"{self.source}: {error}") from None


def read_calibration(path: str | Path, with_mounting: bool = True) -> Calibration:
    """Read a calibration: a folder of the layout's camera files (``camera_matrix.txt``,
    optional ``camera_pose.txt`` and ``camera_distortion.txt``), a ROS ``camera_info`` YAML or
    an OpenCV FileStorage YAML/XML (told apart by content: an OpenCV YAML starts with
    ``%YAML`` and holds ``!!opencv-matrix`` nodes). ``with_mounting=False`` leaves a folder's
    ``camera_pose.txt`` unread (the mounting comes from elsewhere). :class:`DatasetError` names
    the file and what is wrong."""
    path = Path(path)
    if path.is_dir():
        return _read_layout(path, with_mounting)
    problem = file_problem(path)
    if problem is not None:
        raise DatasetError(f"{path}: the calibration file {problem}")
    try:
        content = path.read_bytes()
    except OSError as error:
        raise DatasetError(f"{path}: cannot read ({error.strerror or error})") from None
    head = content[:64].lstrip()
    if head.startswith((b"<?xml", b"<opencv_storage")) or (
        head.startswith(b"%YAML") and b"opencv-matrix" in content
    ):
        return _read_opencv(path)
    return _read_ros(path)


def write_calibration(
    path: str | Path, camera: Camera, kind: CalibrationFormat = "ros", name: str = "camera"
) -> None:
    """Write ``camera``'s calibration and mounting: ``"ros"`` (``camera_info`` YAML with a
    ``mount`` block), ``"opencv"`` (FileStorage; XML when ``path`` ends in ``.xml``, else YAML)
    or ``"layout"`` (the layout's camera files into the folder ``path``)."""
    path = Path(path)
    if kind == "layout":
        path.mkdir(parents=True, exist_ok=True)
        write_camera_files(path, camera)
        return
    mount = dict(zip(MOUNT_KEYS, mount_values(camera.T_RC), strict=True))
    if kind == "ros":
        path.write_text(_ros_text(camera, mount, name), encoding="utf-8")
        return
    if kind != "opencv":
        raise ValueError(f"kind must be 'ros', 'opencv' or 'layout', got {kind!r}")
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        storage.write("image_width", camera.width)
        storage.write("image_height", camera.height)
        storage.write("camera_matrix", np.asarray(camera.K))
        model = "pinhole" if camera.distortion is None else camera.distortion.model
        storage.write("distortion_model", model)
        coefficients = np.zeros(5) if camera.distortion is None else camera.distortion.as_array()
        storage.write("distortion_coefficients", coefficients.reshape(1, -1))
        storage.startWriteStruct("mount", cv2.FileNode_MAP)
        for key, value in mount.items():
            storage.write(key, value)
        storage.endWriteStruct()
    finally:
        storage.release()


def mount_from_values(values: tuple[float, ...] | list[float]) -> NDArray[np.float64]:
    """``T_RC`` (camera body frame) of a mounting ``x, y, z`` [m], ``roll, pitch, yaw`` [deg]
    of the optical frame in the robot frame."""
    x, y, z, roll, pitch, yaw = (float(v) for v in values)
    T_RO = np.eye(4)
    T_RO[:3, :3] = rot_z(math.radians(yaw)) @ rot_y(math.radians(pitch)) @ rot_x(math.radians(roll))
    T_RO[:3, 3] = (x, y, z)
    return mount_from_optical(T_RO)


def mount_from_optical(T_RO: NDArray[np.float64]) -> NDArray[np.float64]:
    """``T_RC`` (camera body frame) of ``T_RO``, the camera's optical frame (x right, y down,
    z along the axis: ROS's ``*_optical_frame``) in the robot frame (4x4)."""
    T_RC = np.array(T_RO, dtype=np.float64)
    T_RC[:3, :3] = T_RC[:3, :3] @ R_CO.T
    return T_RC


def optical_mount(T_RC: NDArray[np.float64]) -> NDArray[np.float64]:
    """The inverse of :func:`mount_from_optical`: ``T_RO``, the optical frame in the robot
    frame (4x4), of ``T_RC`` (camera body frame)."""
    T_RO = np.array(T_RC, dtype=np.float64)
    T_RO[:3, :3] = T_RO[:3, :3] @ R_CO
    return T_RO


def mount_values(T_RC: NDArray[np.float64]) -> tuple[float, ...]:
    """The inverse of :func:`mount_from_values`: ``(x, y, z, roll, pitch, yaw)`` [m, deg]."""
    R = optical_mount(T_RC)[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(R[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: only roll - yaw (or roll + yaw) is defined
        roll, yaw = math.atan2(-R[1, 2], R[1, 1]), 0.0
    x, y, z = (float(v) for v in T_RC[:3, 3])
    return (x, y, z, math.degrees(roll), math.degrees(pitch), math.degrees(yaw))


def parse_mount(text: str) -> NDArray[np.float64]:
    """``T_RC`` of ``--mount X,Y,Z,ROLL,PITCH,YAW`` (metres, degrees); ``ValueError`` naming
    the problem."""
    fields = [f.strip() for f in text.split(",")]
    if len(fields) != len(MOUNT_KEYS):
        raise ValueError(
            f"--mount takes six comma-separated numbers X,Y,Z,ROLL,PITCH,YAW (m, deg), got {text!r}"
        )
    try:
        values = [float(f) for f in fields]
    except ValueError:
        raise ValueError(f"--mount: {text!r} holds a value that is not a number") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"--mount: {text!r} holds a value that is not finite")
    return mount_from_values(values)


# --- readers ------------------------------------------------------------------------------


def _read_layout(folder: Path, with_mounting: bool) -> Calibration:
    K = read_intrinsics(folder / CAMERA_MATRIX_FILE)
    pose_file, distortion_file = folder / CAMERA_POSE_FILE, folder / CAMERA_DISTORTION_FILE
    T_RC = read_mounting(pose_file, "body") if with_mounting and pose_file.exists() else None
    distortion = read_distortion(distortion_file) if distortion_file.exists() else None
    return Calibration(K, distortion, None, T_RC, str(folder))


def _read_ros(path: Path) -> Calibration:
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise DatasetError(f"{path}: not a YAML file ({error})") from None
    if not isinstance(document, dict):
        raise DatasetError(f"{path}: expected a ROS camera_info mapping at the top level")
    K = _ros_matrix(path, document, "camera_matrix", (3, 3))
    model_name = document.get("distortion_model", "plumb_bob")
    coefficients = _ros_matrix(path, document, "distortion_coefficients", None).ravel()
    size = (_integer(path, document, "image_width"), _integer(path, document, "image_height"))
    mount = document.get("mount")
    T_RC = None if mount is None else _mount(path, mount)
    return calibration_from_camera_info(K, coefficients, model_name, size, str(path), T_RC)


def calibration_from_camera_info(
    K: NDArray[np.float64],
    coefficients: NDArray[np.float64],
    model_name: object,
    size: tuple[int, int],
    source: str,
    T_RC: NDArray[np.float64] | None = None,
) -> Calibration:
    """The calibration of a ROS ``camera_info`` (a YAML file's or a bag's message): ``K``,
    the coefficients ``D`` of ``distortion_model`` ``model_name`` and the image size.
    :class:`DatasetError` naming ``source`` for a model gtslam does not know, coefficients that
    do not fit it or a ``K`` that is not a pinhole camera's."""
    if not isinstance(model_name, str) or model_name not in ROS_MODELS:
        raise DatasetError(
            f"{source}: distortion_model {model_name!r} is not supported; use one of "
            f"{', '.join(ROS_MODELS)}"
        )
    distortion = _distortion(source, ROS_MODELS[model_name], coefficients.ravel())
    return _checked(Calibration(K, distortion, size, T_RC, source))


def _read_opencv(path: Path) -> Calibration:
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as error:
        raise DatasetError(f"{path}: not an OpenCV FileStorage file ({error.msg})") from None
    try:
        return _opencv_calibration(path, storage)
    except cv2.error as error:  # a node of the wrong kind (e.g. a matrix whose data do not fit)
        raise DatasetError(f"{path}: malformed OpenCV FileStorage file ({error.msg})") from None
    finally:
        storage.release()


def _opencv_calibration(path: Path, storage: Any) -> Calibration:
    K = _opencv_matrix(path, storage, "camera_matrix")
    if K.shape != (3, 3):
        raise DatasetError(f"{path}: camera_matrix must be 3x3, got {K.shape}")
    model_node = storage.getNode("distortion_model")
    model = "pinhole" if model_node.empty() else model_node.string()
    if model not in ("pinhole", "fisheye"):
        raise DatasetError(f"{path}: distortion_model {model!r} is not 'pinhole' or 'fisheye'")
    coefficients = _opencv_matrix(path, storage, "distortion_coefficients").ravel()
    distortion = _distortion(path, model, coefficients)
    width, height = (_opencv_integer(path, storage, key) for key in ("image_width", "image_height"))
    mount_node = storage.getNode("mount")
    T_RC = None
    if not mount_node.empty():
        if not mount_node.isMap():
            raise DatasetError(f"{path}: mount must be a mapping with keys {', '.join(MOUNT_KEYS)}")
        values: dict[str, Any] = {}
        for key in MOUNT_KEYS:
            node = mount_node.getNode(key)
            numeric = not node.empty() and (node.isReal() or node.isInt())
            values[key] = None if node.empty() else (node.real() if numeric else node.string())
        T_RC = _mount(path, values)
    return _checked(Calibration(K, distortion, (width, height), T_RC, str(path)))


def _checked(calibration: Calibration) -> Calibration:
    """``calibration`` if its ``K`` is a pinhole intrinsic matrix, else a :class:`DatasetError`."""
    problem = intrinsics_problem(calibration.K)
    if problem is not None:
        raise DatasetError(f"{calibration.source}: camera_matrix: {problem}")
    return calibration


def _distortion(
    source: str | Path, model: str, coefficients: NDArray[np.float64]
) -> Distortion | None:
    """The lens of ``coefficients``; ``None`` for a pinhole lens whose coefficients are all 0."""
    if model == "pinhole" and not coefficients.any():
        return None
    try:
        return Distortion("fisheye" if model == "fisheye" else "pinhole", tuple(coefficients))
    except ValueError as error:
        raise DatasetError(f"{source}: {error}") from None


def _ros_matrix(
    path: Path, document: dict[str, Any], key: str, shape: tuple[int, int] | None
) -> NDArray[np.float64]:
    node = document.get(key)
    if not isinstance(node, dict) or "data" not in node:
        raise DatasetError(f"{path}: missing {key} (a mapping with rows, cols and data)")
    try:
        data = np.array(node["data"], np.float64)
    except (TypeError, ValueError):
        raise DatasetError(f"{path}: {key}.data must be a list of numbers") from None
    rows, cols = node.get("rows", 1), node.get("cols", data.size)
    if not (isinstance(rows, int) and isinstance(cols, int)) or rows * cols != data.size:
        raise DatasetError(f"{path}: {key} has rows={rows}, cols={cols} but {data.size} values")
    if shape is not None and (rows, cols) != shape:
        raise DatasetError(f"{path}: {key} must be {shape[0]}x{shape[1]}, got {rows}x{cols}")
    if not np.isfinite(data).all():
        raise DatasetError(f"{path}: {key} holds values that are not finite")
    return data.reshape(rows, cols)


def _integer(path: Path, document: dict[str, Any], key: str) -> int:
    value = document.get(key)
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise DatasetError(f"{path}: {key} must be a positive integer, got {value!r}")
    return value


def _opencv_matrix(path: Path, storage: Any, key: str) -> NDArray[np.float64]:
    node = storage.getNode(key)
    matrix = None if node.empty() else node.mat()
    if matrix is None:
        raise DatasetError(f"{path}: missing {key} (an opencv-matrix)")
    matrix = np.asarray(matrix, np.float64)
    if not np.isfinite(matrix).all():
        raise DatasetError(f"{path}: {key} holds values that are not finite")
    return matrix


def _opencv_integer(path: Path, storage: Any, key: str) -> int:
    node = storage.getNode(key)
    value = None if node.empty() or not node.isInt() else int(node.real())
    if value is None or value <= 0:
        raise DatasetError(f"{path}: {key} must be a positive integer")
    return value


def _mount(path: Path, mount: Any) -> NDArray[np.float64]:
    if not isinstance(mount, dict):
        raise DatasetError(f"{path}: mount must be a mapping with keys {', '.join(MOUNT_KEYS)}")
    missing = [key for key in MOUNT_KEYS if mount.get(key) is None]
    if missing:
        raise DatasetError(f"{path}: the mount block lacks {', '.join(missing)}")
    values = []
    for key in MOUNT_KEYS:
        value = mount[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DatasetError(f"{path}: mount.{key} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise DatasetError(f"{path}: mount.{key} is not finite")
        values.append(float(value))
    return mount_from_values(values)


# --- writers ------------------------------------------------------------------------------


def _ros_text(camera: Camera, mount: dict[str, float], name: str) -> str:
    if camera.distortion is None:
        model, coefficients = "plumb_bob", [0.0] * 5
    elif camera.distortion.model == "fisheye":
        model, coefficients = "equidistant", list(camera.distortion.coefficients)
    else:
        padded = list(camera.distortion.coefficients) + [0.0] * 8
        long = len(camera.distortion.coefficients) == 8
        model, coefficients = (
            ("rational_polynomial", padded[:8]) if long else ("plumb_bob", padded[:5])
        )
    projection = np.hstack([camera.K, np.zeros((3, 1))])
    document = {
        "image_width": camera.width,
        "image_height": camera.height,
        "camera_name": name,
        "camera_matrix": _ros_node(np.asarray(camera.K)),
        "distortion_model": model,
        "distortion_coefficients": {
            "rows": 1,
            "cols": len(coefficients),
            "data": [float(c) for c in coefficients],
        },
        "rectification_matrix": _ros_node(np.eye(3)),
        "projection_matrix": _ros_node(projection),
        "mount": mount,
    }
    return str(yaml.safe_dump(document, sort_keys=False))


def _ros_node(matrix: NDArray[np.float64]) -> dict[str, Any]:
    rows, cols = matrix.shape
    return {"rows": rows, "cols": cols, "data": [float(v) for v in matrix.ravel()]}
