"""Shared pytest fixtures."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

if TYPE_CHECKING:
    from gtslam import Dataset, Vocabulary


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every test run sees the same random inputs."""
    return np.random.default_rng(20261212)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """The tiny synthetic preset (seed 0), rendered once per test session."""
    from gtslam.synthetic import generate_dataset

    return generate_dataset(
        tmp_path_factory.mktemp("tiny") / "data", "tiny", seed=0, progress=False
    )


@pytest.fixture(scope="session")
def vocabulary(tiny_dataset: Dataset) -> Vocabulary:
    """A vocabulary trained on the tiny preset's first session with the default ORB settings."""
    from gtslam import Config, Vocabulary
    from gtslam.features import extract_features

    orb = Config.default().orb
    return Vocabulary.train(
        [
            extract_features(f.image(), tiny_dataset.camera, orb).descriptors
            for f in tiny_dataset.sessions[0]
        ]
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "small: end-to-end SLAM runs on the small synthetic preset (about a minute)"
    )


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """The small synthetic preset (seed 0), rendered once per test session (about 25 s)."""
    from gtslam.synthetic import generate_dataset

    return generate_dataset(
        tmp_path_factory.mktemp("small") / "data", "small", seed=0, progress=False
    )


@pytest.fixture(scope="session")
def small_aliased_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """The small-aliased synthetic preset (seed 0: a floor that repeats), rendered once per
    test session (about 25 s)."""
    from gtslam.synthetic import generate_dataset

    return generate_dataset(
        tmp_path_factory.mktemp("small-aliased") / "data", "small-aliased", seed=0, progress=False
    )
