"""A sweep's specification, ``SPEC.toml`` (docs/method.md §14), and the runs it expands to.

Top-level keys (every one but a source optional)::

    presets = ["small-printed"]         # synthetic presets, rendered where each run executes
    seeds = [0, 1, 2]                   # the presets' seeds (default [0])
    datasets = ["data/floor"]           # real datasets (relative to this file), seen by every node
    methods = ["original-single", "kld"]   # or "all" (default ["kld"])
    profiles = ["paper"]                # default ["default"]
    vocabulary = "words.bow"            # sent with every run (default: the dataset's, or trained)
    cpus_per_run = 1                    # 1: one core (no lookahead, one OpenCV thread)

    [set]                               # any dotted configuration key: a list is swept,
    loop.max_log10_lambda = [-4.0, -3.5, -3.0]   # a single value is fixed
    "session.priors" = "first"

    [sample]                            # a seeded random sample of the cross product
    size = 20
    seed = 0
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from gtslam.config import PROFILES, Config, read_toml
from gtslam.dataset import Dataset
from gtslam.errors import ConfigError, DatasetError, GtslamError
from gtslam.methods import METHODS
from gtslam.place import Vocabulary

__all__ = ["SOURCE_COLUMNS", "RunSpec", "SweepSpec", "read_spec"]

#: The columns naming a run's data, method and profile, before its ``[set]`` keys.
SOURCE_COLUMNS = ("dataset", "preset", "seed", "method", "profile")
_KEYS = ("presets", "seeds", "datasets", "methods", "profiles", "vocabulary", "cpus_per_run")
_TABLES = ("set", "sample")

Value = bool | int | float | str | tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a sweep: a real ``dataset`` (absolute path) or a synthetic ``preset`` with
    its ``seed``, the ``method`` in ``profile``, and ``overrides`` (dotted key, value)."""

    dataset: str | None
    preset: str | None
    seed: int | None
    method: str
    profile: str
    overrides: tuple[tuple[str, Value], ...] = ()

    def values(self) -> dict[str, Any]:
        """The run's swept values by column (a tuple value as a JSON list)."""
        row: dict[str, Any] = {
            "dataset": self.dataset,
            "preset": self.preset,
            "seed": self.seed,
            "method": self.method,
            "profile": self.profile,
        }
        for key, value in self.overrides:
            row[key] = json.dumps(list(value)) if isinstance(value, tuple) else value
        return row

    @property
    def name(self) -> str:
        """A readable, stable name: the source, method and profile, then a hash of every
        value (the run's folder under ``OUT/runs``)."""
        digest = hashlib.sha256(json.dumps(self.values(), sort_keys=True).encode()).hexdigest()
        source = f"{self.preset}-s{self.seed}" if self.preset else Path(self.dataset or "data").name
        return f"{source}-{self.method}-{self.profile}-{digest[:10]}"

    def config(self) -> Config:
        """The run's configuration: the profile's for the method, with the overrides."""
        base = Config.for_profile(self.profile, self.method)
        return Config.from_dict(_nested(self.overrides), base) if self.overrides else base


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """A parsed ``SPEC.toml``: the sources, methods, profiles, the ``[set]`` grid in file
    order, the ``[sample]`` and the per-run settings (:func:`read_spec`); ``source`` is the
    file's path and ``text`` its content."""

    source: str
    text: str
    presets: tuple[str, ...]
    seeds: tuple[int, ...]
    datasets: tuple[str, ...]
    methods: tuple[str, ...]
    profiles: tuple[str, ...]
    grid: tuple[tuple[str, tuple[Value, ...]], ...]
    sample_size: int | None = None
    sample_seed: int = 0
    vocabulary: bytes | None = None
    cpus_per_run: int = 1

    def runs(self) -> list[RunSpec]:
        """Every run: the cross product of sources × methods × profiles × the grid, in that
        order, or a seeded sample of ``sample_size`` of them (in the same order)."""
        sources: list[tuple[str | None, str | None, int | None]]
        sources = [(None, p, s) for p in self.presets for s in self.seeds]
        sources += [(d, None, None) for d in self.datasets]
        keys = [key for key, _ in self.grid]
        runs = [
            RunSpec(*source, method, profile, tuple(zip(keys, values, strict=True)))
            for source in sources
            for method in self.methods
            for profile in self.profiles
            for values in itertools.product(*(v for _, v in self.grid))
        ]
        if self.sample_size is None or self.sample_size >= len(runs):
            return runs
        chosen = random.Random(self.sample_seed).sample(range(len(runs)), self.sample_size)
        return [runs[i] for i in sorted(chosen)]

    def swept(self) -> list[str]:
        """The columns that take more than one value (the figures' parameters)."""
        counts = {
            "dataset": len(self.datasets),
            "preset": len(self.presets),
            "seed": len(self.seeds) if self.presets else 0,
            "method": len(self.methods),
            "profile": len(self.profiles),
        }
        counts.update((key, len(values)) for key, values in self.grid)
        return [key for key, count in counts.items() if count > 1]


