"""Where independent runs execute: in this process, in a pool of local worker processes, or as
Ray tasks on a local or existing Ray cluster (``gtslam[cluster]``, imported only when asked).

Every executor takes a top-level function and named argument tuples and yields
``(name, result)`` as each task finishes, in completion order; a task's exception is raised
from the iteration. ``gtslam evaluate`` and ``gtslam sweep`` share them (docs/method.md §14).
"""

from __future__ import annotations

import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from gtslam.errors import ConfigError

__all__ = [
    "EXECUTOR_KINDS",
    "Executor",
    "LocalExecutor",
    "RayExecutor",
    "WorkerLostError",
    "parse_executor",
]

#: The ``--executor`` forms: ``local``, ``ray`` (a Ray cluster started on this machine) and
#: ``ray=ADDRESS`` (an existing cluster: ``HOST:PORT`` of its head, or ``ray://HOST:PORT``).
EXECUTOR_KINDS = ("local", "ray", "ray=ADDRESS")

Task = tuple[Any, ...]


class WorkerLostError(RuntimeError):
    """A task's worker process or Ray worker died while running it (a crash, or killed for
    memory): the task did not raise, it never finished."""


class Executor(ABC):
    """Runs ``function(*task)`` for each named task and yields ``(name, result)`` as each one
    finishes.

    With ``failures`` a task that raises, or whose worker dies (:class:`WorkerLostError`), yields
    ``(name, exception)`` and the others go on; without, the exception is raised."""

    @property
    @abstractmethod
    def capacity(self) -> int:
        """How many tasks run at once."""

    @abstractmethod
    def run(
        self, function: Callable[..., Any], tasks: Mapping[str, Task], failures: bool = False
    ) -> Iterator[tuple[str, Any]]:
        """Yield ``(name, function(*task))`` in completion order."""


@dataclass(frozen=True, slots=True)
class LocalExecutor(Executor):
    """``workers`` processes on this machine (spawned, so no OpenCV or GTSAM state is forked);
    one worker runs the tasks in this process, in order, unless ``isolated`` (then in one
    spawned process too: a task that sets its threads, as a sweep's run does, gets a fresh
    process to set them in).

    When a worker dies the pool breaks: the tasks not finished run again one at a time, so the
    one that kills its worker is found (:class:`WorkerLostError`), then the pool goes on at full
    size."""

    workers: int = 1
    isolated: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"workers must be a positive integer, got {self.workers!r}")

    @property
    def capacity(self) -> int:
        return self.workers

    def run(
        self, function: Callable[..., Any], tasks: Mapping[str, Task], failures: bool = False
    ) -> Iterator[tuple[str, Any]]:
        if self.workers == 1 and not self.isolated:
            for name, task in tasks.items():
                yield name, _called(function, task, failures)
            return
        left = dict(tasks)
        workers = self.workers
        while left:
            try:
                for name, result in _pool(function, left, workers, failures):
                    del left[name]
                    yield name, result
            except BrokenProcessPool:
                if workers > 1:  # find the culprit one task at a time
                    workers = 1
                    continue
                name = next(iter(left))  # the only task in flight
                del left[name]
                lost = WorkerLostError(
                    f"the worker process running {name} died (a crash, or memory)"
                )
                if not failures:
                    raise lost from None
                yield name, lost
                workers = self.workers


def _called(function: Callable[..., Any], task: Task, failures: bool) -> Any:
    if not failures:
        return function(*task)
    try:
        return function(*task)
    except Exception as error:  # reported to the caller, who asked for it
        return error


def _pool(
    function: Callable[..., Any], tasks: Mapping[str, Task], workers: int, failures: bool
) -> Iterator[tuple[str, Any]]:
    """``tasks`` on a fresh pool of ``workers`` spawned processes, in completion order; a
    :class:`BrokenProcessPool` when a worker dies. Leaving early (an error, Ctrl-C) cancels
    the queued tasks without waiting for the running ones."""
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    futures = {pool.submit(function, *task): name for name, task in tasks.items()}
    try:
        for future in as_completed(futures):
            error = future.exception()
            if isinstance(error, BrokenProcessPool):
                raise error
            if error is not None and not failures:
                raise error
            yield futures[future], error if error is not None else future.result()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


