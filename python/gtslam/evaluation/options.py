"""What ``gtslam evaluate`` runs (:class:`EvaluationOptions`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from gtslam.config import PRIOR_MODES, PROFILES
from gtslam.executors import parse_executor
from gtslam.methods import METHODS

__all__ = ["EvaluationOptions"]


@dataclass(frozen=True, slots=True)
class EvaluationOptions:
    """What ``gtslam evaluate`` runs: ``methods`` in ``profiles``, on ``executor``
    (:func:`gtslam.executors.parse_executor`: ``local`` with ``jobs`` worker processes, ``ray``
    or ``ray=ADDRESS``),
    the timing profile of ``timing_methods`` (``None``: every evaluated method; empty: none)
    with ``timing_repeats`` instances per data point, the wear-map cell size [m], the
    runs' ``priors`` (:data:`gtslam.config.PriorMode`) and whether they use the dataset's
    ``wheel_odometry``."""

    methods: tuple[str, ...] = field(default_factory=lambda: tuple(METHODS))
    profiles: tuple[str, ...] = ("default",)
    jobs: int = 1
    executor: str = "local"
    timing_repeats: int = 1
    timing_methods: tuple[str, ...] | None = None
    wear_cell_m: float = 0.25
    progress: bool = True
    priors: str = "auto"
    wheel_odometry: bool = True

    def __post_init__(self) -> None:
        unknown = [m for m in (*self.methods, *(self.timing_methods or ())) if m not in METHODS]
        if unknown or not self.methods:
            raise ValueError(f"methods must be among {', '.join(METHODS)}, got {unknown}")
        if not self.profiles or any(p not in PROFILES for p in self.profiles):
            raise ValueError(f"profiles must be among {', '.join(PROFILES)}: {self.profiles}")
        if self.priors not in PRIOR_MODES:
            raise ValueError(f"priors must be among {', '.join(PRIOR_MODES)}: {self.priors!r}")
        if not self.wear_cell_m > 0:
            raise ValueError(f"wear_cell_m must be positive, got {self.wear_cell_m!r}")
        for name, value in (("jobs", self.jobs), ("timing_repeats", self.timing_repeats)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        parse_executor(self.executor, self.jobs)

    @property
    def serial(self) -> bool:
        """Whether the runs execute one after the other in this process."""
        return self.executor == "local" and self.jobs == 1