def read_spec(path: str | Path) -> SweepSpec:
    """Read and check the sweep in ``path``: every key, value and source, every override on
    every method and profile, before any run starts.

    Raises
    ------
    ConfigError
        The file cannot be read or is not TOML; an unknown key or configuration key; a value
        of the wrong type; an empty grid; a missing dataset or vocabulary (the message names
        the file and the key).
    """
    path = Path(path)
    document = read_toml(path)
    try:
        return _spec(document, path)
    except (ConfigError, DatasetError) as error:
        raise ConfigError(f"{path}: {error}") from None


def _spec(document: Mapping[str, Any], path: Path) -> SweepSpec:
    from gtslam.synthetic import PRESETS

    for key, value in document.items():
        if key not in _KEYS + _TABLES:
            raise ConfigError(f"unknown key {key!r}; a sweep has {', '.join(_KEYS + _TABLES)}")
        if key in _TABLES and not isinstance(value, dict):
            raise ConfigError(f"{key} must be a table, got {value!r}")
    presets = _names(document, "presets", tuple(PRESETS), ())
    if "seeds" in document and not presets:
        raise ConfigError("seeds render synthetic presets, and no presets are given")
    seeds = _integers(document, "seeds", (0,))
    datasets = tuple(_dataset(path.parent / d) for d in _strings(document, "datasets", ()))
    if not presets and not datasets:
        raise ConfigError("empty grid: give presets = [...] or datasets = [...]")
    methods = (
        tuple(METHODS)
        if document.get("methods") == "all"
        else _names(document, "methods", tuple(METHODS), ("kld",))
    )
    profiles = _names(document, "profiles", PROFILES, ("default",))
    grid = tuple(_grid(document.get("set", {})))
    for method, profile in itertools.product(methods, profiles):
        for key, values in grid:
            for value in values:
                try:
                    RunSpec(None, None, None, method, profile, ((key, value),)).config()
                except ConfigError as error:
                    raise ConfigError(f"set.{key} = {_shown(value)}: {error}") from None
    sample = document.get("sample", {})
    for key in sample:
        if key not in ("size", "seed"):
            raise ConfigError(f"unknown key sample.{key}; a sample has size and seed")
    vocabulary = document.get("vocabulary")
    if vocabulary is not None:
        if not isinstance(vocabulary, str):
            raise ConfigError(f"vocabulary must be a file name, got {vocabulary!r}")
        try:
            vocabulary = Vocabulary.load(path.parent / vocabulary).to_bytes()
        except OSError as error:
            raise ConfigError(
                f"vocabulary: cannot read {error.filename} ({error.strerror})"
            ) from None
        except (GtslamError, ValueError) as error:
            raise ConfigError(f"vocabulary: {error}") from None
    return SweepSpec(
        str(path),
        path.read_text(encoding="utf-8"),
        presets,
        seeds,
        datasets,
        methods,
        profiles,
        grid,
        _count(sample, "size", None),
        _count(sample, "seed", 0, minimum=0) or 0,
        vocabulary,
        _count(document, "cpus_per_run", 1) or 1,
    )


