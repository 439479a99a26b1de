"""Download the authors' real dataset from the Hugging Face Hub: :func:`fetch_dataset`.

The dataset's file layout on the Hub is not known in advance, so the download runs in two
steps: first the small layout files (path files, camera files, vocabulary) wherever they lie
in the repository, then exactly the images that the path files list. Both steps go through
``huggingface_hub.snapshot_download`` into the destination directory, which resumes an
interrupted download and works offline once everything is there.
"""

from __future__ import annotations

import glob
import logging
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

from gtslam.dataset import Dataset, StrPath
from gtslam.errors import DatasetError, FetchError
from gtslam.layout import PATH_FILE, find_path_files, read_path_file, select_sessions

__all__ = ["DATASET_REVISION", "REPO_ID", "fetch_dataset", "find_dataset_root"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: The paper's dataset on the Hugging Face Hub (a dataset repository).
REPO_ID = "khartrise/multi-session-ground-texture-data"

#: The revision fetched by default. A branch until the dataset's commit is known: pin the
#: 40-hex commit hash here then, so that every fetch gets the same bytes.
DATASET_REVISION = "main"

#: The small files fetched first, at any depth (``*`` crosses ``/``), to locate the dataset.
LAYOUT_PATTERNS = ("*path*_meters.txt", "*camera_matrix.txt", "*camera_pose.txt", "*vocabulary.bow")

#: Where the Hub's bookkeeping (revision refs, tree listings, partial files) lives in ``dest``.
CACHE_DIR = Path(".cache") / "huggingface"


def fetch_dataset(
    dest: StrPath,
    revision: str = DATASET_REVISION,
    endpoint: str | None = None,
    sessions: Collection[int] | None = None,
    progress: bool = True,
) -> Dataset:
    """Download the paper's dataset into ``dest`` and return it opened.

    Parameters
    ----------
    dest
        The download directory; the dataset ends up in it or in a subdirectory of it
        (``Dataset.root`` of the result), laid out as in the repository. Rerunning resumes an
        interrupted download and, with everything present, works offline.
    revision
        A branch, tag or 40-hex commit of the dataset repository.
    endpoint
        The Hub URL (default: ``HF_ENDPOINT`` or https://huggingface.co).
    sessions
        Session numbers to download (default: all); the path and camera files always come.
    progress
        Show progress bars on stderr.

    Raises
    ------
    FetchError
        If the Hub cannot be reached and ``dest`` lacks the files, or it refuses the request
        (unknown repository or revision, no access).
    DatasetError
        If the downloaded files are not a dataset in the authors' layout.
    """
    if sessions is not None and not sessions:
        raise ValueError("sessions must name at least one session (None: all)")
    dest = Path(dest).resolve()
    download = _Download(dest, revision, endpoint, progress)
    download.fetch(LAYOUT_PATTERNS, "the path and camera files")
    root = find_dataset_root(dest, download.describe_repository())
    try:
        images = _listed_images(root, dest, sessions)
        download.fetch([glob.escape(image) for image in images], f"{len(images)} images")
        dataset = Dataset.open(root, sessions=sessions)
    except DatasetError as error:
        raise DatasetError(
            f"Downloaded {download.what} to {dest}, but it is not a dataset in the layout gtslam "
            f"reads (docs/method.md §1): {error}"
        ) from error
    log.info("dataset ready in %s", dataset.root)
    return dataset


def find_dataset_root(dest: Path, contents: str = "") -> Path:
    """The directory under ``dest`` holding the path files (``dest`` itself or below it).

    Raises :class:`DatasetError` if no directory or more than one holds path files;
    ``contents`` describes what was found instead, for the message.
    """
    roots = sorted(
        {
            file.parent
            for file in dest.rglob("path*_meters.txt")
            if PATH_FILE.fullmatch(file.name)
            and CACHE_DIR.parts[0] not in file.relative_to(dest).parts
        }
    )
    if len(roots) == 1:
        return roots[0]
    if not roots:
        raise DatasetError(
            f"{dest}: no session path file (path{{K}}_meters.txt) was downloaded, so the "
            "repository is not in the authors' layout (docs/method.md §1) gtslam reads"
            + (f"; {contents}" if contents else "")
        )
    raise DatasetError(
        f"{dest}: several directories hold session path files ("
        + ", ".join(str(r.relative_to(dest)) for r in roots)
        + "); open the one you want with gtslam.Dataset.open"
    )


def _listed_images(root: Path, dest: Path, sessions: Collection[int] | None) -> list[str]:
    """The repository paths of the images listed by the chosen sessions' path files."""
    images = set()
    for path_file in select_sessions(root, find_path_files(root), sessions).values():
        for entry in read_path_file(path_file):
            image = (root / entry.image).resolve()
            if image.is_relative_to(dest):
                images.add(image.relative_to(dest).as_posix())
    return sorted(images)


class _Download:
    """``snapshot_download`` of the dataset repository into ``dest``, with errors translated."""

    def __init__(self, dest: Path, revision: str, endpoint: str | None, progress: bool) -> None:
        from huggingface_hub import constants

        self.dest = dest
        self.revision = revision
        self.endpoint = endpoint
        self.progress = progress
        self.what = f"{REPO_ID} (revision {revision})"
        self.server = endpoint or constants.ENDPOINT

    def fetch(self, patterns: Sequence[str], what: str) -> None:
        """Download the repository files matching ``patterns`` (fnmatch, ``*`` crosses ``/``)."""
        import httpx2
        from huggingface_hub import snapshot_download
        from huggingface_hub.errors import (
            HfHubHTTPError,
            IncompleteSnapshotError,
            LocalEntryNotFoundError,
            OfflineModeIsEnabled,
            RepositoryNotFoundError,
            RevisionNotFoundError,
            XetDownloadError,
        )

        log.info("fetching %s of %s from %s into %s", what, self.what, self.server, self.dest)
        try:
            snapshot_download(
                REPO_ID,
                repo_type="dataset",
                revision=self.revision,
                cache_dir=self.dest / CACHE_DIR / "hub",
                local_dir=self.dest,
                endpoint=self.endpoint,
                allow_patterns=list(patterns),
                tqdm_class=None if self.progress else _silent_tqdm(),
            )
        except RevisionNotFoundError as error:
            raise FetchError(
                f"The Hub at {self.server} has no revision {self.revision!r} of {REPO_ID} "
                f"({_cause(error)}); pass an existing branch, tag or 40-hex commit as the "
                "revision (--revision)."
            ) from error
        except RepositoryNotFoundError as error:
            raise FetchError(
                f"The Hub at {self.server} has no dataset {REPO_ID} or refuses access to it "
                f"({_cause(error)}); check the endpoint, and if the dataset has become gated, "
                "log in with `hf auth login` and accept its terms on the dataset's page."
            ) from error
        except IncompleteSnapshotError as error:
            raise FetchError(
                f"Cannot reach the Hub at {self.server} ({_cause(error)}) and {self.dest} holds "
                f"an incomplete download of {self.what}. Rerun the same command with network "
                "access: finished files are kept and the download resumes."
            ) from error
        except (
            LocalEntryNotFoundError,
            HfHubHTTPError,
            httpx2.HTTPError,
            OfflineModeIsEnabled,
            XetDownloadError,
        ) as error:
            raise FetchError(
                f"Cannot download {what} of {self.what} from {self.server} into {self.dest}: "
                f"{_cause(error)}. Check the network connection (behind a proxy set HTTPS_PROXY; "
                "for a mirror pass its URL as the endpoint, --endpoint, or set HF_ENDPOINT), "
                "then rerun the same command: finished files are kept and the download "
                "resumes. To work without the real data, `gtslam fetch DEST --synthetic` writes "
                "the paper-preset synthetic dataset instead."
            ) from error

    def describe_repository(self) -> str:
        """What the repository holds, from the tree listing cached by the last download."""
        from huggingface_hub import get_cached_repo_tree
        from huggingface_hub.errors import CachedRepoTreeNotFoundError

        try:
            files = get_cached_repo_tree(
                REPO_ID,
                repo_type="dataset",
                revision=self.revision,
                cache_dir=self.dest / CACHE_DIR / "hub",
                local_dir=self.dest,
            )
        except CachedRepoTreeNotFoundError:
            return ""
        names = sorted(file.path for file in files)
        shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
        return f"the repository holds {len(names)} files: {shown or 'none'}"


def _cause(error: BaseException) -> str:
    """The innermost cause of ``error`` as one line: ``Type: first line of message``."""
    while error.__cause__ is not None:
        error = error.__cause__
    lines = str(error).strip().splitlines()
    return f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__


def _silent_tqdm() -> Any:
    """A huggingface_hub progress-bar class that never draws."""
    from huggingface_hub.utils.tqdm import tqdm

    class SilentTqdm(tqdm):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            kwargs["disable"] = True
            super().__init__(*args, **kwargs)  # type: ignore[no-untyped-call, unused-ignore]

    return SilentTqdm
