"""Wheel odometry (docs/method.md §13): a between factor, the motion prior of the odometry
check, a bridge over frames vision cannot register, a slip caught by the gate; read from
datasets (``path{K}_odometry.txt``) and bags, written by the generator, ignored by the paper
profile."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
from gtslam import Config, Dataset, Slam
from gtslam.cli import main
from gtslam.errors import DatasetError, FrameError
from gtslam.methods import METHODS
from gtslam.se2 import between
from gtslam.synthetic import PRESETS, Scene, generate_dataset
from gtslam.synthetic.wheels import WheelModel, wheel_odometry

EXACT = WheelModel(0.0, 0.0, 0.0, 0.0, (0.0, 0.0), 0.0)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene(PRESETS["tiny"], 0)


def _run(
    scene: Scene,
    config: Config,
    steps: dict[int, tuple[float, float, float]] | None,
    blank: int = -1,
) -> tuple[Slam, np.ndarray]:
    """Session 0 of ``scene`` with the wheel ``steps`` (into frame index), frame ``blank``'s
    image replaced by a featureless one; the slam and the position errors [m]."""
    slam = Slam(config, scene.camera)
    slam.new_session(0)
    truth = []
    for index, (image, pose) in enumerate(scene.frames(0)):
        if index == blank:
            image = np.full_like(image, 128)
        wheel = None if steps is None else steps.get(index)
        slam.insert_frame(image, prior=pose if index == 0 else None, wheel_odometry=wheel)
        truth.append(pose)
    poses = slam.poses()[0]
    errors = np.hypot(*(poses[:, :2] - np.array(truth)[:, :2]).T)
    return slam, errors


def _true_steps(scene: Scene) -> dict[int, tuple[float, float, float]]:
    path = scene.paths[0]
    steps = {}
    for i in range(1, len(path)):
        x, y, theta = (float(v) for v in between(path[i - 1], path[i]))
        steps[i] = (x, y, theta)
    return steps


def test_a_frame_vision_cannot_register_is_bridged_by_the_wheels(scene: Scene) -> None:
    """A featureless frame starts a fragment without wheel odometry; with it the session stays
    one piece, the frame joins by the wheels, and the session is closer to the truth than
    vision alone gets with every frame seen (the tiny preset's visual odometry drifts)."""
    config = Config.default("odometry")
    slam, _ = _run(scene, config, None, blank=5)
    assert [r.odometry for r in slam.frames()][5] == "fragment"
    _, intact = _run(scene, config, None)  # vision alone, every frame seen
    slam, errors = _run(scene, config, _true_steps(scene), blank=5)
    statuses = [r.odometry for r in slam.frames()]
    assert statuses[5] == "wheel"
    assert "fragment" not in statuses
    assert np.isfinite(errors).all()
    assert errors.max() < intact.max()  # measured: 6.2 mm against 10.9 mm
    assert errors[5] < 0.003
    assert slam.frames()[5].odometry_from == 4


def test_a_slip_is_caught_by_the_gate(scene: Scene) -> None:
    """Wheels wrong by 5 cm in one step, vision right: the step is accepted against the wheels
    as a slip, the wheels' step is left out, and the frame stays where vision puts it."""
    config = Config.default("odometry")
    steps = _true_steps(scene)
    x, y, theta = steps[6]
    distance = np.hypot(x, y)
    steps[6] = (x + 0.05 * x / distance, y + 0.05 * y / distance, theta)
    slam, errors = _run(scene, config, steps)
    record = slam.frames()[6]
    assert record.reason == "slip"
    assert record.odometry == "ok"
    assert [r.reason for r in slam.frames()].count("slip") == 1
    assert errors.max() < 0.005  # had the wheels been trusted, frame 6 would be 5 cm off


def test_the_paper_profile_and_a_disabled_wheel_config_ignore_the_wheels(scene: Scene) -> None:
    steps = {i: (s[0] + 0.05, s[1], s[2]) for i, s in _true_steps(scene).items()}  # all wrong
    for config in (Config.paper("odometry"), Config.default("odometry").without_wheel_odometry()):
        with_wheels, _ = _run(scene, config, steps, blank=5)
        without, _ = _run(scene, config, None, blank=5)
        np.testing.assert_array_equal(with_wheels.poses()[0], without.poses()[0])


@pytest.mark.parametrize(
    ("wheel", "sigmas", "message"),
    [
        ((0.1, float("nan"), 0.0), None, "finite"),
        ((0.1, 0.0), None, "three"),
        (None, (0.01, 0.01, 0.01), "wheel_sigmas without wheel_odometry"),
        ((0.1, 0.0, 0.0), (0.01, -0.01, 0.01), "must be positive"),
        ((0.1, 0.0, 0.0), (0.01, 0.01, float("inf")), "finite"),
    ],
)
def test_bad_wheel_odometry_is_refused_before_anything_is_inserted(
    scene: Scene, wheel: object, sigmas: object, message: str
) -> None:
    slam = Slam(Config.default("odometry"), scene.camera)
    image, pose = next(scene.frames(0))
    slam.insert_frame(image, prior=pose)
    with pytest.raises(FrameError, match=message):
        slam.insert_frame(image, wheel_odometry=wheel, wheel_sigmas=sigmas)  # type: ignore[arg-type]
    assert len(slam.frames()) == 1


def test_wheel_sigmas_weigh_the_step() -> None:
    config = Config.default().wheel
    assert config.sigmas((0.3, 0.4, 0.0)) == pytest.approx((0.018, 0.018, 0.01))
    assert config.sigmas((0.0, 0.0, -0.5))[2] == pytest.approx(0.035)


def test_the_wheel_model_errs_as_documented(rng: np.random.Generator) -> None:
    scene = Scene(PRESETS["small-aliased"], 0)
    path = scene.paths[0]
    exact, slips = wheel_odometry(path, rng, EXACT)
    assert slips == []
    for i in range(1, len(path)):  # exact wheels: the true steps
        np.testing.assert_allclose(
            between(exact[i - 1], exact[i]), between(path[i - 1], path[i]), atol=1e-12
        )
    odometry, slips = wheel_odometry(
        path, np.random.default_rng(1), WheelModel(slip_probability=0.3)
    )
    assert 5 <= len(slips) <= 30
    ratios = [
        np.hypot(*between(odometry[i - 1], odometry[i])[:2])
        / np.hypot(*between(path[i - 1], path[i])[:2])
        for i in range(1, len(path))
        if i not in slips
    ]
    assert 0.98 - 0.01 < np.median(ratios) < 1.02 + 0.01
    assert abs(np.median(ratios) - 1.0) > 0.005  # the scale error shows
    scale = np.median(ratios)
    for i in slips:  # 2-5 cm more than the scaled true distance, give or take the noise
        measured = np.hypot(*between(odometry[i - 1], odometry[i])[:2])
        extra = measured - scale * np.hypot(*between(path[i - 1], path[i])[:2])
        assert 0.015 < extra < 0.055


@pytest.fixture(scope="module")
def wheel_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    return generate_dataset(
        tmp_path_factory.mktemp("wheels") / "data",
        "tiny-aliased",
        seed=0,
        progress=False,
        wheel_odometry=True,
    )


def test_synth_writes_wheel_odometry_without_changing_the_images(
    wheel_dataset: Dataset, tmp_path: Path
) -> None:
    plain = generate_dataset(tmp_path / "plain", "tiny-aliased", seed=0, progress=False)
    for with_wheels, without in zip(wheel_dataset.frames(), plain.frames(), strict=True):
        assert with_wheels.image_path.read_bytes() == without.image_path.read_bytes()
        assert with_wheels.odometry is not None
        assert without.odometry is None
    scene = Scene(PRESETS["tiny-aliased"], 0)
    for session in wheel_dataset.sessions:
        expected, _ = scene.wheel_odometry(session.session)
        np.testing.assert_array_equal(np.array([f.odometry for f in session]), expected)


def test_run_uses_the_datasets_wheel_odometry_unless_told_not_to(
    wheel_dataset: Dataset, tmp_path: Path
) -> None:
    """Every method runs with and without the wheels; with them the loop-closing default
    methods keep each session in one piece on the floor that repeats."""
    for method in METHODS:
        runs = {}
        for name, extra in (("wheels", []), ("vision", ["--no-wheel-odometry"])):
            out = tmp_path / f"{method}-{name}"
            args = ["run", str(wheel_dataset.root), "--method", method, "--no-progress"]
            assert main([*args, *extra, "--out", str(out)]) == 0
            with (out / "frames.csv").open(newline="") as file:
                runs[name] = [row["odometry"] for row in csv.DictReader(file)]
        with_wheels, without = runs["wheels"], runs["vision"]
        assert "wheel" not in without
        assert "wheel" in with_wheels  # the floor that repeats defeats vision somewhere
        assert with_wheels.count("fragment") < without.count("fragment")
        assert with_wheels.count("fragment") == 0
    paper = tmp_path / "paper"
    args = ["run", str(wheel_dataset.root), "--method", "kld", "--profile", "paper"]
    assert main([*args, "--no-progress", "--out", str(paper)]) == 0
    assert "wheel" not in (paper / "frames.csv").read_text()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("session_0/000000.png 0 0\n", "expected 'IMAGE X Y THETA'"),
        ("session_0/000000.png 0 0 nan\n", "non-finite value"),
        ("session_0/000000.png 0 0 x\n", "non-numeric value"),
        ("session_0/000000.png 0 0 0\nsession_0/000000.png 1 0 0\n", "listed twice"),
        ("session_9/000000.png 0 0 0\n", "is not a frame of path0_meters.txt"),
    ],
)
def test_malformed_odometry_files_are_named(
    wheel_dataset: Dataset, tmp_path: Path, text: str, message: str
) -> None:
    copy = tmp_path / "data"
    shutil.copytree(wheel_dataset.root, copy)
    (copy / "path0_odometry.txt").write_text(text)
    with pytest.raises(DatasetError, match=r"path0_odometry\.txt:") as error:
        Dataset.open(copy)
    assert message in str(error.value)


