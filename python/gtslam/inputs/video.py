"""A video file as one session: :class:`VideoSession`.

Anything OpenCV decodes (its FFmpeg back end). The video is read once when opened, to count
its frames exactly (a container's frame count is often an estimate) and to check that it
decodes; frames are then decoded in order as the session is fed. A frame's timestamp is its
presentation time (``CAP_PROP_POS_MSEC``). A lossless codec (FFV1) keeps the images exactly;
codecs with 4:2:0 chroma store even sizes only.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gtslam.errors import DatasetError
from gtslam.inputs import InputKind, InputOptions, InputSession

if TYPE_CHECKING:
    from gtslam.driver import SourceFrame

__all__ = ["VideoSession"]


class VideoSession(InputSession):
    """The frames of the video at ``path`` chosen by ``options``, as session ``session``.

    Raises :class:`DatasetError` when OpenCV cannot open or decode the file, or it holds no
    frame that ``options`` choose.
    """

    kind: InputKind = "video"

    def __init__(self, path: Path, session: int, options: InputOptions):
        count, size = _scan(path)
        super().__init__(path, session, options.chosen(count, str(path)), size)

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        from gtslam.driver import SourceFrame

        wanted = self.numbers[start:]
        if not wanted:
            return
        capture = _open(self.path)
        try:
            position, chosen = 0, iter(wanted)
            target = next(chosen)
            while True:
                if not capture.grab():
                    raise DatasetError(
                        f"{self.path}: the video ended at frame {position}, before frame "
                        f"{target} (it changed since it was opened?)"
                    )
                if position == target:
                    image = _retrieve(capture, self.path, position)
                    stamp = round(capture.get(cv2.CAP_PROP_POS_MSEC) * 1e6)
                    yield SourceFrame(
                        self.checked(image, position), None, stamp, (self.session, position)
                    )
                    target = next(chosen, -1)
                    if target < 0:
                        return
                position += 1
        finally:
            capture.release()


def _open(path: Path) -> Any:
    """An open ``cv2.VideoCapture`` of ``path``, or a :class:`DatasetError`."""
    if not path.is_file():
        raise DatasetError(f"{path}: not a file")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise DatasetError(
            f"{path}: OpenCV cannot open it as a video (not a video, or a container or codec "
            "its FFmpeg does not decode); image folders and bags are inputs too"
        )
    return capture


def _retrieve(capture: Any, path: Path, position: int) -> NDArray[np.uint8]:
    ok, image = capture.retrieve()
    if not ok or image is None:
        raise DatasetError(f"{path}: cannot decode frame {position} of the video")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise DatasetError(
            f"{path}: frame {position} decodes to {image.dtype} {image.shape}, not 8-bit color"
        )
    return np.asarray(image, dtype=np.uint8)


def _scan(path: Path) -> tuple[int, tuple[int, int]]:
    """The exact frame count of the video and its first frame's ``(width, height)``."""
    capture = _open(path)
    try:
        if not capture.grab():
            raise DatasetError(f"{path}: the video holds no frame OpenCV can decode")
        first = _retrieve(capture, path, 0)
        count = 1
        while capture.grab():
            count += 1
    finally:
        capture.release()
    return count, (first.shape[1], first.shape[0])
