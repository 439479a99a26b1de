"""A folder of images as one session: :class:`ImageFolderSession`.

The folder's PNG and JPEG files (``.png``, ``.jpg``, ``.jpeg``, any case) in natural sort order
(``img2`` before ``img10``), without timestamps; or, when the folder holds
:data:`TIMESTAMPS_FILE`, the images it lists, one ``NAME SECONDS`` line each (``#`` starts a
comment), in the order of their times, with those times. Images are read strictly, as a
dataset's are (:func:`gtslam.imagefile.load_image`), when the session is fed.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gtslam.errors import DatasetError, printable
from gtslam.imagefile import load_image, read_header
from gtslam.inputs import InputKind, InputOptions, InputSession
from gtslam.tum import tum_time

if TYPE_CHECKING:
    from gtslam.driver import SourceFrame

__all__ = ["IMAGE_SUFFIXES", "TIMESTAMPS_FILE", "ImageFolderSession", "natural_key"]

log = logging.getLogger(__name__)

#: The file an image folder may hold to order its images and give their times.
TIMESTAMPS_FILE = "timestamps.txt"
#: Times a ``timestamps.txt`` may give [s]: what 64-bit nanoseconds hold.
MAX_SECONDS = 9_223_372_036
#: The image files a folder's session is made of.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def natural_key(name: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key ordering digit runs by value: ``img2`` before ``img10``."""
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"(\d+)", name) if part
    )


class ImageFolderSession(InputSession):
    """The images of the folder ``path`` chosen by ``options``, as session ``session``.

    Raises :class:`DatasetError` for a folder without images, a malformed
    ``timestamps.txt`` (naming the line: not ``NAME SECONDS``, a time that is not a finite
    number, a name listed twice, a file that is missing, times that are not increasing once
    sorted... ), or a first image that cannot be read.
    """

    kind: InputKind = "images"

    def __init__(self, path: Path, session: int, options: InputOptions):
        listed = _listed(path)
        if listed is None:
            images = sorted(
                (p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
                key=lambda p: natural_key(p.name),
            )
            if not images:
                raise DatasetError(
                    f"{path}: no images (PNG or JPEG files) and no {TIMESTAMPS_FILE}; an input "
                    "folder holds one session's images"
                )
            self._files = images
            self._stamps: list[int | None] = [None] * len(images)
        else:
            self._files = [file for file, _ in listed]
            self._stamps = [stamp for _, stamp in listed]
        numbers = options.chosen(len(self._files), str(path))
        header = read_header(self._files[numbers[0]])
        super().__init__(path, session, numbers, (header.width, header.height))

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        from gtslam.driver import SourceFrame

        for number in self.numbers[start:]:
            file = self._files[number]

            def load(file: Path = file) -> NDArray[np.uint8]:
                return load_image(file, self.image_size, None, f" (in input {self.path})")

            yield SourceFrame(load, None, self._stamps[number], (self.session, number))


def _listed(folder: Path) -> list[tuple[Path, int | None]] | None:
    """The images ``timestamps.txt`` lists with their times [ns], in time order; ``None``
    without the file."""
    listing = folder / TIMESTAMPS_FILE
    if not listing.exists():
        return None
    try:
        text = listing.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DatasetError(f"{listing}: cannot read ({error})") from None
    entries: dict[str, tuple[int, int]] = {}
    for line_number, line in enumerate(text.splitlines(), 1):
        content = line.split("#", 1)[0].strip()
        if not content:
            continue
        where = f"{listing}:{line_number}"
        parts = content.rsplit(None, 1)
        if len(parts) != 2:
            raise DatasetError(f"{where}: expected 'NAME SECONDS', got {printable(content)!r}")
        name, seconds_text = parts
        try:
            seconds = Decimal(seconds_text)
        except InvalidOperation:
            seconds = Decimal("nan")
        if not seconds.is_finite():
            raise DatasetError(
                f"{where}: the time {printable(seconds_text)!r} is not a finite number of seconds"
            )
        if not 0 <= seconds < MAX_SECONDS:
            raise DatasetError(
                f"{where}: the time {printable(seconds_text)!r} is not in 0..{MAX_SECONDS} s "
                "(nanoseconds since an epoch, as ROS stamps are)"
            )
        if name in entries:
            raise DatasetError(
                f"{where}: {printable(name)} is listed twice (first at line {entries[name][1]})"
            )
        if Path(name).name != name:
            raise DatasetError(
                f"{where}: {printable(name)!r} is not a file name in the folder (no paths)"
            )
        if not (folder / name).is_file():
            raise DatasetError(f"{where}: {printable(name)} is not a file in {folder}")
        entries[name] = (int((seconds * 1_000_000_000).to_integral_value()), line_number)
    if not entries:
        raise DatasetError(f"{listing}: lists no image")
    ordered = sorted(entries.items(), key=lambda item: item[1][0])
    times = [stamp for _, (stamp, _) in ordered]
    if len(set(times)) != len(times):
        twice = next(t for t in times if times.count(t) > 1)
        raise DatasetError(f"{listing}: two images have the same time {tum_time(twice)} s")
    unlisted = sum(
        1 for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.name not in entries
    )
    if unlisted:
        log.info("%s: %d images not listed in %s are not used", folder, unlisted, TIMESTAMPS_FILE)
    return [(folder / name, stamp) for name, (stamp, _) in ordered]