def test_a_frame_without_an_odometry_line_has_none(wheel_dataset: Dataset, tmp_path: Path) -> None:
    copy = tmp_path / "data"
    shutil.copytree(wheel_dataset.root, copy)
    lines = (copy / "path0_odometry.txt").read_text().splitlines()
    (copy / "path0_odometry.txt").write_text(
        "# the encoder dropped frame 3\n" + "\n".join(lines[:3] + lines[4:]) + "\n"
    )
    frames = Dataset.open(copy).sessions[0]
    assert frames[3].odometry is None
    assert frames[4].odometry == wheel_dataset.sessions[0][4].odometry


def test_the_calibration_learns_the_wheels_scale_from_vision(rng: np.random.Generator) -> None:
    """Wheels 2 % long and turning 1.5 % short, vision right: after a few steps the corrected
    wheel steps are the true ones; slips and tiny steps do not count."""
    from gtslam.wheels import WheelCalibration, WheelStep

    calibration = WheelCalibration()
    sigmas = (0.01, 0.01, 0.01)
    true = (0.3, 0.02, 0.1)
    wheel = WheelStep((0.3 * 1.02, 0.02 * 1.02, 0.1 * 0.985), sigmas)
    assert calibration.corrected(wheel) == wheel  # nothing known yet
    for _ in range(4):
        calibration.observe(wheel, true)
    assert calibration.distance_scale == 1.0  # fewer than five ratios
    calibration.observe(WheelStep((0.3 * 1.5, 0.0, 0.0), sigmas), (0.3, 0.0, 0.0))  # a slip
    calibration.observe(WheelStep((0.001, 0.0, 0.0), sigmas), (0.003, 0.0, 0.0))  # too short
    assert calibration.distance_scale == 1.0
    for _ in range(5):
        noisy = tuple(v * (1 + rng.normal(0, 0.001)) for v in true)
        calibration.observe(wheel, noisy)  # type: ignore[arg-type]
    np.testing.assert_allclose(calibration.corrected(wheel).pose, true, rtol=3e-3)


