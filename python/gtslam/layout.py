"""The text files of the authors' dataset layout (docs/method.md §1), without the images.

A dataset directory holds one path file ``path{K}_meters.txt`` per session ``K``: pairs of lines,
an image path relative to the path file's directory, then the robot's pose in the world as the
nine row-major values of a 3x3 homogeneous SE(2) matrix ``r00 r01 x r10 r11 y 0 0 1``
(metres). A pose line containing ``*`` anywhere marks an unreliable pair, which is dropped.
Beside the path files lie ``camera_matrix.txt`` (the 3x3 intrinsics ``K``), ``camera_pose.txt``
(the 4x4 ``T_RC``), optionally ``camera_distortion.txt`` (one line: the lens distortion
coefficients in OpenCV's order ``k1 k2 p1 p2 [k3 [k4 k5 k6]]``, or the word ``fisheye`` and
``k1 k2 k3 k4``; without it the images are rectified) and optionally ``vocabulary.bow``. A
session may have a wheel odometry file ``path{K}_odometry.txt``: one ``IMAGE X Y THETA`` line
per frame, the robot's pose in the odometry frame as its wheels integrate it. Numbers are
whitespace separated.

Every malformed case raises :class:`~gtslam.errors.DatasetError` with a ``file:line:`` prefix.
"""

from __future__ import annotations

import errno
import math
import re
import stat
from collections.abc import Collection
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from gtslam.camera import R_CO, Camera
from gtslam.errors import DatasetError
from gtslam.lens import COEFFICIENT_COUNTS, Distortion

PATH_FILE = re.compile(r"path(\d+)_meters\.txt")
CAMERA_MATRIX_FILE = "camera_matrix.txt"
CAMERA_POSE_FILE = "camera_pose.txt"
CAMERA_DISTORTION_FILE = "camera_distortion.txt"
VOCABULARY_FILE = "vocabulary.bow"

#: Largest deviation from orthonormality (and from the fixed last row) accepted in a rotation
#: block; the authors' files print six decimals, so real rounding stays far below it.
RIGID_TOLERANCE = 1e-3

Pose = tuple[float, float, float]


class PathEntry(NamedTuple):
    """One kept image/pose pair of a path file."""

    #: The image path as written, relative to the path file's directory.
    image: str
    #: ``(x, y, theta)`` of the robot in the world [m, m, rad], theta in (-pi, pi].
    pose: Pose
    #: 1-based line number of the image line (the pose follows on the next line).
    line: int


def path_file_name(session: int) -> str:
    """The name of session ``session``'s path file."""
    return f"path{session}_meters.txt"


def odometry_file_name(session: int) -> str:
    """The name of session ``session``'s optional wheel odometry file."""
    return f"path{session}_odometry.txt"


def read_odometry_file(path: Path) -> dict[str, tuple[Pose, int]]:
    """Parse a wheel odometry file: one ``IMAGE X Y THETA`` line per frame (the image path as
    its path file writes it; the robot's pose in the odometry frame as the wheels integrate
    it [m, m, rad]; ``#`` starts a comment). Returns each image's pose and line number;
    :class:`DatasetError` naming the line for a malformed one or an image listed twice."""
    entries: dict[str, tuple[Pose, int]] = {}
    for number, line in enumerate(_read_text(path).splitlines(), 1):
        content = line.split("#", 1)[0].strip()
        if not content:
            continue
        parts = content.rsplit(None, 3)
        if len(parts) != 4:
            raise DatasetError(f"{path}:{number}: expected 'IMAGE X Y THETA', got {content!r}")
        x, y, theta = _parse_numbers(path, number, " ".join(parts[1:]), 3, "odometry values")
        if parts[0] in entries:
            raise DatasetError(
                f"{path}:{number}: {parts[0]} is listed twice (first at line "
                f"{entries[parts[0]][1]})"
            )
        entries[parts[0]] = ((float(x), float(y), float(theta)), number)
    return entries


def format_odometry(image: str, pose: Pose) -> str:
    """The odometry file's line of ``image`` at ``pose``, every value printed to round-trip."""
    return " ".join((image, *(repr(float(v)) for v in pose)))


#: Largest session number (sessions are 64-bit signed integers in a map file).
MAX_SESSION = 2**63 - 1


