"""Configuration: profiles, TOML round trips, errors naming the key, CLI precedence."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import pytest
from gtslam.cli import build_parser
from gtslam.commands.run import PROFILE_CHOICES, resolve_config
from gtslam.config import PROFILES, Config
from gtslam.errors import ConfigError
from gtslam.methods import METHODS


def test_method_and_profile_lists_agree_with_the_cli() -> None:
    parser = build_parser()
    args = parser.parse_args(["run", "DATA", "--out", "OUT"])
    assert args.command == "run"
    run_parser = next(
        action
        for action in parser._subparsers._group_actions[0].choices["run"]._actions  # type: ignore[union-attr]
        if action.dest == "method"
    )
    assert tuple(run_parser.choices) == tuple(METHODS)
    assert set(PROFILE_CHOICES) == set(PROFILES)


def test_paper_profile_has_the_papers_parameters() -> None:
    config = Config.paper("kld")
    assert (config.matcher.ratio, config.loop.window_frames, config.loop.bow_min_score) == (
        0.5,
        30,
        0.1,
    )
    assert (config.loop.min_matches, config.loop.max_log10_lambda) == (4, 1.1)
    assert config.loop.max_candidates is None
    assert config.loop.loop_kernel == "none"
    assert (config.estimator.loss, config.estimator.c, config.estimator.sigma_m) == (
        "geman_mcclure",
        0.354,
        1.0,
    )
    assert config.texture.jih_bins == 10
    assert config.texture.kld_eps == 1e-20
    assert config.backend.solver == "batch"
    assert config.session.cross_session_odometry
    assert config.session.prior_variance == 1e-5
    assert config.session.odometry_fallback_variance == 50.0
    assert config.orb.nfeatures == 1000
    assert config.orb.patch_size == 36


def test_default_profile_fixes_the_flaws() -> None:
    config = Config.default("kld")
    assert config.backend.solver == "isam2"
    assert not config.session.cross_session_odometry
    assert config.ground.projection == "exact"
    assert config.estimator.init == "ransac"
    assert config.loop.max_candidates is not None
    assert config.loop.loop_kernel != "none"


@pytest.mark.parametrize("method", tuple(METHODS))
@pytest.mark.parametrize("profile", PROFILES)
def test_toml_round_trip(method: str, profile: str, tmp_path: Path) -> None:
    config = Config.for_profile(profile, method)
    path = tmp_path / "config.toml"
    path.write_text(config.to_toml(), encoding="utf-8")
    assert Config.from_toml(path) == config
    # the file carries every value, so any base gives the same values
    other = "default" if profile == "paper" else "paper"
    loaded = Config.from_toml(path, base=Config.for_profile(other, "odometry"))
    assert replace(loaded, profile=config.profile) == config


def test_partial_toml_overrides_only_its_keys(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        'method = "jih"\n[loop]\nwindow_frames = 10\nmax_candidates = "none"\n'
        "[session]\nweak_prior_sigmas = [1.0, 2.0, 0.5]\n",
        encoding="utf-8",
    )
    config = Config.from_toml(path, base=Config.paper("kld"))
    expected = Config.paper("jih")
    expected = replace(
        expected,
        loop=replace(expected.loop, window_frames=10, max_candidates=None),
        session=replace(expected.session, weak_prior_sigmas=(1.0, 2.0, 0.5)),
    )
    assert config == expected


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[loop]\nwindow_frames = 0\n", "loop.window_frames"),
        ("[loop]\nwindow_frames = 3.5\n", "loop.window_frames"),
        ('[loop]\nloop_kernel = "tukey"\n', "loop.loop_kernel"),
        ("[loop]\nwindw_frames = 3\n", "loop.windw_frames"),
        ("[matcher]\nratio = 1.5\n", "matcher.ratio"),
        ('[estimator]\nsigma_m = "big"\n', "estimator.sigma_m"),
        ("[texture]\njih_bins = 7\n", "texture.jih_bins"),
        ('[backend]\nsolver = "gauss"\n', "backend.solver"),
        ("[orb]\nlevels = 0\n", "orb.levels"),
        ("[session]\nweak_prior_sigmas = [1.0, 2.0]\n", "session.weak_prior_sigmas"),
        ("[session]\ncross_session_odometry = 1\n", "session.cross_session_odometry"),
        ('method = "slam"\n', "method"),
        ("[camera]\nfx = 1\n", "camera"),
        ("loop = 3\n", "loop"),
        ("[loop\n", "invalid TOML"),
    ],
)
def test_bad_toml_raises_config_error_naming_the_key(text: str, key: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        Config.from_toml(path)


def test_unknown_method_or_profile() -> None:
    with pytest.raises(ConfigError, match="method"):
        Config.default("slam")
    with pytest.raises(ConfigError, match="profile"):
        Config.for_profile("fast", "kld")


def _args(**kwargs: object) -> argparse.Namespace:
    values = {"method": None, "profile": None, "backend": None, "config": None}
    values.update(kwargs)
    return argparse.Namespace(**values)


def test_precedence_flags_over_file_over_profile(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        'method = "jih"\n[backend]\nsolver = "isam2"\n[loop]\nwindow_frames = 12\n',
        encoding="utf-8",
    )
    # the file's values beat the profile's; the profile supplies the rest
    config = resolve_config(_args(profile="paper", config=str(path)))
    assert config is not None
    assert (config.method, config.profile, config.backend.solver) == ("jih", "paper", "isam2")
    assert config.loop.window_frames == 12
    assert config.loop.max_log10_lambda == 1.1
    # explicit flags beat the file
    config = resolve_config(_args(profile="paper", config=str(path), method="kld", backend="batch"))
    assert config is not None
    assert (config.method, config.backend.solver, config.loop.window_frames) == ("kld", "batch", 12)
    # without --profile the file's profile (absent: default) is the base
    config = resolve_config(_args(config=str(path)))
    assert config is not None
    assert config.profile == "default"
    assert config.loop.max_log10_lambda == Config.default().loop.max_log10_lambda
    assert resolve_config(_args()) is None
    assert resolve_config(_args(method="overlap")) == Config.default("overlap")
