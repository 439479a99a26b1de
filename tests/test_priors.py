"""Sessions that find themselves (docs/method.md §10.4): ``--priors every|first|none|auto`` in
the driver, ``gtslam run`` and ``gtslam evaluate``, and the targets of ``first`` on ``small``
and on the aliased preset."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from gtslam.cli import main
from gtslam.config import Config
from gtslam.dataset import Dataset
from gtslam.driver import SourceFrame, dataset_sources, drive, prior_policy, resolve_priors
from gtslam.errors import ConfigError, DatasetError
from gtslam.metrics import located_fraction, position_rmse_m
from gtslam.place import Vocabulary
from gtslam.runner import dataset_vocabulary
from gtslam.slam import Slam


def _frame(session: int, truth: tuple[float, float, float] | None) -> SourceFrame:
    return SourceFrame(np.zeros((2, 2, 3), np.uint8), truth, None, (session, 0))


class _Source:
    """A session of two frames with or without ground truth."""

    def __init__(self, session: int, truth: tuple[float, float, float] | None) -> None:
        self.session, self._truth = session, truth

    def __len__(self) -> int:
        return 2

    def frames(self, start: int = 0) -> Iterator[SourceFrame]:
        for _ in range(start, 2):
            yield _frame(self.session, self._truth)


def test_each_mode_gives_the_priors_it_names() -> None:
    here = (1.0, 2.0, 0.5)
    every, first, none = (prior_policy(m, 3) for m in ("every", "first", "none"))  # type: ignore[arg-type]
    assert every(0, _frame(4, here)) == here
    assert every(1, _frame(4, here)) is None
    assert first(0, _frame(3, here)) == here
    assert first(0, _frame(4, here)) is None
    assert first(0, _frame(3, None)) == (0.0, 0.0, 0.0)  # no ground truth: the origin
    assert first(1, _frame(3, here)) is None
    assert none(0, _frame(3, here)) is None
    assert prior_policy("first", None)(0, _frame(3, here)) is None  # the map has frames


def test_every_needs_ground_truth_and_auto_falls_back_to_first() -> None:
    with pytest.raises(DatasetError, match=r"session 5 has none.*--priors first"):
        prior_policy("every", 5)(0, _frame(5, None))
    known, unknown = _Source(0, (0.0, 0.0, 0.0)), _Source(1, None)
    assert resolve_priors("auto", [known]) == "every"
    assert resolve_priors("auto", [known, unknown]) == "first"
    assert resolve_priors("none", [known]) == "none"
    with pytest.raises(ValueError, match="auto"):
        prior_policy("auto", 0)
    with pytest.raises(ConfigError, match=r"session\.priors"):
        Config.default().with_priors("sometimes")


def test_run_records_the_mode(tiny_dataset: Dataset, tmp_path: Path) -> None:
    for mode, recorded in (("auto", "every"), ("first", "first"), ("none", "none")):
        out = tmp_path / mode
        args = [
            "run",
            str(tiny_dataset.root),
            "--method",
            "kld",
            "--priors",
            mode,
            "--out",
            str(out),
            "--no-progress",
        ]
        assert main(args) == 0
        config = tomllib.loads((out / "config.toml").read_text("utf-8"))
        assert config["session"]["priors"] == recorded


@pytest.mark.parametrize("mode", ["every", "first", "none"])
def test_a_later_session_starts_floating_without_a_prior(
    tiny_dataset: Dataset, vocabulary: Vocabulary, mode: str
) -> None:
    slam = Slam(Config.default("kld"), tiny_dataset.camera, vocabulary)
    first, second = dataset_sources(tiny_dataset.sessions[:2])
    drive(slam, [first], mode, progress=False)
    start = slam.poses()[first.session][0]
    truth = tiny_dataset.sessions[0].poses()[0]
    # The map's first frame: at its ground truth, or the origin without any.
    np.testing.assert_allclose(start, (0.0, 0.0, 0.0) if mode == "none" else truth, atol=1e-6)
    policy = prior_policy(mode, None)  # type: ignore[arg-type]
    frame = next(iter(second.frames()))
    slam.new_session(second.session)
    slam.insert_frame(frame.load(), prior=policy(0, frame))
    assert np.isfinite(slam.poses()[second.session][0]).all() == (mode == "every")


def test_evaluate_says_when_it_aligned(tiny_dataset: Dataset, tmp_path: Path) -> None:
    out = tmp_path / "report"
    args = ["evaluate", str(tiny_dataset.root), "--methods", "kld", "--priors", "none"]
    assert main([*args, "--timing-methods", "none", "--out", str(out), "--no-progress"]) == 0
    assert "none (aligned: one SE(2))" in (out / "table.md").read_text("utf-8")
    assert json.loads((out / "metrics.json").read_text("utf-8"))["priors"] == {"kld": "none"}


def _first_only(dataset: Dataset) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    config = Config.default("kld")
    slam = Slam(config, dataset.camera, dataset_vocabulary(dataset, config, progress=False))
    drive(slam, dataset_sources(dataset.sessions), "first", progress=False)
    return slam.poses(), {s.session: s.poses() for s in dataset.sessions}


@pytest.mark.small
@pytest.mark.parametrize("name", ["small_dataset", "small_aliased_dataset"])
def test_first_places_every_session(name: str, request: pytest.FixtureRequest) -> None:
    final, truth = _first_only(request.getfixturevalue(name))
    for session, poses in final.items():
        assert np.isfinite(poses).all(axis=1).mean() > 0.9, session  # placed
    assert located_fraction(final, truth) >= 0.99
    assert position_rmse_m(final, truth) <= 0.02
