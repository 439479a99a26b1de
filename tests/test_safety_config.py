"""Configuration values are checked for ranges up front (issue 23, items 11 and 15): a value
that passes validation never crashes OpenCV, GTSAM or the Rust kernels nor exhausts memory,
and an unreadable configuration file is a clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gtslam import Config, ConfigError, Dataset
from gtslam.cli import main
from gtslam.features import OrbConfig, extract_features
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


@pytest.mark.parametrize(
    ("toml", "key", "reason"),
    [
        ("[orb]\nedge_threshold = 100000", "orb.edge_threshold", "memory"),
        ("[orb]\npatch_size = 100000", "orb.patch_size", "memory"),
        ("[orb]\nnfeatures = 1000000000", "orb.nfeatures", "memory"),
        ("[orb]\nnfeatures = 2147483648", "orb.nfeatures", "memory"),
        ("[orb]\nlevels = 100000", "orb.levels", "memory"),
        ("[orb]\nscale_factor = inf", "orb.scale_factor", "finite"),
        ("[orb]\nfast_threshold = 300", "orb.fast_threshold", "255"),
        ("[loop]\nmax_candidates = 9223372036854775807", "loop.max_candidates", "work"),
        ("[loop]\nmax_loops = 9223372036854775807", "loop.max_loops", "work"),
        ("[estimator]\nmax_iterations = 1000000000", "estimator.max_iterations", "work"),
        ("[backend]\nisam2_extra_updates = 1000000000", "backend.isam2_extra_updates", "work"),
        ("[backend]\nlm_max_iterations = 1000000000", "backend.lm_max_iterations", "work"),
        ("[backend]\nisam2_relinearize_skip = 4294967296", "backend.isam2_relinearize_skip", "32"),
        ("[vocabulary]\nk = 5000", "vocabulary.k", "training"),
        ("[vocabulary]\nlevels = 40", "vocabulary.levels", "training"),
        ("[vocabulary]\nseed = 18446744073709551616", "vocabulary.seed", "64-bit"),
    ],
)
def test_out_of_range_values_are_refused_with_the_reason(
    toml: str, key: str, reason: str, tmp_path: Path
) -> None:
    path = tmp_path / "config.toml"
    path.write_text(toml + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"{key} must .*{reason}"):
        Config.from_toml(path)


def test_a_pyramid_that_does_not_fit_the_image_is_refused(tiny_dataset: Dataset) -> None:
    image = tiny_dataset.sessions[0][0].image()
    for orb in (OrbConfig(levels=32, scale_factor=1.75), OrbConfig(levels=32, first_level=31)):
        with pytest.raises(ConfigError, match=r"orb\.(levels|first_level) .* 320x180"):
            extract_features(image, tiny_dataset.camera, orb)


_ORB_VALUES = {
    "nfeatures": st.integers(-10, 2**40),
    "scale_factor": st.floats(allow_nan=True, allow_infinity=True),
    "levels": st.integers(-2, 2**20),
    "edge_threshold": st.integers(-2, 2**20),
    "first_level": st.integers(-2, 40),
    "patch_size": st.integers(-2, 2**20),
    "fast_threshold": st.integers(-2, 2**12),
}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=st.fixed_dictionaries({}, optional=_ORB_VALUES))
def test_orb_settings_are_refused_or_run(values: dict[str, object], tiny_dataset: Dataset) -> None:
    """Any ORB setting either gets a ConfigError, or ORB runs on an image (no OpenCV error,
    no exhausted memory)."""
    try:
        orb = OrbConfig(**values)  # type: ignore[arg-type]
        features = extract_features(np.zeros((180, 320), np.uint8), tiny_dataset.camera, orb)
    except ConfigError:
        return
    assert len(features) == 0  # a black image has no corners


def test_a_config_file_that_is_not_utf8_is_a_config_error(
    tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "config.toml"
    path.write_bytes('method = "kld"\n# caf\xe9\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match=r"config\.toml: not UTF-8 text \(byte 20 is 0xe9\)"):
        Config.from_toml(path)
    argv = ["run", str(tiny_dataset.root), "--config", str(path), "--out", str(tmp_path / "o")]
    assert main(argv) == 1
    assert "not UTF-8 text" in caplog.text
    assert main([*argv[:3], str(tmp_path / "missing.toml"), *argv[4:]]) == 1
