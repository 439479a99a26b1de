"""Calibration files (ROS camera_info YAML, OpenCV FileStorage YAML/XML, the layout's camera
files, camera_distortion.txt), the mount block and --mount, and their errors."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from gtslam import Camera, Dataset, DatasetError, Distortion
from gtslam.calibration import (
    mount_from_values,
    mount_values,
    parse_mount,
    read_calibration,
    write_calibration,
)
from gtslam.camera import R_CO
from gtslam.cli import main
from gtslam.layout import read_distortion
from gtslam.rotations import matrix_quaternion, quaternion_matrix, quaternion_yaw, rot_y
from gtslam.synthetic.presets import PAPER_RIG
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

BASE = PAPER_RIG.camera()
LENSES = [
    None,
    Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003)),
    Distortion("pinhole", (-0.28, 0.09, 0.001, -0.002, 0.004)),
    Distortion("pinhole", (0.12, -0.05, 0.0004, 0.0002, 0.01, 0.3, -0.02, 0.01)),
    Distortion("fisheye", (0.03, -0.01, 0.002, -0.0005)),
]
FORMATS = [("ros", "cam.yaml"), ("opencv", "cam.yml"), ("opencv", "cam.xml"), ("layout", "cam")]


@pytest.mark.parametrize("lens", LENSES, ids=lambda d: "none" if d is None else str(d))
@pytest.mark.parametrize(("kind", "name"), FORMATS)
def test_calibration_round_trip(
    tmp_path: Path, kind: str, name: str, lens: Distortion | None
) -> None:
    camera = replace(BASE, distortion=lens)
    write_calibration(tmp_path / name, camera, kind)  # type: ignore[arg-type]
    calibration = read_calibration(tmp_path / name)
    np.testing.assert_array_equal(calibration.K, camera.K)
    assert calibration.distortion == lens
    size = None if kind == "layout" else (camera.width, camera.height)
    assert calibration.size == size
    assert calibration.T_RC is not None
    np.testing.assert_allclose(calibration.T_RC, camera.T_RC, atol=1e-12)
    assert calibration.camera((camera.width, camera.height)).distortion == lens


def test_mount_convention() -> None:
    # Straight down, image top towards the robot's front: the nominal body rotation Ry(90°).
    down = mount_from_values((0.1, -0.02, 0.72, 180.0, 0.0, -90.0))
    np.testing.assert_allclose(down[:3, :3], rot_y(np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(down[:3, 3], (0.1, -0.02, 0.72))
    # The optical axis (optical z) points down in the robot frame.
    np.testing.assert_allclose((down[:3, :3] @ R_CO)[:, 2], (0.0, 0.0, -1.0), atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(50):
        values = (*rng.uniform(-1, 1, 3), *rng.uniform(-179, 179, 3))
        values = (*values[:4], float(np.clip(values[4], -89, 89)), values[5])
        np.testing.assert_allclose(mount_values(mount_from_values(values)), values, atol=1e-9)
    np.testing.assert_allclose(parse_mount("0.1, -0.02,0.72,180,0,-90"), down)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2,3", "six comma-separated numbers"),
        ("1,2,3,4,5,x", "not a number"),
        ("1,2,3,4,5,nan", "not finite"),
    ],
)
def test_bad_mount_arguments(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_mount(text)


ROS_MINIMAL = """\
image_width: 1266
image_height: 711
camera_matrix: {rows: 3, cols: 3, data: [918.6, 0, 633.8, 0, 919.9, 353.1, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [-0.3, 0.1, 0.0005, -0.0003, 0]}
"""


def test_intrinsics_only_file_needs_a_mounting(tmp_path: Path) -> None:
    path = tmp_path / "info.yaml"
    path.write_text(ROS_MINIMAL)
    calibration = read_calibration(path)
    assert calibration.T_RC is None
    with pytest.raises(DatasetError, match=r"mounting.*'mount' block.*--mount"):
        calibration.camera((1266, 711))
    camera = calibration.camera((1266, 711), parse_mount("0,0,0.72,180,0,-90"))
    assert camera.distortion == Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003))


def test_size_mismatch_names_both_sizes(tmp_path: Path) -> None:
    path = tmp_path / "info.yaml"
    path.write_text(ROS_MINIMAL + "mount: {x: 0, y: 0, z: 0.72, roll: 180, pitch: 0, yaw: -90}\n")
    with pytest.raises(DatasetError, match=r"1266x711 images but the images are 1264x710"):
        read_calibration(path).camera((1264, 710))


@pytest.mark.parametrize(
    ("replace_from", "replace_to", "message"),
    [
        ("distortion_model: plumb_bob", "distortion_model: kannala", "not supported"),
        ("cols: 5, data: [-0.3, 0.1, 0.0005, -0.0003, 0]", "cols: 3, data: [1, 2, 3]", "takes"),
        ("image_width: 1266", "image_width: wide", "image_width must be a positive integer"),
        ("rows: 3, cols: 3, data: [918.6, 0,", "rows: 2, cols: 3, data: [918.6, 0,", "rows=2"),
        ("camera_matrix:", "camera_matrixx:", "missing camera_matrix"),
        ("image_height: 711\n", "image_height: 711\nmount: {x: 0, y: 0}\n", "lacks z, roll"),
        ("image_height: 711\n", "image_height: 711\nmount: 3\n", "mount must be a mapping"),
    ],
)
def test_bad_ros_files(tmp_path: Path, replace_from: str, replace_to: str, message: str) -> None:
    path = tmp_path / "info.yaml"
    assert replace_from in ROS_MINIMAL
    path.write_text(ROS_MINIMAL.replace(replace_from, replace_to))
    with pytest.raises(DatasetError, match=message):
        read_calibration(path)


def test_bad_opencv_files(tmp_path: Path) -> None:
    write_calibration(tmp_path / "cam.xml", BASE, "opencv")
    text = (tmp_path / "cam.xml").read_text()
    (tmp_path / "model.xml").write_text(
        text.replace("<distortion_model>pinhole", "<distortion_model>kb4")
    )
    with pytest.raises(DatasetError, match="'kb4' is not 'pinhole' or 'fisheye'"):
        read_calibration(tmp_path / "model.xml")
    start, end = text.index("<camera_matrix"), text.index("</camera_matrix>") + 16
    (tmp_path / "nok.xml").write_text(text[:start] + text[end:])
    with pytest.raises(DatasetError, match="missing camera_matrix"):
        read_calibration(tmp_path / "nok.xml")
    with pytest.raises(DatasetError, match="does not exist"):
        read_calibration(tmp_path / "absent.yaml")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("-0.3 0.1 0.0005 -0.0003\n", Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003))),
        ("\n0.1 0 0 0 0.2\n\n", Distortion("pinhole", (0.1, 0, 0, 0, 0.2))),
        ("0.1 0 0 0 0 0.3 0 0", Distortion("pinhole", (0.1, 0, 0, 0, 0, 0.3, 0, 0))),
        ("fisheye 0.03 -0.01 0.002 -0.0005", Distortion("fisheye", (0.03, -0.01, 0.002, -0.0005))),
        ("FISHEYE 0 0 0 0", Distortion("fisheye", (0, 0, 0, 0))),
    ],
)
def test_distortion_file(tmp_path: Path, text: str, expected: Distortion) -> None:
    path = tmp_path / "camera_distortion.txt"
    path.write_text(text)
    assert read_distortion(path) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0.1 0.2 0.3", r"camera_distortion.txt:1: the pinhole model takes 4 or 5 or 8"),
        ("fisheye 0.1 0.2", "the fisheye model takes 4"),
        ("0.1 0.2 0.3 x", "non-numeric value 'x'"),
        ("0.1 0.2 0.3 inf", "non-finite value"),
        ("0.1 0 0 0\n0.2 0 0 0", "expected one line"),
        ("", "expected one line"),
    ],
)
def test_bad_distortion_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "camera_distortion.txt"
    path.write_text(text)
    with pytest.raises(DatasetError, match=message):
        read_distortion(path)


@pytest.fixture(scope="module")
def distorted_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    from gtslam.synthetic import generate_dataset

    return generate_dataset(
        tmp_path_factory.mktemp("lens") / "data", preset="tiny-distorted", progress=False
    )


def test_dataset_keeps_its_lens(distorted_dataset: Dataset, tmp_path: Path) -> None:
    lens = distorted_dataset.camera.distortion
    assert lens == Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003))
    assert (distorted_dataset.root / "camera_distortion.txt").is_file()
    reopened = Dataset.open(distorted_dataset.root)
    assert reopened.camera == distorted_dataset.camera
    # A lens that folds over inside the images is refused naming the file.
    copy = tmp_path / "copy"
    import shutil

    shutil.copytree(distorted_dataset.root, copy)
    (copy / "camera_distortion.txt").write_text("-0.9 0 0 0\n")
    with pytest.raises(DatasetError, match=r"camera_distortion.txt: the lens distortion"):
        Dataset.open(copy)


def test_dataset_with_a_calibration_file(distorted_dataset: Dataset, tmp_path: Path) -> None:
    camera = distorted_dataset.camera
    write_calibration(tmp_path / "cam.yaml", camera, "ros")
    opened = Dataset.open(
        distorted_dataset.root, calibration=read_calibration(tmp_path / "cam.yaml")
    )
    assert opened.camera.distortion == camera.distortion
    np.testing.assert_allclose(opened.camera.T_RC, camera.T_RC, atol=1e-12)
    # Calibrated at another size: an error naming both.
    other = Camera(camera.K, camera.T_RC, camera.width * 2, camera.height * 2, camera.distortion)
    write_calibration(tmp_path / "big.xml", other, "opencv")
    with pytest.raises(DatasetError, match=r"640x360 images but the images are 320x180 pixels"):
        Dataset.open(distorted_dataset.root, calibration=read_calibration(tmp_path / "big.xml"))


def test_run_with_camera_and_mount(
    distorted_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    info = tmp_path / "info.yaml"
    info.write_text(
        ROS_MINIMAL.replace("1266", "320")
        .replace("711", "180")
        .replace("918.6, 0, 633.8, 0, 919.9, 353.1", "232.2, 0, 159.8, 0, 232.5, 89.0")
    )
    data = distorted_dataset.root
    args = ["run", str(data), "--method", "odometry", "--camera", str(info), "--no-progress"]
    # Without a mount block the dataset's camera_pose.txt is the mounting.
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    mount = ",".join(f"{v:.12g}" for v in mount_values(distorted_dataset.camera.T_RC))
    assert main([*args, "--mount", mount, "--out", str(tmp_path / "b")]) == 0
    # The same mounting, to the 12 digits written (T_RC within 1e-15): the same trajectory.
    first, second = (
        np.genfromtxt(tmp_path / run / "poses.csv", delimiter=",", skip_header=1)
        for run in ("a", "b")
    )
    assert first.shape == second.shape
    assert np.isfinite(first[:, 2:]).any()
    assert np.array_equal(np.isnan(first), np.isnan(second))
    assert np.allclose(first, second, rtol=0, atol=1e-9, equal_nan=True)
    assert main([*args, "--mount", "1,2,3", "--out", str(tmp_path / "c")]) == 1
    assert "six comma-separated numbers" in caplog.text
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(info.read_text().replace("image_width: 320", "image_width: 322"))
    args[args.index(str(info))] = str(wrong)
    assert main([*args, "--out", str(tmp_path / "d")]) == 1
    assert "322x180 images but the images are 320x180" in caplog.text


def test_malformed_opencv_nodes_are_named(tmp_path: Path) -> None:
    write_calibration(tmp_path / "cam.yml", BASE, "opencv")
    text = (tmp_path / "cam.yml").read_text()
    cases = {
        "roll.yml": (text.replace("roll: ", 'roll: "abc" #'), r"mount.roll must be a number"),
        "map.yml": (text[: text.index("mount:")] + "mount: 5\n", "mount must be a mapping"),
        "rows.yml": (text.replace("rows: 3", "rows: 4", 1), "malformed OpenCV FileStorage"),
    }
    for name, (content, message) in cases.items():
        (tmp_path / name).write_text(content)
        with pytest.raises(DatasetError, match=message):
            read_calibration(tmp_path / name)


@pytest.mark.parametrize(
    ("replace_from", "replace_to", "message"),
    [
        ("distortion_model: plumb_bob", "distortion_model: [plumb_bob]", "not supported"),
        (
            "918.6, 0, 633.8, 0, 919.9, 353.1, 0, 0, 1",
            "918.6, 0, 633.8, 0, 919.9, 353.1, 0, 0, 2",
            "camera_matrix: K must be",
        ),
        ("918.6, 0, 633.8", "-918.6, 0, 633.8", "focal lengths"),
    ],
)
def test_bad_ros_intrinsics(
    tmp_path: Path, replace_from: str, replace_to: str, message: str
) -> None:
    path = tmp_path / "info.yaml"
    path.write_text(ROS_MINIMAL.replace(replace_from, replace_to))
    with pytest.raises(DatasetError, match=message):
        read_calibration(path)


def test_mount_alone_does_not_read_the_pose_file(
    distorted_dataset: Dataset, tmp_path: Path
) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(distorted_dataset.root, copy)
    (copy / "camera_pose.txt").write_text("not a matrix\n")
    with pytest.raises(DatasetError, match=r"camera_pose\.txt"):
        Dataset.open(copy)
    mount = ",".join(f"{v:.12g}" for v in mount_values(distorted_dataset.camera.T_RC))
    opened = Dataset.open(copy, mounting=parse_mount(mount))
    np.testing.assert_allclose(opened.camera.T_RC, distorted_dataset.camera.T_RC, atol=1e-9)
    assert opened.camera.distortion == distorted_dataset.camera.distortion
    with pytest.raises(DatasetError, match="does not look down"):
        Dataset.open(copy, mounting=parse_mount("0,0,0.7,0,0,0"))
    args = ["run", str(copy), "--method", "odometry", "--mount", mount, "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "run")]) == 0


_UNIT = st.floats(-1.0, 1.0, allow_nan=False)


@given(_UNIT, _UNIT, _UNIT, _UNIT)
def test_quaternions_match_scipy_and_invert(w: float, x: float, y: float, z: float) -> None:
    """``quaternion_matrix`` is scipy's rotation, ``matrix_quaternion`` its inverse (up to
    sign), ``quaternion_yaw`` the heading of the rotated x axis."""
    assume(w * w + x * x + y * y + z * z > 1e-3)
    R = quaternion_matrix(w, x, y, z)
    np.testing.assert_allclose(R, Rotation.from_quat([x, y, z, w]).as_matrix(), atol=1e-12)
    back = np.array(matrix_quaternion(R))
    q = np.array([w, x, y, z]) / np.linalg.norm([w, x, y, z])
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-9
    assume(np.hypot(R[0, 0], R[1, 0]) > 1e-6)  # the heading of a vertical x axis is undefined
    assert quaternion_yaw(w, x, y, z) == pytest.approx(np.arctan2(R[1, 0], R[0, 0]), abs=1e-6)


def test_a_zero_quaternion_is_refused() -> None:
    with pytest.raises(ValueError, match="not a rotation quaternion"):
        quaternion_matrix(0.0, 0.0, 0.0, 0.0)


def test_a_mounting_from_the_optical_frame_is_the_mount_blocks() -> None:
    from gtslam.calibration import mount_from_optical

    values = (0.1, -0.02, 0.72, 179.0, 1.5, -88.0)
    T_RC = mount_from_values(values)
    T_RO = T_RC.copy()
    T_RO[:3, :3] = T_RC[:3, :3] @ R_CO
    np.testing.assert_allclose(mount_from_optical(T_RO), T_RC, atol=1e-15)