def _list(document: Mapping[str, Any], key: str) -> list[Any] | None:
    value = document.get(key)
    if value is None:
        return None
    if not isinstance(value, list):
        raise ConfigError(f"{key} must be a list, got {_shown(value)}")
    if not value:
        raise ConfigError(f"empty grid: {key} = []")
    if len(set(map(_shown, value))) != len(value):
        raise ConfigError(f"{key} repeats a value: {_shown(value)}")
    return value


def _strings(document: Mapping[str, Any], key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    items = _list(document, key)
    if items is None:
        return default
    wrong = [item for item in items if not isinstance(item, str)]
    if wrong:
        raise ConfigError(f"{key} must be a list of names, got {_shown(wrong[0])}")
    return tuple(items)


def _names(
    document: Mapping[str, Any], key: str, known: tuple[str, ...], default: tuple[str, ...]
) -> tuple[str, ...]:
    names = _strings(document, key, default)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ConfigError(f"unknown {key} {', '.join(unknown)}; choose from {', '.join(known)}")
    return names


def _integers(document: Mapping[str, Any], key: str, default: tuple[int, ...]) -> tuple[int, ...]:
    items = _list(document, key)
    if items is None:
        return default
    wrong = [i for i in items if isinstance(i, bool) or not isinstance(i, int) or i < 0]
    if wrong:
        raise ConfigError(f"{key} must be non-negative integers, got {_shown(wrong[0])}")
    return tuple(items)


def _count(table: Mapping[str, Any], key: str, default: int | None, minimum: int = 1) -> int | None:
    value = table.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{key} must be an integer >= {minimum}, got {_shown(value)}")
    return value


def _dataset(path: Path) -> str:
    """A dataset's absolute path, opened once: a missing or malformed one fails here."""
    try:
        Dataset.open(path)
    except DatasetError as error:
        raise ConfigError(f"datasets: {error}") from None
    return str(path.resolve())


def _grid(table: Mapping[str, Any]) -> Iterator[tuple[str, tuple[Value, ...]]]:
    """The ``[set]`` table's dotted keys with their values: a list is swept (for a key whose
    value is itself a list, a list of lists), anything else is one value."""
    defaults = Config.default()
    for key, value in _flat(table):
        section, _, name = key.partition(".")
        if key in ("method", "profile"):
            raise ConfigError(f"set.{key}: sweep {key}s with the top-level {key}s = [...]")
        known = getattr(defaults, section, None)
        if known is None or name not in {f.name for f in fields(known)}:
            raise ConfigError(f"unknown configuration key set.{key}")
        listed = isinstance(getattr(known, name), tuple)
        swept = isinstance(value, list) and (not listed or all(isinstance(v, list) for v in value))
        values = value if swept else [value]
        if not values:
            raise ConfigError(f"empty grid: set.{key} = []")
        yield key, tuple(tuple(v) if isinstance(v, list) else v for v in values)


def _flat(table: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``{"loop": {"a": 1}}`` and ``{"loop.a": 1}`` alike as ``("loop.a", 1)``."""
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flat(value, dotted + ".")
        else:
            yield dotted, value


def _nested(overrides: tuple[tuple[str, Value], ...]) -> dict[str, Any]:
    """Dotted overrides as the configuration document :meth:`Config.from_dict` reads."""
    document: dict[str, dict[str, Any]] = {}
    for key, value in overrides:
        section, _, name = key.partition(".")
        document.setdefault(section, {})[name] = list(value) if isinstance(value, tuple) else value
    return document


def _shown(value: object) -> str:
    """A value as the spec would write it."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return json.dumps(value, default=str)