@dataclass(frozen=True, slots=True)
class RayExecutor(Executor):
    """One Ray task per run, each reserving ``num_cpus`` CPUs, on the cluster at ``address``
    (``None``: a Ray instance started on this machine with all its cores). Every node needs
    gtslam installed (the same version) and the datasets' paths."""

    address: str | None = None
    num_cpus: float = 1.0

    def __post_init__(self) -> None:
        if not (isinstance(self.num_cpus, int | float) and self.num_cpus > 0):
            raise ValueError(f"num_cpus must be positive, got {self.num_cpus!r}")

    @property
    def capacity(self) -> int:
        ray = _ray()
        self._connect(ray)
        cpus = ray.cluster_resources().get("CPU", 1.0)
        return max(1, int(cpus // self.num_cpus))

    def _connect(self, ray: Any) -> None:
        if ray.is_initialized():
            return
        common = {"include_dashboard": False, "log_to_driver": False, "logging_level": "WARNING"}
        if self.address is None:
            # "local": a new instance even where one started by `ray start` runs.
            ray.init(address="local", num_cpus=os.cpu_count(), **common)
        else:
            try:
                ray.init(address=self.address, **common)
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise ConnectionError(
                    f"cannot reach the Ray cluster at {self.address} ({error}); start one with "
                    "'ray start --head' and pass its address as --executor ray=HOST:PORT"
                ) from error

    def _check_fits(self, ray: Any) -> None:
        """Refuse tasks no node could ever run (Ray would wait for them forever)."""
        largest = max(
            (node["Resources"].get("CPU", 0.0) for node in ray.nodes() if node["Alive"]),
            default=0.0,
        )
        if largest < self.num_cpus:
            raise ConfigError(
                f"each run asks for {self.num_cpus:g} CPUs but the largest node of the Ray "
                f"cluster has {largest:g}; lower cpus_per_run"
            )

    def run(
        self, function: Callable[..., Any], tasks: Mapping[str, Task], failures: bool = False
    ) -> Iterator[tuple[str, Any]]:
        ray = _ray()
        self._connect(ray)
        self._check_fits(ray)
        remote = ray.remote(num_cpus=self.num_cpus, max_retries=0)(function)
        pending = {remote.remote(*task): name for name, task in tasks.items()}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    name = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as error:
                        result = error.as_instanceof_cause()
                    except ray.exceptions.RayError as error:  # the worker or its node died
                        result = WorkerLostError(f"the Ray worker running {name} died: {error}")
                    if isinstance(result, BaseException) and not failures:
                        raise result
                    yield name, result
        finally:
            for ref in pending:
                ray.cancel(ref)


def _ray() -> Any:
    """The ``ray`` module, or a :class:`ConfigError` saying to install the extra."""
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray executor needs Ray: pip install 'gtslam[cluster]'") from None
    return ray


def parse_executor(
    text: str, workers: int = 1, num_cpus: float = 1.0, isolated: bool = False
) -> Executor:
    """The executor named ``text`` (one of :data:`EXECUTOR_KINDS`): ``local`` with ``workers``
    processes (``isolated`` as :class:`LocalExecutor`'s), or Ray tasks of ``num_cpus`` CPUs
    each.

    Raises
    ------
    ValueError
        ``text`` is none of the forms, or ``ray=`` has no address.
    """
    if text == "local":
        return LocalExecutor(workers, isolated)
    if text == "ray":
        return RayExecutor(None, num_cpus)
    if text.startswith("ray="):
        address = text.removeprefix("ray=").strip()
        if not address:
            raise ValueError("--executor ray= needs the cluster's address: ray=HOST:PORT")
        return RayExecutor(address, num_cpus)
    raise ValueError(f"unknown executor {text!r}; choose local, ray or ray=HOST:PORT")
