"""The synthetic scene of a long run: a preset's floor and camera, re-split into many sessions."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gtslam.synthetic.generate import Scene
from gtslam.synthetic.presets import PRESETS

__all__ = ["LongRunScenario"]


@dataclass(frozen=True, slots=True)
class LongRunScenario:
    """``frames`` frames in ``sessions`` equal sessions on the floor and camera of ``preset``.

    Tape coverage grows linearly from 0 in the first session to ``final_coverage`` in the last
    (the floor slowly changes); ``seed`` seeds everything, as for ``gtslam synth``.
    """

    frames: int = 10_000
    sessions: int = 20
    preset: str = "paper"
    final_coverage: float = 0.4
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("frames", "sessions"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.frames < 2 * self.sessions:
            raise ValueError(
                f"need at least two frames per session: {self.frames} frames, "
                f"{self.sessions} sessions"
            )
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if not 0.0 <= self.final_coverage < 1.0:
            raise ValueError(f"final_coverage must be in [0, 1), got {self.final_coverage!r}")

    def session_frames(self) -> tuple[int, ...]:
        """Frames per session (the remainder spread over the first sessions)."""
        base, extra = divmod(self.frames, self.sessions)
        return tuple(base + (k < extra) for k in range(self.sessions))

    def scene(self) -> Scene:
        """The scene, ready to render session by session."""
        coverage = np.linspace(0.0, self.final_coverage, self.sessions)
        preset = replace(
            PRESETS[self.preset],
            frames=self.session_frames(),
            coverage=tuple(float(c) for c in coverage),
        )
        return Scene(preset, self.seed)