def find_path_files(root: Path) -> dict[int, Path]:
    """The path files directly in ``root``, keyed and sorted by session number.

    A name of the form ``path{K}_meters.txt`` that is not a readable regular file (a folder,
    a dangling symbolic link or a loop of them) is an error, not a session to skip.
    """
    found: dict[int, Path] = {}
    for candidate in sorted(root.glob("path*_meters.txt")):
        match = PATH_FILE.fullmatch(candidate.name)
        if match is None:
            continue
        problem = file_problem(candidate)
        if problem is not None:
            raise DatasetError(f"{candidate}: the session's path file {problem}")
        session = int(match.group(1))
        if session > MAX_SESSION:
            raise DatasetError(
                f"{candidate}: session number {session} is beyond {MAX_SESSION}, the largest a "
                "map holds"
            )
        if session in found:
            raise DatasetError(
                f"{candidate}: session {session} has two path files, "
                f"{found[session].name} and {candidate.name}"
            )
        found[session] = candidate
    return dict(sorted(found.items()))


def select_sessions(
    root: Path, path_files: dict[int, Path], sessions: Collection[int] | None
) -> dict[int, Path]:
    """The path files of ``sessions`` (all for ``None``); an unknown session is an error."""
    if sessions is None:
        return path_files
    missing = sorted(set(sessions) - path_files.keys())
    if missing:
        raise DatasetError(
            f"{root}: no session {', '.join(map(str, missing))}; the dataset has sessions "
            f"{', '.join(map(str, path_files))}"
        )
    return {number: file for number, file in path_files.items() if number in sessions}


def read_path_file(path: Path) -> list[PathEntry]:
    """Parse a path file, dropping pairs whose pose line contains ``*``.

    Raises :class:`DatasetError` for an unreadable file, an odd number of lines, an empty image
    path, a pose that is not nine finite numbers, a non-rigid pose, or no kept pair at all (an
    empty session cannot start a trajectory, so the layout does not allow it).
    """
    lines = _read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if len(lines) % 2:
        raise DatasetError(
            f"{path}:{len(lines)}: odd number of lines ({len(lines)}); the file must hold pairs "
            "of an image path line and a pose line, and this image path has no pose line"
        )
    entries: list[PathEntry] = []
    for image_line in range(1, len(lines), 2):
        image, pose_text = lines[image_line - 1].strip(), lines[image_line]
        if "*" in pose_text:
            continue
        if not image:
            raise DatasetError(f"{path}:{image_line}: empty image path")
        entries.append(PathEntry(image, parse_pose(path, image_line + 1, pose_text), image_line))
    if not entries:
        dropped = f" ({len(lines) // 2} pairs, all marked with '*')" if lines else ""
        raise DatasetError(f"{path}: the session has no frames{dropped}")
    return entries


def parse_pose(path: Path, line: int, text: str) -> Pose:
    """Parse one pose line: a row-major homogeneous 3x3 SE(2) matrix -> ``(x, y, theta)``."""
    m = _parse_numbers(path, line, text, 9, "pose values (a row-major 3x3 SE(2) matrix)")
    matrix = m.reshape(3, 3)
    problem = rigid_problem(matrix)
    if problem is not None:
        raise DatasetError(f"{path}:{line}: not a rigid SE(2) pose: {problem}")
    return (float(matrix[0, 2]), float(matrix[1, 2]), math.atan2(matrix[1, 0], matrix[0, 0]))


def format_pose(pose: Pose) -> str:
    """The pose line of ``(x, y, theta)``, every value printed to round-trip exactly."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    return " ".join(repr(float(v)) for v in (c, -s, x, s, c, y, 0.0, 0.0, 1.0))


def rigid_problem(matrix: NDArray[np.float64]) -> str | None:
    """Why a homogeneous 3x3 or 4x4 matrix is not a rigid transform, or ``None`` if it is."""
    n = matrix.shape[0] - 1
    rotation = matrix[:n, :n]
    last_row = np.zeros(n + 1)
    last_row[n] = 1.0
    if np.abs(matrix[n] - last_row).max() > RIGID_TOLERANCE:
        expected = " ".join(["0"] * n + ["1"])
        return f"the last row is {_row(matrix[n])}, expected {expected}"
    error = np.abs(rotation.T @ rotation - np.eye(n)).max()
    if error > RIGID_TOLERANCE:
        return f"the rotation block is not orthonormal (|RᵀR - I| = {error:.2g})"
    if np.linalg.det(rotation) < 0:
        return "the rotation block is a reflection (determinant -1)"
    return None


def file_problem(path: Path) -> str | None:
    """Why ``path`` is not a regular file to read (following symbolic links), or ``None``."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "is a dangling symbolic link" if path.is_symlink() else "does not exist"
    except OSError as error:
        if error.errno == errno.ELOOP:
            return "is a loop of symbolic links"
        return f"cannot be read ({error.strerror})"
    if stat.S_ISDIR(mode):
        return "is a folder"
    return None if stat.S_ISREG(mode) else "is not a regular file"


