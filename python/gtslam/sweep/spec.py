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
import json
import math
import os
import random
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from gtslam.config import PROFILES, Config, read_toml
from gtslam.dataset import Dataset
from gtslam.errors import ConfigError, DatasetError, GtslamError
from gtslam.methods import METHODS
from gtslam.place import Vocabulary

__all__ = ["MAX_RUNS", "SOURCE_COLUMNS", "RunSpec", "SweepSpec", "read_spec"]

#: The columns naming a run's data, method and profile, before its ``[set]`` keys.
SOURCE_COLUMNS = ("dataset", "preset", "seed", "method", "profile", "vocabulary")
_KEYS = ("presets", "seeds", "datasets", "methods", "profiles", "vocabulary", "cpus_per_run")
_TABLES = ("set", "sample")

Value = bool | int | float | str | tuple[Any, ...]

#: The most runs one sweep runs (a larger grid needs a ``[sample]``).
MAX_RUNS = 100_000
#: SQLite's integers are 64-bit.
_INT64 = (-(2**63), 2**63 - 1)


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
    #: The SHA-256 (hex, first 16) of the spec's vocabulary file, when it names one.
    vocabulary: str | None = None

    def values(self) -> dict[str, Any]:
        """The run's swept values by column (a tuple value as a JSON list)."""
        row: dict[str, Any] = {
            "dataset": self.dataset,
            "preset": self.preset,
            "seed": self.seed,
            "method": self.method,
            "profile": self.profile,
            "vocabulary": self.vocabulary,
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

    def sources(self) -> list[tuple[str | None, str | None, int | None]]:
        """``(dataset, preset, seed)`` of each source: the presets with each seed, then the
        datasets."""
        sources: list[tuple[str | None, str | None, int | None]]
        sources = [(None, p, s) for p in self.presets for s in self.seeds]
        return sources + [(d, None, None) for d in self.datasets]

    def size(self) -> int:
        """How many runs the whole cross product has."""
        axes = [len(self.sources()), len(self.methods), len(self.profiles)]
        return math.prod(axes + [len(values) for _, values in self.grid])

    def runs(self) -> list[RunSpec]:
        """Every run: the cross product of sources × methods × profiles × the grid, in that
        order, or a seeded sample of ``sample_size`` of them (in the same order, drawn without
        listing the whole product)."""
        size = self.size()
        if self.sample_size is None or self.sample_size >= size:
            return [self._run(i) for i in range(size)]
        chosen = random.Random(self.sample_seed).sample(range(size), self.sample_size)
        return [self._run(i) for i in sorted(chosen)]

    def _run(self, index: int) -> RunSpec:
        """The run at ``index`` of the cross product (the last axis varies fastest)."""
        axes: list[Sequence[Any]] = [self.sources(), self.methods, self.profiles]
        axes += [values for _, values in self.grid]
        picked = []
        for axis in reversed(axes):
            index, position = divmod(index, len(axis))
            picked.append(axis[position])
        source, method, profile, *values = reversed(picked)
        keys = [key for key, _ in self.grid]
        overrides = tuple(zip(keys, values, strict=True))
        digest = None if self.vocabulary is None else _digest(self.vocabulary)
        dataset, preset, seed = source
        return RunSpec(dataset, preset, seed, method, profile, overrides, digest)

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
        spec = _spec(document, path)
        _check_runs(spec)
    except (ConfigError, DatasetError) as error:
        raise ConfigError(f"{path}: {error}") from None
    return spec


def _check_runs(spec: SweepSpec) -> None:
    """Refuse a grid too large to run unsampled, and any run whose configuration is bad
    (values that are each right may still not go together)."""
    size = spec.size()
    if min(size, spec.sample_size or size) > MAX_RUNS:
        raise ConfigError(
            f"the grid has {size} runs, more than {MAX_RUNS}; take a [sample] of at most {MAX_RUNS}"
        )
    for run in spec.runs():
        try:
            run.config()
        except ConfigError as error:
            raise ConfigError(f"run {run.name}: {error}") from None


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
    if len(set(datasets)) != len(datasets):
        raise ConfigError(f"datasets names one folder twice: {_shown(list(datasets))}")
    if not presets and not datasets:
        raise ConfigError("empty grid: give presets = [...] or datasets = [...]")
    methods = (
        tuple(METHODS)
        if document.get("methods") == "all"
        else _names(document, "methods", tuple(METHODS), ("kld",))
    )
    profiles = _names(document, "profiles", PROFILES, ("default",))
    grid = tuple(_grid(document.get("set", {})))
    for method, profile in ((m, p) for m in methods for p in profiles):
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
    if sample and "size" not in sample:
        raise ConfigError("sample.size is missing: how many runs to draw")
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
        _count(sample, "size", 1) if "size" in sample else None,
        _count(sample, "seed", 0, minimum=0),
        vocabulary,
        _count(document, "cpus_per_run", 1),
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
    wrong = [i for i in items if _not_int64(i) or i < 0]
    if wrong:
        raise ConfigError(f"{key} must be integers from 0 to 2^63 - 1, got {_shown(wrong[0])}")
    return tuple(items)


def _count(table: Mapping[str, Any], key: str, default: int, minimum: int = 1) -> int:
    value = table.get(key, default)
    if _not_int64(value) or value < minimum:
        raise ConfigError(f"{key} must be an integer >= {minimum}, got {_shown(value)}")
    return int(value)


def _not_int64(value: object) -> bool:
    """Whether ``value`` is not an integer SQLite can store (booleans are not integers)."""
    return (
        isinstance(value, bool) or not isinstance(value, int) or not _INT64[0] <= value <= _INT64[1]
    )


def _dataset(path: Path) -> str:
    """A dataset's absolute path, opened once: a missing or malformed one fails here."""
    try:
        Dataset.open(path)
    except (DatasetError, OSError) as error:
        raise ConfigError(f"datasets: {error}") from None
    return os.path.normpath(path.absolute())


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
        if len({_shown(v) for v in values}) != len(values):
            raise ConfigError(f"set.{key} repeats a value: {_shown(values)}")
        if any(isinstance(v, int) and not isinstance(v, bool) and _not_int64(v) for v in values):
            raise ConfigError(f"set.{key}: integers must fit in 64 bits: {_shown(values)}")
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


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _shown(value: object) -> str:
    """A value as the spec would write it."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return json.dumps(value, default=str)
