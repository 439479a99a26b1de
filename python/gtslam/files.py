"""Files that gtslam writes or locks, made safely: nothing is followed, truncated or replaced
that gtslam did not create.

- :func:`write_file` writes a file whole or not at all: into a new temporary file beside it
  (created exclusively, with a random name, so a planted file or symbolic link is never
  written through), synced, then renamed over the target. A target that exists and is not a
  regular file (a symbolic link, a folder, a device) is refused, never replaced.
- :class:`FileLock` is an exclusive lock on a file itself, its device and inode, not on one of
  its names: every path to a file (symbolic links, hard links, ``..``) reaches the same lock,
  from this process or another, and the operating system releases it when its holder dies.
"""

from __future__ import annotations

import fcntl
import os
import stat
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from gtslam.errors import OutputError

__all__ = ["FileLock", "file_kind", "new_file_mode", "sync_folder", "write_file"]

Key = tuple[int, int]


def file_kind(path: Path) -> str | None:
    """What sits at ``path`` without following a symbolic link there: ``None`` for nothing,
    ``"file"`` for a regular file, else a description (``"a symbolic link"``, ``"a folder"``,
    ``"a device"``, ...)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    if stat.S_ISREG(mode):
        return "file"
    kinds = (
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISCHR, "a device"),
        (stat.S_ISBLK, "a device"),
        (stat.S_ISFIFO, "a pipe"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def sync_folder(folder: Path) -> None:
    """Make a rename or a new entry in ``folder`` durable."""
    descriptor = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def write_file(
    path: str | os.PathLike[str], content: bytes | Callable[[BinaryIO], None], what: str = "file"
) -> None:
    """Write ``content`` (bytes, or a function writing to a binary file) to ``path`` whole or
    not at all, replacing a regular file there.

    Raises
    ------
    OutputError
        ``path`` exists and is not a regular file (``what`` names it in the message).
    OSError
        The folder cannot be written.
    """
    target = Path(path)
    _check_replaceable(target, what)
    descriptor, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    temporary = Path(name)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            if isinstance(content, bytes):
                handle.write(content)
            else:
                content(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temporary, new_file_mode())
        _check_replaceable(target, what)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    sync_folder(target.parent)


def _check_replaceable(target: Path, what: str) -> None:
    kind = file_kind(target)
    if kind not in (None, "file"):
        raise OutputError(
            f"{target}: cannot write the {what} there: it is {kind}, and gtslam replaces only "
            "regular files"
        )


def new_file_mode() -> int:
    """The permissions a file created with ``open`` would get (``0o666`` less the umask);
    temporary files start private and get these before they take their name."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


class FileLock:
    """An exclusive lock on an existing regular file, whatever name reaches it.

    Build one with :meth:`acquire`; :meth:`release` when done (the operating system releases
    it if the process dies). Within one process too, one :class:`FileLock` at a time holds a
    file.

    The lock is a BSD ``flock`` on a descriptor of the file, which leaves the POSIX locks that
    SQLite takes on the same file alone. Closing any descriptor of a file drops every POSIX
    lock the process holds on it, so descriptors are kept open (reused for the same file) and
    closed only once their file is deleted.
    """

    _guard = threading.Lock()
    _descriptors: dict[Key, list[int]] = {}  # noqa: RUF012 (one table for the process)
    _held: set[Key] = set()  # noqa: RUF012

    def __init__(self, key: Key) -> None:
        self._key: Key | None = key

    @classmethod
    def acquire(cls, path: str | os.PathLike[str]) -> FileLock | None:
        """Lock the regular file at ``path`` (following symbolic links); ``None`` if another
        :class:`FileLock`, in this process or another, holds it.

        Raises
        ------
        OSError
            ``path`` does not exist or cannot be opened, or (``IsADirectoryError``) is not a
            regular file.
        """
        with cls._guard:
            cls._close_deleted()
            info = os.stat(path)
            if not stat.S_ISREG(info.st_mode):
                raise IsADirectoryError(f"{path} is not a regular file")
            key = (info.st_dev, info.st_ino)
            if key not in cls._descriptors:
                descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
                opened = os.fstat(descriptor)
                key = (opened.st_dev, opened.st_ino)  # the file opened, should a name move
                cls._descriptors.setdefault(key, []).append(descriptor)
            if key in cls._held:
                return None
            try:
                fcntl.flock(cls._descriptors[key][0], fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return None
            cls._held.add(key)
            return cls(key)

    @classmethod
    def _close_deleted(cls) -> None:
        """Close the descriptors of unlocked files that no longer have a name."""
        for key, descriptors in list(cls._descriptors.items()):
            if key not in cls._held and os.fstat(descriptors[0]).st_nlink == 0:
                for descriptor in descriptors:
                    os.close(descriptor)
                del cls._descriptors[key]

    def release(self) -> None:
        """Release the lock (nothing to do when already released)."""
        with self._guard:
            if self._key is None:
                return
            fcntl.flock(self._descriptors[self._key][0], fcntl.LOCK_UN)
            self._held.discard(self._key)
            self._key = None

    @classmethod
    def holder(cls, path: str | os.PathLike[str]) -> str:
        """The id of the process holding the lock of the file at ``path``, as text (``"?"``
        when it cannot be told: only Linux lists the holders of ``flock`` locks)."""
        info = os.stat(path)
        if (info.st_dev, info.st_ino) in cls._held:
            return str(os.getpid())
        device = f"{os.major(info.st_dev):02x}:{os.minor(info.st_dev):02x}:{info.st_ino}"
        try:
            lines = Path("/proc/locks").read_text(encoding="ascii").splitlines()
        except OSError:
            return "?"
        for line in lines:
            fields = line.split()
            if len(fields) > 5 and fields[1] == "FLOCK" and fields[5] == device:
                return fields[4]
        return "?"
