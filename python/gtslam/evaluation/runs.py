"""Running the evaluated methods: one :func:`gtslam.runner.run_dataset` per configuration, on
an executor (:mod:`gtslam.executors`), each written to its directory as ``gtslam run`` does."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.executors import Executor, LocalExecutor
from gtslam.place import Vocabulary
from gtslam.runner import dataset_vocabulary, output_files, run_dataset, write_files

__all__ = ["prepare_vocabularies", "run_all", "run_one"]


def prepare_vocabularies(
    dataset: Dataset, configs: Mapping[str, Config], out: Path, progress: bool = True
) -> dict[str, Path | None]:
    """The vocabulary file of each run: the dataset's ``vocabulary.bow``, or one trained per
    distinct ORB and vocabulary setting and saved in ``out`` (``None`` for ``odometry``, and
    when the first session cannot train one: the run trains its own once it can)."""
    files: dict[str, Path | None] = {}
    trained: dict[tuple[object, object], Path | None] = {}
    for name, config in configs.items():
        if not config.policy.closes_loops:
            files[name] = None
        elif dataset.vocabulary_path is not None:
            files[name] = dataset.vocabulary_path
        else:
            key = (config.orb, config.vocabulary)
            if key not in trained:
                path = out / f"vocabulary{len(trained) or ''}.bow"
                vocabulary = dataset_vocabulary(dataset, config, progress=progress)
                if vocabulary is not None:
                    vocabulary.save(path)
                trained[key] = None if vocabulary is None else path
            files[name] = trained[key]
    return files


def run_one(
    root: str, config_toml: str, vocabulary: bytes | None, allow_outside: bool = False
) -> dict[str, bytes]:
    """Run one configuration over the dataset in ``root`` and return its files
    (:func:`gtslam.runner.output_files`; a top-level function, so worker processes and Ray
    tasks can run it: the configuration and vocabulary travel with the task)."""
    dataset = Dataset.open(root, allow_outside=allow_outside)
    config = Config.from_dict(tomllib.loads(config_toml))
    loaded = None if vocabulary is None else Vocabulary.from_bytes(vocabulary)
    return output_files(run_dataset(dataset, config, loaded, progress=False))


def run_all(
    dataset: Dataset,
    configs: Mapping[str, Config],
    vocabularies: Mapping[str, Path | None],
    out: Path,
    executor: Executor | None = None,
    progress: bool = True,
    allow_outside: bool = False,
) -> None:
    """Run every configuration into ``out/<name>`` on ``executor`` (default: in this process,
    in order); workers reopen the dataset (``allow_outside`` as :meth:`Dataset.open`), whose
    path every worker must see."""
    from tqdm import tqdm

    tasks = {
        name: (
            str(dataset.root),
            config.to_toml(),
            _read(vocabularies[name]),
            allow_outside,
        )
        for name, config in configs.items()
    }
    executor = executor or LocalExecutor()
    with tqdm(total=len(tasks), desc="runs", unit="run", disable=not progress) as bar:
        for name, files in executor.run(run_one, tasks):
            write_files(out / name, files)
            bar.set_postfix_str(name)
            bar.update()


def _read(path: Path | None) -> bytes | None:
    return None if path is None else path.read_bytes()