def read_matrix(path: Path, shape: tuple[int, int]) -> NDArray[np.float64]:
    """Read a whitespace-separated matrix of ``shape`` from a text file (blank lines ignored)."""
    problem = file_problem(path)
    if problem == "does not exist":
        raise DatasetError(f"{path}: missing camera file")
    if problem is not None:
        raise DatasetError(f"{path}: the camera file {problem}")
    rows, columns = shape
    numbered = [
        (number, text)
        for number, text in enumerate(_read_text(path).splitlines(), 1)
        if text.strip()
    ]
    if len(numbered) != rows:
        where = f"{path}:{numbered[min(rows, len(numbered) - 1)][0]}" if numbered else str(path)
        raise DatasetError(f"{where}: expected a {rows}x{columns} matrix, got {len(numbered)} rows")
    values = [_parse_numbers(path, line, text, columns, "values") for line, text in numbered]
    return np.stack(values)


def format_matrix(matrix: NDArray[np.float64]) -> str:
    """A matrix as text: one row per line, space-separated values that round-trip exactly."""
    return "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in matrix)


def read_distortion(path: Path) -> Distortion:
    """Read ``camera_distortion.txt``: one line of OpenCV's pinhole coefficients
    (``k1 k2 p1 p2 [k3 [k4 k5 k6]]``) or ``fisheye k1 k2 k3 k4`` (blank lines ignored)."""
    problem = file_problem(path)
    if problem is not None:
        raise DatasetError(f"{path}: the camera file {problem}")
    numbered = [
        (number, text)
        for number, text in enumerate(_read_text(path).splitlines(), 1)
        if text.strip()
    ]
    if len(numbered) != 1:
        raise DatasetError(
            f"{path}: expected one line of distortion coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]] "
            f"or 'fisheye k1 k2 k3 k4'), got {len(numbered)} lines"
        )
    line, text = numbered[0]
    fields = text.split()
    model: Literal["pinhole", "fisheye"] = "pinhole"
    if fields[0].lower() == "fisheye":
        model, fields = "fisheye", fields[1:]
    counts = COEFFICIENT_COUNTS[model]
    if len(fields) not in counts:
        raise DatasetError(
            f"{path}:{line}: the {model} model takes {' or '.join(map(str, counts))} "
            f"coefficients, got {len(fields)}"
        )
    values = _parse_numbers(path, line, " ".join(fields), len(fields), "coefficients")
    return Distortion(model, tuple(float(v) for v in values))


def write_camera_files(folder: Path, camera: Camera) -> None:
    """Write ``camera`` as the layout's camera files into ``folder``: ``camera_matrix.txt``,
    ``camera_pose.txt`` and, through a lens, ``camera_distortion.txt``."""
    (folder / CAMERA_MATRIX_FILE).write_text(format_matrix(camera.K), encoding="utf-8")
    (folder / CAMERA_POSE_FILE).write_text(format_matrix(camera.T_RC), encoding="utf-8")
    if camera.distortion is not None:
        (folder / CAMERA_DISTORTION_FILE).write_text(
            format_distortion(camera.distortion), encoding="utf-8"
        )


def format_distortion(distortion: Distortion) -> str:
    """``distortion`` as the line of ``camera_distortion.txt`` (values that round-trip)."""
    prefix = "fisheye " if distortion.model == "fisheye" else ""
    return prefix + " ".join(repr(c) for c in distortion.coefficients) + "\n"


def _parse_numbers(path: Path, line: int, text: str, count: int, what: str) -> NDArray[np.float64]:
    fields = text.split()
    if len(fields) != count:
        raise DatasetError(f"{path}:{line}: expected {count} {what}, got {len(fields)}")
    values = []
    for field in fields:
        try:
            value = float(field)
        except ValueError:
            raise DatasetError(f"{path}:{line}: non-numeric value {field!r}") from None
        if not math.isfinite(value):
            raise DatasetError(f"{path}:{line}: non-finite value {field!r}")
        values.append(value)
    return np.array(values)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise DatasetError(f"{path}: not a UTF-8 text file ({error.reason})") from None
    except OSError as error:
        raise DatasetError(f"{path}: cannot read ({error.strerror or error})") from None


