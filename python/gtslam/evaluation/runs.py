"""Running the evaluated methods: one :func:`gtslam.runner.run_dataset` per configuration, in
worker processes when asked, each writing its directory as ``gtslam run`` does."""

from __future__ import annotations

import multiprocessing
import tomllib
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.place import Vocabulary
from gtslam.runner import dataset_vocabulary, run_dataset, write_outputs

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
    root: str, config_toml: str, vocabulary: str | None, out: str, allow_outside: bool = False
) -> None:
    """Run one configuration over the dataset in ``root`` and write its files to ``out``
    (a top-level function, so worker processes can run it)."""
    dataset = Dataset.open(root, allow_outside=allow_outside)
    config = Config.from_dict(tomllib.loads(config_toml))
    loaded = None if vocabulary is None else Vocabulary.load(vocabulary)
    result = run_dataset(dataset, config, loaded, progress=False)
    write_outputs(Path(out), result)


def run_all(
    dataset: Dataset,
    configs: Mapping[str, Config],
    vocabularies: Mapping[str, Path | None],
    out: Path,
    jobs: int = 1,
    progress: bool = True,
    allow_outside: bool = False,
) -> None:
    """Run every configuration into ``out/<name>``: in this process for ``jobs == 1``, else
    in ``jobs`` worker processes (spawned, so no OpenCV or GTSAM state is forked), which reopen
    the dataset (``allow_outside`` as :meth:`Dataset.open`)."""
    from tqdm import tqdm

    tasks = {
        name: (
            str(dataset.root),
            config.to_toml(),
            None if vocabularies[name] is None else str(vocabularies[name]),
            str(out / name),
            allow_outside,
        )
        for name, config in configs.items()
    }
    with tqdm(total=len(tasks), desc="runs", unit="run", disable=not progress) as bar:
        if jobs == 1:
            for name, task in tasks.items():
                bar.set_postfix_str(name)
                run_one(*task)
                bar.update()
            return
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            futures = {pool.submit(run_one, *task): name for name, task in tasks.items()}
            for future in as_completed(futures):
                future.result()
                bar.set_postfix_str(futures[future])
                bar.update()