def test_evaluate_takes_no_wheel_odometry_too() -> None:
    from gtslam.cli import build_parser
    from gtslam.commands.evaluate import options_from
    from gtslam.evaluation.pipeline import _config

    parser = build_parser()
    for extra, enabled in (([], True), (["--no-wheel-odometry"], False)):
        args = parser.parse_args(["evaluate", "data", "--out", "report", *extra])
        options = options_from(args, ("kld",))
        assert options.wheel_odometry is enabled
        assert _config("default", "kld", options).wheel.enabled is enabled
        assert _config("paper", "kld", options).wheel.enabled is False


def test_a_map_with_wheel_factors_reopens_as_it_was(wheel_dataset: Dataset, tmp_path: Path) -> None:
    database = tmp_path / "m.db"
    args = ["run", str(wheel_dataset.root), "--method", "kld", "--map", str(database)]
    assert main([*args, "--no-progress", "--out", str(tmp_path / "run")]) == 0
    assert "wheel" in (tmp_path / "run" / "frames.csv").read_text()
    final = np.genfromtxt(tmp_path / "run" / "poses_final.csv", delimiter=",", skip_header=1)
    with Slam.open(database, readonly=True) as slam:
        reopened = np.vstack([slam.poses()[k] for k in sorted(slam.poses())])
    # Not to the last bit, unlike a map without wheel factors: measured 7e-8 m apart (iSAM2
    # computes its estimates at other moments when it replays than when it runs).
    np.testing.assert_allclose(reopened, final[:, 2:], rtol=0, atol=1e-6)