def _row(values: NDArray[np.float64]) -> str:
    return " ".join(f"{v:g}" for v in values)


#: Largest angle [deg] between the optical axis and straight down for which ``T_RC`` counts as
#: a downward-facing camera in a convention (the two conventions' axes are 90° apart).
MAX_TILT_DEG = 30.0

CameraFrame = Literal["body", "optical"]


def read_intrinsics(path: Path) -> NDArray[np.float64]:
    """Read ``camera_matrix.txt``: a pinhole ``K`` with positive focal lengths."""
    K = read_matrix(path, (3, 3))
    problem = intrinsics_problem(K)
    if problem is not None:
        raise DatasetError(f"{path}: {problem}")
    return K


def intrinsics_problem(K: NDArray[np.float64]) -> str | None:
    """Why the 3x3 ``K`` is not a pinhole intrinsic matrix with positive focal lengths, or
    ``None``."""
    if np.abs(K[2] - (0.0, 0.0, 1.0)).max() > 1e-9 or abs(K[1, 0]) > 1e-9:
        return (
            f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]; row 2 starts with "
            f"{K[1, 0]:g} and row 3 is {' '.join(f'{v:g}' for v in K[2])}"
        )
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        return f"the focal lengths fx = {K[0, 0]:g}, fy = {K[1, 1]:g} must be > 0"
    return None


def read_mounting(path: Path, camera_frame: CameraFrame) -> NDArray[np.float64]:
    """Read ``camera_pose.txt`` given in ``camera_frame``: a downward camera's ``T_RC``,
    returned in the camera body convention."""
    T_RC = read_matrix(path, (4, 4))
    problem = mounting_problem(T_RC, camera_frame)
    if problem is not None:
        raise DatasetError(f"{path}: {problem}")
    if camera_frame == "optical":
        T_RC = T_RC.copy()
        T_RC[:3, :3] = T_RC[:3, :3] @ R_CO.T
    return T_RC


def mounting_problem(T_RC: NDArray[np.float64], camera_frame: CameraFrame) -> str | None:
    """Why ``T_RC`` is not a downward camera's mounting in ``camera_frame``, or ``None``."""
    problem = rigid_problem(T_RC)
    if problem is not None:
        return f"T_RC is not a rigid transform: {problem}"
    if T_RC[2, 3] <= 0:
        return (
            f"the camera height T_RC[2, 3] = {T_RC[2, 3]:g} m must be positive (the robot "
            "frame's origin lies on the floor and the camera above it)"
        )
    R_RC = T_RC[:3, :3]
    tilt = {"body": _tilt_deg((R_RC @ R_CO)[:, 2]), "optical": _tilt_deg(R_RC[:, 2])}
    other: CameraFrame = "optical" if camera_frame == "body" else "body"
    if tilt[camera_frame] <= MAX_TILT_DEG:
        return None
    conventions = (
        "the camera body frame (x along the optical axis, y left, z up; the authors' "
        "convention, docs/method.md §1.3) and the optical frame (x right, y down, z along the "
        "optical axis) are related by R_CO = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], so "
        "R_body = R_optical @ R_COᵀ with the translation unchanged"
    )
    if tilt[other] <= MAX_TILT_DEG and camera_frame == "body":
        return (
            "T_RC appears to be given for the camera's optical frame: read that way its "
            f"optical axis is {tilt['optical']:.0f}° from straight down, but gtslam expects "
            f"the camera body frame, in which it is {tilt['body']:.0f}° off; {conventions}; "
            "convert the file, or open it with camera_frame='optical' to convert it when reading"
        )
    if tilt[other] <= MAX_TILT_DEG:
        return (
            "camera_frame='optical' was requested but T_RC is already in the camera body frame "
            f"(its optical axis is {tilt['body']:.0f}° from straight down that way); "
            f"{conventions}; open it with camera_frame='body'"
        )
    return (
        "the camera does not look down at the floor in either convention: its optical axis "
        f"is {tilt['body']:.0f}° from straight down read as the camera body frame (x along the "
        f"optical axis) and {tilt['optical']:.0f}° read as the optical frame (z along the "
        f"optical axis); gtslam needs a downward-facing camera (within {MAX_TILT_DEG:.0f}°)"
    )


def _tilt_deg(axis: NDArray[np.float64]) -> float:
    """Angle between a unit direction in the robot frame and straight down [deg]."""
    return math.degrees(math.acos(max(-1.0, min(1.0, -float(axis[2])))))
