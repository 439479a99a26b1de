"""Output folders that a gtslam command owns: written whole, replaced whole, never mixed.

A command (``gtslam run --out``, ``evaluate``, ``synth``, ``bench``, :meth:`Dataset.write`)
writes its files through an :class:`OutputFolder`:

- the target folder is checked before any work starts: it must be missing or empty, or, when
  a replacement was asked for (``--overwrite``), hold a previous output of the same command
  and nothing else. gtslam recognises its outputs by the manifest :data:`MANIFEST`, written
  last, which lists every file and folder the command wrote; a folder holding anything the
  manifest does not list (or no manifest) is refused even with ``--overwrite``;
- the files go to a new hidden folder beside the target, which takes the target's name only
  once everything, the manifest last, is written: an interrupted command leaves the previous
  output untouched (a replaced output is renamed aside, then deleted), and a failed one
  leaves nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

from gtslam._core import __version__
from gtslam.errors import OutputError
from gtslam.files import file_kind, new_file_mode, sync_folder

__all__ = ["MANIFEST", "OutputFolder", "read_manifest"]

#: The manifest a command writes last into its output folder.
MANIFEST = ".gtslam-output.json"


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of ``folder`` (``None`` when it has none, or an unreadable one)."""
    try:
        document = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(document, dict) or not isinstance(document.get("entries"), list):
        return None
    return document


def _entries(folder: Path) -> list[str]:
    """Every file and folder under ``folder`` but the manifest, as sorted relative paths."""
    found = []
    for directory, folders, files in os.walk(folder):
        base = Path(directory).relative_to(folder)
        found += [(base / name).as_posix() for name in (*folders, *files)]
    return sorted(entry for entry in found if entry != MANIFEST)


class OutputFolder:
    """The output folder ``path`` of ``command`` (see the module's documentation).

    Checks ``path`` when built; ``with`` it to get the new folder to write into, which takes
    the name ``path`` when the block ends without an error (and is deleted when it raises).

    Parameters
    ----------
    path
        The output folder.
    command
        The command that writes it (``"run"``, ``"evaluate"``, ...): only its own previous
        output is replaced.
    overwrite
        Replace a previous output of ``command`` in ``path``.
    hint
        How the caller asks for a replacement, for the message refusing a non-empty folder
        (``"--overwrite"`` on the command line, ``"overwrite=True"`` in Python; ``None``:
        the caller cannot).

    Raises
    ------
    OutputError
        ``path`` is not a folder, or holds files and ``overwrite`` is false, or holds files
        that are not a previous output of ``command``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        command: str,
        overwrite: bool,
        hint: str | None = "--overwrite",
    ) -> None:
        self.path = Path(path)
        self.command = command
        self._overwrite = overwrite
        self._hint = hint
        self._check()
        self._staging: Path | None = None

    def _check(self) -> bool:
        """Whether ``path`` holds a previous output to replace (else it is missing or empty)."""
        kind = file_kind(self.path)
        if kind is None:
            return False
        if kind != "a folder":
            raise OutputError(
                f"{self.path} is {'a file' if kind == 'file' else kind}, not a folder; choose "
                "a folder for the output"
            )
        present = _entries(self.path)
        manifest = read_manifest(self.path)
        if not present and manifest is None:
            return False
        if not self._overwrite:
            advice = (
                "choose an empty or new folder"
                if self._hint is None
                else f"pass {self._hint} to replace the {self.command} output in it, or choose "
                "another folder"
            )
            raise OutputError(f"{self.path} is not empty; {advice}")
        if manifest is None or manifest.get("command") != self.command:
            made = "" if manifest is None else f" (it holds a {manifest.get('command')} output)"
            raise OutputError(
                f"{self.path} is not an output of gtslam {self.command}{made}; gtslam "
                "replaces only its own outputs: remove the folder's files or choose another "
                "folder"
            )
        foreign = sorted(set(present) - set(manifest["entries"]))
        if foreign:
            shown = ", ".join(foreign[:5]) + (
                f" and {len(foreign) - 5} more" if foreign[5:] else ""
            )
            raise OutputError(
                f"{self.path} holds files gtslam {self.command} did not write ({shown}); "
                "gtslam replaces only its own outputs: move them away or choose another folder"
            )
        return True

    def __enter__(self) -> Path:
        parent = self.path.parent
        parent.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{self.path.name}.new."))
        return self._staging

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        staging, self._staging = self._staging, None
        assert staging is not None, "OutputFolder is entered once"
        if error is not None:
            shutil.rmtree(staging, ignore_errors=True)
            return
        manifest = {"gtslam": __version__, "command": self.command, "entries": _entries(staging)}
        (staging / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        os.chmod(staging, new_file_mode() | 0o111)
        try:
            replace = self._check()
        except OutputError as changed:
            raise OutputError(
                f"{changed} (it changed while gtslam {self.command} ran; the new output is in "
                f"{staging})"
            ) from None
        old = None
        if replace:
            old = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}.old."))
            os.replace(self.path, old)
        os.replace(staging, self.path)
        sync_folder(self.path.parent)
        if old is not None:
            shutil.rmtree(old)
