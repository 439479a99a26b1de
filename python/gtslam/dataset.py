"""Multi-session ground-texture datasets in the authors' layout: :class:`Dataset`.

The layout (docs/method.md §1, described in :mod:`gtslam.layout`) is one path file
``path{K}_meters.txt`` per session ``K`` listing image paths and robot poses, plus
``camera_matrix.txt``, ``camera_pose.txt``, optionally ``camera_distortion.txt`` and
``vocabulary.bow``. Opening a dataset
reads and checks every text file and that every image exists, and reads the first image's
header (its size becomes the dataset's, :mod:`gtslam.imagefile`); images are decoded only when
:meth:`Frame.image` is called, so a dataset never sits in memory.

Every file a dataset names must lie inside its folder, symbolic links resolved (unless opened
with ``allow_outside=True``, ``--allow-outside`` on the command line): a path file cannot make
gtslam read, or tell whether there is, a file elsewhere.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam.camera import Camera
from gtslam.errors import DatasetError, printable
from gtslam.imagefile import NATIVE_KIND, check_pixels, load_image, read_header
from gtslam.layout import (
    CAMERA_DISTORTION_FILE,
    CAMERA_MATRIX_FILE,
    CAMERA_POSE_FILE,
    VOCABULARY_FILE,
    CameraFrame,
    Pose,
    find_path_files,
    format_odometry,
    format_pose,
    mounting_problem,
    odometry_file_name,
    path_file_name,
    read_distortion,
    read_intrinsics,
    read_mounting,
    read_odometry_file,
    read_path_file,
    select_sessions,
    write_camera_files,
)
from gtslam.lens import Distortion
from gtslam.outputs import OutputFolder

if TYPE_CHECKING:
    from gtslam.calibration import Calibration

__all__ = ["Dataset", "Frame", "Session"]

log = logging.getLogger(__name__)

ImageFormat = Literal["png", "jpg"]
StrPath = str | PathLike[str]


@dataclass(frozen=True, slots=True)
class Frame:
    """One image of a session and the robot's ground-truth pose when it was taken.

    ``session`` is the session number ``K`` of ``path{K}_meters.txt``, ``index`` the frame's
    position in its session after dropping unreliable (``*``) poses, ``image_path`` the absolute
    image path and ``pose`` the robot's ``(x, y, theta)`` in the world [m, m, rad].
    ``source`` names where the frame is listed (``file:line``), ``image_size`` is the
    ``(width, height)`` that :meth:`image` enforces (``None``: any size up to
    :data:`gtslam.imagefile.MAX_IMAGE_PIXELS`) and ``image_kind`` the
    :attr:`~gtslam.imagefile.ImageHeader.kind` it enforces (``None``: any). ``odometry`` is
    the robot's wheel odometry pose ``(x, y, theta)`` in the odometry frame when the session
    has a ``path{K}_odometry.txt`` listing the frame.
    """

    session: int
    index: int
    image_path: Path
    pose: Pose
    source: str = field(default="", compare=False)
    image_size: tuple[int, int] | None = field(default=None, compare=False)
    image_kind: str | None = field(default=None, compare=False)
    odometry: Pose | None = field(default=None, compare=False)

    def image(self) -> NDArray[np.uint8]:
        """Decode the image as BGR uint8 ``(H, W, 3)`` (:func:`gtslam.imagefile.load_image`).

        Raises :class:`DatasetError` if the file is missing, not a complete PNG or JPEG
        image, or does not have the dataset's image size or kind (checked before decoding).
        """
        listed = f" (listed at {self.source})" if self.source else ""
        return load_image(self.image_path, self.image_size, self.image_kind, listed)


@dataclass(frozen=True, slots=True)
class Session(Sequence[Frame]):
    """The frames of one session, in order; ``session`` is its number ``K``."""

    session: int
    frames: tuple[Frame, ...] = field(repr=False)
    path_file: Path | None = None

    def __len__(self) -> int:
        return len(self.frames)

    @overload
    def __getitem__(self, index: int) -> Frame: ...
    @overload
    def __getitem__(self, index: slice) -> tuple[Frame, ...]: ...
    def __getitem__(self, index: int | slice) -> Frame | tuple[Frame, ...]:
        return self.frames[index]

    def __iter__(self) -> Iterator[Frame]:
        return iter(self.frames)

    def poses(self) -> NDArray[np.float64]:
        """The ground-truth poses as an ``(N, 3)`` array of ``x, y, theta`` [m, m, rad]."""
        return np.array([frame.pose for frame in self.frames], dtype=np.float64).reshape(-1, 3)


@dataclass(frozen=True, slots=True, eq=False)
class Dataset:
    """A multi-session dataset on disk; create it with :meth:`open` or :meth:`write`.

    ``root`` is the directory holding the path files, ``camera`` the :class:`Camera` (``K``,
    ``T_RC`` in the camera body frame, image size), ``sessions`` the sessions sorted by number
    (numbers may have gaps) and ``vocabulary_path`` the ``vocabulary.bow`` file or ``None``.
    """

    root: Path
    camera: Camera
    sessions: tuple[Session, ...]
    vocabulary_path: Path | None = None

    @classmethod
    def open(
        cls,
        path: StrPath,
        camera_frame: CameraFrame = "body",
        sessions: Collection[int] | None = None,
        allow_outside: bool = False,
        calibration: Calibration | None = None,
        mounting: NDArray[np.float64] | None = None,
    ) -> Dataset:
        """Open the dataset in directory ``path``.

        Parameters
        ----------
        path
            The directory holding ``path{K}_meters.txt``, ``camera_matrix.txt`` and
            ``camera_pose.txt``.
        camera_frame
            The convention of ``T_RC`` in ``camera_pose.txt``. ``"body"`` (the authors'): the
            camera frame has x along the optical axis, y left, z up. ``"optical"``: x right,
            y down, z along the optical axis; ``T_RC`` is converted to the body convention.
            The file is checked to look down at the floor in the chosen convention.
        sessions
            Session numbers to load (default: every path file).
        allow_outside
            Read files the dataset names outside its folder (an absolute image path, one that
            climbs out with ``..``, a symbolic link pointing out); refused by default.
        calibration
            A calibration to use instead of the dataset's ``camera_matrix.txt`` and
            ``camera_distortion.txt`` (:func:`gtslam.calibration.read_calibration`); its image
            size, if it has one, must be the images'. Without a mounting of its own it takes
            the dataset's ``camera_pose.txt``.
        mounting
            ``T_RC`` (camera body frame, e.g. from ``--mount``) instead of the calibration's
            and of ``camera_pose.txt``, which is then not read.

        Raises
        ------
        DatasetError
            For a missing or malformed file, naming the file and line, and for a file outside
            the folder; the images are checked to exist here, the first one's header is read
            (its size sets the dataset's; it must not exceed
            :data:`~gtslam.imagefile.MAX_IMAGE_PIXELS` and must contain the principal point),
            and the images are decoded (and checked) by :meth:`Frame.image` or :meth:`verify`.
            Every session must keep at least one frame.
        """
        if camera_frame not in ("body", "optical"):
            raise ValueError(f"camera_frame must be 'body' or 'optical', got {camera_frame!r}")
        if sessions is not None and not sessions:
            raise ValueError("sessions must name at least one session (None: all)")
        root = Path(path).resolve()
        if not root.is_dir():
            raise DatasetError(f"{root}: not a directory")
        path_files = find_path_files(root)
        if not path_files:
            raise DatasetError(f"{root}: no session path files (path{{K}}_meters.txt)")
        path_files = select_sessions(root, path_files, sessions)
        inside = _Inside(root, allow_outside)
        for file in path_files.values():
            inside.check(file)
        pose_file = root / CAMERA_POSE_FILE
        has_pose_file = pose_file.exists() or pose_file.is_symlink()
        if calibration is None:
            K = read_intrinsics(inside.check(root / CAMERA_MATRIX_FILE))
            T_RC = (
                read_mounting(inside.check(pose_file), camera_frame)
                if mounting is None
                else mounting
            )
            distortion_file = root / CAMERA_DISTORTION_FILE
            distortion = (
                read_distortion(inside.check(distortion_file))
                if distortion_file.exists() or distortion_file.is_symlink()
                else None
            )
        elif mounting is None:
            mounting = calibration.T_RC
            if mounting is None and has_pose_file:
                mounting = read_mounting(inside.check(pose_file), camera_frame)

        listed = {
            number: _listed_frames(inside, number, file) for number, file in path_files.items()
        }
        first = next(iter(listed.values()))[0]
        where = f" (listed at {first.source})"
        header = read_header(first.image_path, where)
        check_pixels(first.image_path, header, where)
        size, kind = (header.width, header.height), header.kind
        if calibration is None:
            camera = _camera(K, T_RC, size, distortion, root, mounting is not None)
        else:
            camera = calibration.camera(size, mounting)
        K = camera.K
        if not (0 < K[0, 2] < size[0] and 0 < K[1, 2] < size[1]):
            source = root / CAMERA_MATRIX_FILE if calibration is None else calibration.source
            raise DatasetError(
                f"{first.image_path}: the image is {size[0]}x{size[1]} pixels, so it does not "
                f"contain the principal point ({K[0, 2]:g}, {K[1, 2]:g}) of {source}; the "
                f"images and the camera do not belong together{where}"
            )
        if kind != NATIVE_KIND:
            log.warning(
                "%s: the images are %s (%s); gtslam decodes them as %s BGR",
                printable(str(root)),
                kind,
                printable(first.image_path.name),
                NATIVE_KIND,
            )
        loaded = tuple(
            Session(
                number,
                tuple(replace(f, image_size=size, image_kind=kind) for f in frames),
                path_files[number],
            )
            for number, frames in listed.items()
        )
        vocabulary = root / VOCABULARY_FILE
        if vocabulary.is_file() or vocabulary.is_symlink():
            inside.check(vocabulary)
        return cls(root, camera, loaded, vocabulary if vocabulary.is_file() else None)

    @classmethod
    def write(
        cls,
        path: StrPath,
        camera: Camera,
        sessions: Iterable[tuple[int, Iterable[tuple[NDArray[np.uint8], Sequence[float]]]]],
        *,
        image_format: ImageFormat = "png",
        overwrite: bool = False,
        vocabulary: StrPath | None = None,
        odometry: Mapping[int, ArrayLike] | None = None,
    ) -> Dataset:
        """Write a dataset in the authors' layout and return it opened.

        Parameters
        ----------
        path
            The directory to write (:class:`gtslam.outputs.OutputFolder`): missing or empty,
            or, with ``overwrite``, holding a dataset written by gtslam and nothing else. The
            dataset is written into a new folder that takes the name ``path`` when complete.
        camera
            The camera; its ``T_RC`` must be in the body convention and look down.
        sessions
            ``(K, frames)`` pairs, ``frames`` an iterable of ``(image_bgr, (x, y, theta))``
            with BGR uint8 images of the camera's size. Both are consumed lazily, so a
            generator can render one image at a time. Images go to
            ``session_{K}/{index:06d}.{image_format}``; poses are written to round-trip
            exactly (theta is normalised to (-pi, pi]).
        image_format
            ``"png"`` (lossless, the default) or ``"jpg"``.
        overwrite
            Replace a dataset that gtslam wrote in ``path`` (whole: nothing of it is kept).
        vocabulary
            A vocabulary file to copy in as ``vocabulary.bow``.
        odometry
            Per session number, the robot's wheel odometry poses ``(N, 3)`` (x, y, theta in
            the odometry frame, one row per frame), written as ``path{K}_odometry.txt``.

        Raises
        ------
        ValueError
            For an invalid camera, session number, image or pose, an empty session or no
            session; ``path`` is then left as it was.
        OutputError
            ``path`` is not empty and ``overwrite`` is false, or holds files gtslam did not
            write there (a ``FileExistsError`` too).
        """
        if image_format not in ("png", "jpg"):
            raise ValueError(f"image_format must be 'png' or 'jpg', got {image_format!r}")
        problem = mounting_problem(camera.T_RC, "body")
        if problem is not None:
            raise ValueError(f"camera.T_RC: {problem}")
        output = OutputFolder(path, "dataset", overwrite, "overwrite=True")
        if vocabulary is not None and not Path(vocabulary).is_file():
            raise FileNotFoundError(f"vocabulary file {vocabulary} does not exist")
        with output as root:
            write_camera_files(root, camera)
            written: set[int] = set()
            for number, frames in sessions:
                if not isinstance(number, int | np.integer) or number < 0 or number in written:
                    raise ValueError(
                        f"session numbers must be distinct integers >= 0, got {number!r}"
                    )
                written.add(int(number))
                names = _write_session(root, int(number), frames, camera, image_format)
                if odometry is not None and number in odometry:
                    _write_odometry(root, int(number), names, odometry[number])
            if not written:
                raise ValueError("no sessions to write")
            if vocabulary is not None:
                shutil.copyfile(vocabulary, root / VOCABULARY_FILE)
        return cls.open(output.path)

    def session(self, number: int) -> Session:
        """The session numbered ``number`` (the ``K`` of ``path{K}_meters.txt``)."""
        for session in self.sessions:
            if session.session == number:
                return session
        numbers = ", ".join(str(s.session) for s in self.sessions)
        raise KeyError(f"no session {number}; the dataset has sessions {numbers}")

    def frames(self) -> Iterator[Frame]:
        """Every frame of every session, in session order."""
        for session in self.sessions:
            yield from session

    @property
    def frame_count(self) -> int:
        """The number of frames over all sessions."""
        return sum(len(session) for session in self.sessions)

    def verify(self, progress: bool = True) -> None:
        """Decode every image and check its size, with a progress bar on stderr.

        Raises :class:`DatasetError` listing every unreadable or wrongly sized image.
        """
        from tqdm.auto import tqdm  # type: ignore[import-untyped, unused-ignore]

        problems = []
        for frame in tqdm(
            self.frames(),
            total=self.frame_count,
            desc="verifying images",
            unit="image",
            disable=not progress,
        ):
            try:
                frame.image()
            except DatasetError as error:
                problems.append(str(error))
        if problems:
            shown = "; ".join(problems[:10])
            more = f"; and {len(problems) - 10} more" if len(problems) > 10 else ""
            raise DatasetError(
                f"{self.root}: {len(problems)} of {self.frame_count} images are bad: {shown}{more}"
            )

    def summary(self) -> str:
        """A few lines describing the dataset: sessions, frame counts, image size, camera."""
        camera = self.camera
        vocabulary = self.vocabulary_path.name if self.vocabulary_path else "no vocabulary"
        lines = [
            f"{self.root}: {_count(len(self.sessions), 'session')}, "
            f"{_count(self.frame_count, 'frame')}, images {camera.width}x{camera.height}, "
            f"camera {camera.height_m:.3f} m above the floor, {vocabulary}"
        ]
        lines += [
            f"  session {s.session}: {_count(len(s), 'frame')}"
            + (f" ({s.path_file.name})" if s.path_file else "")
            for s in self.sessions
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        numbers = [s.session for s in self.sessions]
        return (
            f"Dataset(root={str(self.root)!r}, sessions={numbers}, frames={self.frame_count}, "
            f"image={self.camera.width}x{self.camera.height})"
        )


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}{'' if number == 1 else 's'}"


class _Inside:
    """Keeps the files a dataset names inside its folder ``root`` (resolved), unless
    ``allowed``: checked on the names first, so that nothing outside is even looked at."""

    def __init__(self, root: Path, allowed: bool) -> None:
        self.root = root
        self.allowed = allowed

    def check(self, path: Path, name: str | None = None, where: str | None = None) -> Path:
        """``path`` (``root / name``), unless it lies outside ``root``; ``where`` is the
        ``file:line`` naming it, for the message."""
        name = str(path.relative_to(self.root)) if name is None else name
        what = f"{where}: image {name}" if where else str(path)
        if "\0" in name:
            raise DatasetError(f"{what}: a file name cannot hold a NUL character")
        if self.allowed:
            return path
        if os.path.isabs(name) or os.path.normpath(name).split(os.sep)[0] == os.pardir:
            problem = "lies outside the dataset folder"
        else:
            try:
                resolved = path.resolve()
            except (OSError, RuntimeError) as error:  # RuntimeError: a loop of links
                raise DatasetError(f"{what} cannot be resolved ({error})") from None
            if resolved.is_relative_to(self.root):
                return path
            problem = "leads out of the dataset folder through a symbolic link"
        raise DatasetError(
            f"{what} {problem} {self.root}; files outside a dataset's folder are read only "
            "when allowed (gtslam --allow-outside, Dataset.open(..., allow_outside=True))"
        )


def _listed_frames(inside: _Inside, number: int, path_file: Path) -> list[Frame]:
    """The frames that a path file lists, each image checked to lie inside the dataset and
    exist as a regular file (size not yet known)."""
    odometry_file = path_file.parent / odometry_file_name(number)
    odometry: dict[str, tuple[Pose, int]] = {}
    if odometry_file.exists() or odometry_file.is_symlink():
        odometry = read_odometry_file(inside.check(odometry_file))
    frames = []
    entries = read_path_file(path_file)
    for index, entry in enumerate(entries):
        where = f"{path_file}:{entry.line}"
        image_path = inside.check(inside.root / entry.image, entry.image, where)
        if not image_path.is_file():
            problem = "is not a regular file" if image_path.exists() else "does not exist"
            raise DatasetError(f"{where}: image {entry.image} {problem}")
        wheels = odometry.get(entry.image)
        pose = None if wheels is None else wheels[0]
        frames.append(Frame(number, index, image_path, entry.pose, where, odometry=pose))
    unknown = odometry.keys() - {entry.image for entry in entries}
    if unknown:
        image = min(unknown, key=lambda name: odometry[name][1])
        raise DatasetError(
            f"{odometry_file}:{odometry[image][1]}: {image} is not a frame of {path_file.name}"
        )
    return frames


def _camera(
    K: NDArray[np.float64],
    T_RC: NDArray[np.float64],
    size: tuple[int, int],
    distortion: Distortion | None,
    root: Path,
    mounted: bool,
) -> Camera:
    """The dataset's camera (``mounted``: ``T_RC`` given, not read); a distortion that cannot
    be inverted across the images, or a given mounting that does not look down, is a
    :class:`DatasetError` naming the file or the mounting."""
    if mounted:
        problem = mounting_problem(T_RC, "body")
        if problem is not None:
            raise DatasetError(f"the mounting given for {root}: {problem}")
    try:
        return Camera(K, T_RC, *size, distortion)
    except ValueError as error:
        raise DatasetError(f"{root / CAMERA_DISTORTION_FILE}: {error}") from None


def _write_session(
    root: Path,
    number: int,
    frames: Iterable[tuple[NDArray[np.uint8], Sequence[float]]],
    camera: Camera,
    image_format: ImageFormat,
) -> list[str]:
    """Write one session's images and path file; the images' names in the path file."""
    import cv2

    folder = f"session_{number}"
    (root / folder).mkdir(exist_ok=True)
    lines = []
    shape = (camera.height, camera.width, 3)
    for index, (image, pose) in enumerate(frames):
        where = f"session {number}, frame {index}"
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.shape != shape:
            got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else image
            raise ValueError(f"{where}: the image must be BGR uint8 of shape {shape}, got {got}")
        values = tuple(float(v) for v in pose)
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where}: the pose must be three finite numbers (x, y, theta)")
        name = f"{folder}/{index:06d}.{image_format}"
        try:
            ok = cv2.imwrite(str(root / name), np.ascontiguousarray(image))
        except cv2.error as error:
            raise OSError(f"{root / name}: cannot write the image ({error})") from None
        if not ok:
            raise OSError(f"{root / name}: cannot write the image")
        lines += [name, format_pose((values[0], values[1], values[2]))]
    if not lines:
        raise ValueError(f"session {number} has no frames; every session needs at least one")
    (root / path_file_name(number)).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return lines[::2]


def _write_odometry(root: Path, number: int, names: list[str], poses: ArrayLike) -> None:
    """Write session ``number``'s wheel odometry file: ``poses`` ``(N, 3)``, one per image."""
    array = np.asarray(poses, dtype=np.float64)
    if array.shape != (len(names), 3) or not np.isfinite(array).all():
        raise ValueError(
            f"session {number}: the odometry must be {len(names)} rows of three finite numbers "
            f"(x, y, theta), got shape {array.shape}"
        )
    lines = (format_odometry(name, (x, y, t)) for name, (x, y, t) in zip(names, array, strict=True))
    text = "".join(line + "\n" for line in lines)
    (root / odometry_file_name(number)).write_text(text, encoding="utf-8")
