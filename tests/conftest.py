"""Shared pytest fixtures."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

if TYPE_CHECKING:
    from gtslam import Dataset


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
