"""Videos, image folders and ROS bags as sessions (issue 18): every kind read, the same poses
from each as from the dataset they were recorded from, outputs other tools read (TUM through
evo, trajectory bags through rosbags), and every bad input named."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest
from evo.tools import file_interface
from gtslam import Dataset
from gtslam.calibration import read_calibration, write_calibration
from gtslam.cli import main
from gtslam.errors import ConfigError, DatasetError
from gtslam.inputs import InputOptions, OdometryTrack, input_camera, input_kind, open_input
from gtslam.inputs.image_folder import natural_key
from gtslam.inputs.recordings import (
    frame_times,
    write_image_bag,
    write_image_folder,
    write_video,
)
from gtslam.tum import tum_time

START_NS = 1_700_000_000_123_456_789


def _times(session: int, count: int) -> list[int]:
    return frame_times(count, START_NS + session * 10**12)


@pytest.fixture(scope="module")
def recordings(tiny_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Each tiny session as an FFV1 video, an image folder, a ROS 1 bag (with CameraInfo and
    /tf_static) and a ROS 2 bag (with odometry: the true poses)."""
    out = tmp_path_factory.mktemp("recordings")
    for session in tiny_dataset.sessions:
        k, times = session.session, _times(session.session, len(session))
        write_video(session, out / f"s{k}.mkv")
        write_image_folder(session, out / f"s{k}_images", times)
        write_image_bag(session, out / f"s{k}.bag", "ros1", times, tiny_dataset.camera)
        write_image_bag(
            session,
            out / f"s{k}_ros2",
            "ros2",
            times,
            tiny_dataset.camera,
            odometry=session.poses(),
        )
    return out


KINDS = {
    "video": "s{}.mkv",
    "images": "s{}_images",
    "ros1": "s{}.bag",
    "ros2": "s{}_ros2",
}


def _inputs(recordings: Path, kind: str) -> list[str]:
    return [str(recordings / KINDS[kind].format(k)) for k in range(3)]


@pytest.fixture(scope="module")
def dataset_run(tiny_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "dataset"
    args = ["run", str(tiny_dataset.root), "--method", "kld", "--priors", "none"]
    assert main([*args, "--no-progress", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_input_kind_gives_the_datasets_poses(
    kind: str, recordings: Path, dataset_run: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """A lossless recording (FFV1, PNG, raw bag images) of a dataset maps exactly as it does."""
    assert [input_kind(p) for p in _inputs(recordings, kind)] == [kind] * 3
    out = tmp_path / "run"
    args = ["run", *_inputs(recordings, kind), "--camera", str(tiny_dataset.root)]
    args += ["--method", "kld", "--priors", "none", "--no-progress", "--out", str(out)]
    assert main([*args, "--no-wheel-odometry"]) == 0  # the ROS 2 bags carry odometry
    for name in ("poses.csv", "poses_final.csv", "loops.csv"):
        assert (out / name).read_text() == (dataset_run / name).read_text(), name
    frames = (out / "frames.csv").read_text().splitlines()
    assert frames[1:] == (dataset_run / "frames.csv").read_text().splitlines()[1:]


@pytest.mark.parametrize("kind", ["video", "images", "ros1", "ros2"])
def test_tum_files_keep_the_sources_timestamps(
    kind: str, recordings: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """Without ground truth the first frame is the origin; the TUM files evo reads carry the
    source's times (the video's presentation times: 10 fps from 0)."""
    out = tmp_path / "run"
    args = ["run", *_inputs(recordings, kind)[:2], "--method", "odometry", "--no-progress"]
    if kind in ("video", "images"):
        args += ["--camera", str(tiny_dataset.root)]
    assert main([*args, "--out", str(out)]) == 0
    trajectory = file_interface.read_tum_trajectory_file(str(out / "poses_s0.tum"))
    count = len(tiny_dataset.sessions[0])
    expected = frame_times(count) if kind == "video" else _times(0, count)
    rows = [int(line.split()[0].replace(".", "")) for line in _lines(out / "poses_s0.tum")]
    assert rows == expected[: len(rows)]  # the first fragment's frames
    assert len(rows) >= 2
    np.testing.assert_allclose(trajectory.timestamps, np.array(rows) / 1e9, rtol=0, atol=1e-6)
    assert trajectory.num_poses == len(rows)
    # odometry alone never places the second session: its TUM file lists no frame
    assert (out / "poses_s1.tum").read_text() == ""
    first = _lines(out / "poses_s0.tum")[0].split()
    np.testing.assert_allclose([float(v) for v in first[1:4]], 0.0, atol=1e-9)


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_a_bag_gives_its_camera_mounting_and_odometry(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """CameraInfo, /tf_static and nav_msgs/Odometry are read; the outputs hold the odometry at
    the frames' times and a trajectory bag of the final poses."""
    from rosbags.highlevel import AnyReader

    bag = open_input(recordings / "s1_ros2", 1, InputOptions())
    camera = input_camera([bag], None, None)
    expected = tiny_dataset.camera
    np.testing.assert_allclose(camera.K, expected.K, atol=1e-12)
    np.testing.assert_allclose(camera.T_RC, expected.T_RC, atol=1e-12)
    assert bag.odometry is not None
    np.testing.assert_allclose(bag.odometry.poses, tiny_dataset.sessions[1].poses(), atol=1e-12)
    # each frame carries the odometry at its time: the driver's wheel steps (docs §13)
    carried = np.array([frame.odometry for frame in bag.frames()])
    np.testing.assert_allclose(carried, tiny_dataset.sessions[1].poses(), atol=1e-9)
    out = tmp_path / "run"
    args = ["run", *_inputs(recordings, "ros2"), "--method", "kld", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    placed = 0
    for k, session in enumerate(tiny_dataset.sessions):
        odometry = np.loadtxt(out / f"odometry_s{k}.tum", ndmin=2)
        np.testing.assert_allclose(odometry[:, 1:3], session.poses()[:, :2], atol=1e-9)
        final = np.genfromtxt(out / "poses_final.csv", delimiter=",", names=True)
        mine = final[final["session"] == k]
        located = np.isfinite(mine["x"])
        with AnyReader([out / f"trajectory_s{k}"]) as reader:
            topics = {c.topic: c for c in reader.connections}
            if not located.any():  # a session not placed on the map: an empty bag
                assert topics == {}
                continue
            placed += 1
            assert topics["/gtslam/pose"].msgtype == "geometry_msgs/msg/PoseStamped"
            assert topics["/gtslam/pose"].msgcount == located.sum()
            (connection, stamp, raw) = next(reader.messages(connections=[topics["/gtslam/path"]]))
            path = reader.deserialize(raw, connection.msgtype)
        assert path.header.frame_id == "map"
        xs = [pose.pose.position.x for pose in path.poses]
        np.testing.assert_allclose(xs, mine["x"][located], atol=1e-12)
        stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in path.poses]
        assert stamps == [t for t, ok in zip(_times(k, len(session)), located, strict=True) if ok]
        assert stamp == stamps[-1]
    assert placed >= 2


def test_a_ros1_bag_writes_a_ros1_trajectory(recordings: Path, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    out = tmp_path / "run"
    args = ["run", *_inputs(recordings, "ros1")[:1], "--method", "odometry", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    with AnyReader([out / "trajectory_s0.bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {"/gtslam/pose": 12, "/gtslam/path": 1}
    assert not (out / "odometry_s0.tum").exists()  # the ROS 1 bag carries no odometry


def test_stride_start_and_end_choose_source_frames(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    args = ["run", str(recordings / "s0.mkv"), "--camera", str(tiny_dataset.root)]
    args += ["--method", "odometry", "--start", "1", "--end", "10", "--stride", "3"]
    assert main([*args, "--no-progress", "--out", str(out)]) == 0
    frames = np.genfromtxt(out / "frames.csv", delimiter=",", names=True, dtype=None)
    assert frames["frame"].tolist() == [1, 4, 7]
    times = [line.split()[0] for line in _lines(out / "poses_s0.tum")]  # the located frames
    assert times
    assert times == [tum_time(n * 100_000_000) for n in (1, 4, 7)][: len(times)]
    video = open_input(recordings / "s0.mkv", 0, InputOptions(stride=5))
    assert video.numbers == [0, 5, 10]
    images = [frame.load() for frame in video.frames(1)]
    np.testing.assert_array_equal(images[0], tiny_dataset.sessions[0][5].image())


def test_a_map_continues_with_later_recordings(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """Inputs after an existing map's sessions are numbered after them; the map ends as one
    run of all three; feeding a held session again is refused."""
    common = ["--camera", str(tiny_dataset.root), "--method", "kld", "--no-progress"]
    videos = _inputs(recordings, "video")
    assert main(["run", *videos, *common, "--out", str(tmp_path / "all")]) == 0
    database = str(tmp_path / "m.db")
    assert main(["run", *videos[:2], *common, "--map", database, "--out", str(tmp_path / "a")]) == 0
    assert main(["run", videos[2], *common, "--map", database, "--out", str(tmp_path / "b")]) == 0
    final = (tmp_path / "b" / "poses_final.csv").read_text()
    whole = np.genfromtxt(tmp_path / "all" / "poses_final.csv", delimiter=",", skip_header=1)
    continued = np.genfromtxt(tmp_path / "b" / "poses_final.csv", delimiter=",", skip_header=1)
    np.testing.assert_allclose(continued, whole, rtol=0, atol=1e-9)
    again = ["run", *videos, *common, "--map", database, "--resume"]
    assert main([*again, "--out", str(tmp_path / "c")]) == 0  # the same command: nothing left
    assert (tmp_path / "c" / "poses_final.csv").read_text() == final
    subset = ["run", *videos[:1], *common, "--map", database, "--resume"]
    assert main([*subset, "--out", str(tmp_path / "e")]) == 1  # session 2 would be missed
    assert not (tmp_path / "e").exists()
    assert main(["run", *videos[:1], *common, "--map", database, "--out", str(tmp_path / "d")]) == 0
    poses = np.genfromtxt(tmp_path / "d" / "poses_final.csv", delimiter=",", names=True)
    assert sorted(set(poses["session"].astype(int).tolist())) == [0, 1, 2, 3]
    assert (poses["session"] == 3).sum() == len(tiny_dataset.sessions[0])


def test_image_folders_sort_naturally_without_timestamps(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    assert sorted(["img10.png", "img2.png", "img1.png"], key=natural_key) == [
        "img1.png",
        "img2.png",
        "img10.png",
    ]
    folder = tmp_path / "images"
    write_image_folder(tiny_dataset.sessions[0], folder)
    for n in range(len(tiny_dataset.sessions[0])):  # names whose text order is not their order
        (folder / f"frame_{n}.png").rename(folder / f"f{n}.PNG")
    session = open_input(folder, 0, InputOptions())
    frames = list(session.frames())
    assert [f.timestamp_ns for f in frames] == [None] * 12
    np.testing.assert_array_equal(frames[10].load(), tiny_dataset.sessions[0][10].image())


def test_timestamps_order_the_images(tiny_dataset: Dataset, tmp_path: Path) -> None:
    folder = tmp_path / "images"
    write_image_folder(tiny_dataset.sessions[0], folder)
    (folder / "timestamps.txt").write_text("# name seconds\nframe_3.png 2.5\nframe_1.png 1.0 # x\n")
    session = open_input(folder, 4, InputOptions())
    frames = list(session.frames())
    assert [f.source for f in frames] == [(4, 0), (4, 1)]
    assert [f.timestamp_ns for f in frames] == [1_000_000_000, 2_500_000_000]
    np.testing.assert_array_equal(frames[0].load(), tiny_dataset.sessions[0][1].image())


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("frame_1.png\n", "expected 'NAME SECONDS'"),
        ("frame_1.png soon\n", "is not a finite number"),
        ("frame_1.png nan\n", "is not a finite number"),
        ("frame_1.png 1\nframe_1.png 2\n", "listed twice (first at line 1)"),
        ("missing.png 1\n", "missing.png is not a file"),
        ("../frame_1.png 1\n", "is not a file name in the folder"),
        ("frame_1.png 1\nframe_2.png 1.0\n", "two images have the same time"),
        ("# nothing\n", "lists no image"),
        ("frame_1.png -2.5\n", "is not in 0..9223372036 s"),
        ("frame_1.png 1e999999999\n", "is not in 0..9223372036 s"),
    ],
)
def test_malformed_timestamps_are_named(
    text: str, message: str, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    folder = tmp_path / "images"
    write_image_folder(tiny_dataset.sessions[0], folder)
    (folder / "timestamps.txt").write_text(text)
    with pytest.raises(DatasetError, match=r"timestamps\.txt") as error:
        open_input(folder, 0, InputOptions())
    assert message in str(error.value)


def test_odometry_track_interpolates_position_and_heading() -> None:
    track = OdometryTrack(
        np.array([0, 10, 20], dtype=np.int64),
        np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0], [1.0, 4.0, -2.0]]),
        "/odom",
    )
    poses = track.at([5, 10, 15, -1, 21])
    np.testing.assert_allclose(poses[:3, :2], [[0.5, 1.0], [1.0, 2.0], [1.0, 3.0]])
    assert abs(poses[0, 2]) == pytest.approx(np.pi)  # halfway from 3 to -3 is the short way
    assert poses[1, 2] == pytest.approx(-3.0)
    assert np.isnan(poses[3:]).all()


# --- bad inputs -------------------------------------------------------------------------------


def _run(args: list[str], tmp_path: Path, caplog: pytest.LogCaptureFixture) -> str:
    caplog.clear()
    with caplog.at_level(logging.ERROR):
        code = main(
            ["run", *args, "--method", "odometry", "--no-progress", "--out", str(tmp_path / "o")]
        )
    assert code in (1, 2)
    assert not (tmp_path / "o").exists()
    return caplog.text


def test_an_unreadable_video_is_named(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    video = tmp_path / "broken.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42 this is not a video" * 10)
    text = _run([str(video), "--camera", "x"], tmp_path, caplog)  # the input is checked first
    assert f"{video}: OpenCV cannot open it as a video" in text
    assert "no such file or folder" in _run([str(tmp_path / "nothing.mkv")], tmp_path, caplog)


def test_a_video_of_odd_calibrated_size_says_codecs_store_even_sizes(
    tiny_dataset: Dataset, recordings: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A 321x181 camera's images come back 320x180 from a video: said, never cropped."""
    calibration = tmp_path / "cam.yaml"
    write_calibration(calibration, tiny_dataset.camera, "ros")
    calibration.write_text(
        calibration.read_text()
        .replace("image_width: 320", "image_width: 321")
        .replace("image_height: 180", "image_height: 181")
    )
    text = _run([str(recordings / "s0.mkv"), "--camera", str(calibration)], tmp_path, caplog)
    assert "decodes to 320x180 pixels but the calibration" in text
    assert "321x181" in text
    assert "4:2:0 chroma store even sizes only" in text
    text = _run([str(recordings / "s0_images"), "--camera", str(calibration)], tmp_path, caplog)
    assert "321x181 images but the images are 320x180" in text


def test_missing_calibration_and_mounting_are_named(
    tiny_dataset: Dataset, recordings: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    text = _run([str(recordings / "s0.mkv")], tmp_path, caplog)
    assert "no camera calibration: pass --camera FILE" in text
    calibration = tmp_path / "cam.yaml"
    write_calibration(calibration, tiny_dataset.camera, "ros")
    lines = calibration.read_text().split("mount:")[0]
    calibration.write_text(lines)
    assert read_calibration(calibration).T_RC is None
    text = _run([str(recordings / "s0.mkv"), "--camera", str(calibration)], tmp_path, caplog)
    assert "nothing says how the camera is mounted" in text
    assert "--mount X,Y,Z,ROLL,PITCH,YAW" in text


def test_bag_topics_are_found_or_named(
    tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    from gtslam.inputs.bag_writer import BagWriter

    session = tiny_dataset.sessions[0]
    image = session[0].image()
    two = tmp_path / "two.bag"
    with BagWriter(two, "ros1") as bag:
        for topic in ("/left/image_raw", "/right/image_raw"):
            bag.write(topic, 1, bag.image(1, "cam", image))
    with pytest.raises(
        ConfigError, match="several sensor_msgs/Image or sensor_msgs/CompressedImage"
    ):
        open_input(two, 0, InputOptions())
    with pytest.raises(ConfigError, match=r"--image-topic /middle .*/left/image_raw, /right"):
        open_input(two, 0, InputOptions(image_topic="/middle"))
    chosen = open_input(two, 0, InputOptions(image_topic="/right/image_raw"))
    assert len(chosen) == 1
    assert chosen.calibration is None
    assert chosen.mounting is None
    text = _run([str(two), "--image-topic", "/right/image_raw"], tmp_path, caplog)
    assert "or record a sensor_msgs/CameraInfo topic in the bag" in text
    camera = tmp_path / "cam.yaml"
    write_calibration(camera, tiny_dataset.camera, "ros")
    camera.write_text(camera.read_text().split("mount:")[0])
    text = _run(
        [str(two), "--image-topic", "/left/image_raw", "--camera", str(camera)], tmp_path, caplog
    )
    assert "or record /tf_static from the robot frame" in text
    empty = tmp_path / "none_ros2"
    with BagWriter(empty, "ros2") as bag:
        bag.write("/chatter", 1, bag.message("std_msgs/msg/String", data="hi"))
    with pytest.raises(ConfigError, match=r"no sensor_msgs/Image .* topic \(topics: /chatter"):
        open_input(empty, 0, InputOptions())


def test_a_corrupt_bag_is_named(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    bag = tmp_path / "corrupt.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + b"\x01" * 64)
    assert f"{bag}: cannot read the bag" in _run([str(bag)], tmp_path, caplog)


def test_without_rosbags_a_bag_says_to_install_the_extra(
    recordings: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ConfigError, match=r"pip install 'gtslam\[ros\]'"):
        open_input(recordings / "s0.bag", 0, InputOptions())


def test_a_frame_of_another_size_is_named(tiny_dataset: Dataset, tmp_path: Path) -> None:
    folder = tmp_path / "images"
    write_image_folder(tiny_dataset.sessions[0], folder)
    cv2.imwrite(str(folder / "frame_5.png"), np.zeros((100, 200, 3), np.uint8))
    session = open_input(folder, 0, InputOptions())
    frames = list(session.frames())
    with pytest.raises(DatasetError, match=r"frame_5\.png: the image is 200x100 pixels"):
        frames[5].load()


def test_inputs_and_dataset_options_do_not_mix(
    tiny_dataset: Dataset, recordings: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    video = str(recordings / "s0.mkv")
    assert "is a run's only input" in _run([str(tiny_dataset.root), video], tmp_path, caplog)
    text = _run([str(tiny_dataset.root), "--stride", "2"], tmp_path, caplog)
    assert "--stride: for videos, image folders and bags, not a dataset" in text
    text = _run([video, "--camera", str(tiny_dataset.root), "--sessions", "0"], tmp_path, caplog)
    assert "--sessions chooses a dataset's sessions" in text
    text = _run([video, "--camera", str(tiny_dataset.root), "--start", "20"], tmp_path, caplog)
    assert "no frame chosen: it has 12 frames and --start is 20" in text
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no images (PNG or JPEG files)" in _run([str(empty)], tmp_path, caplog)
    with pytest.raises(ValueError, match="end"):
        InputOptions(start=5, end=5)


def test_a_recording_is_localised_on_a_stored_map(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``gtslam localize`` reads recordings too (the map's camera by default) and, without
    ground truth, reports answers and no error figures; the answers are those for the
    dataset's frames."""
    database = tmp_path / "m.db"
    args = ["run", *_inputs(recordings, "video")[:2], "--camera", str(tiny_dataset.root)]
    assert (
        main(
            [
                *args,
                "--method",
                "kld",
                "--map",
                str(database),
                "--no-progress",
                "--out",
                str(tmp_path / "r"),
            ]
        )
        == 0
    )
    capsys.readouterr()
    video = str(recordings / "s2.mkv")
    assert (
        main(["localize", str(database), video, "--no-progress", "--out", str(tmp_path / "v")]) == 0
    )
    assert "no ground truth to score them" in capsys.readouterr().out
    summary = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert summary["frames"] == 12
    assert summary["with_truth"] == 0
    located = np.genfromtxt(tmp_path / "v" / "localized.csv", delimiter=",", names=True)
    assert np.isnan(located["err_m"]).all()
    assert summary["localized"] == np.isfinite(located["x"]).sum()
    # A bag's CameraInfo and /tf_static repeat the map's camera up to rounding: accepted.
    bag = ["localize", str(database), str(recordings / "s2_ros2"), "--no-progress"]
    assert main([*bag, "--out", str(tmp_path / "b")]) == 0
    from_bag = np.genfromtxt(tmp_path / "b" / "localized.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(from_bag["x"], located["x"])
    dataset_args = ["localize", str(database), str(tiny_dataset.root), "--sessions", "2"]
    assert main([*dataset_args, "--no-progress", "--out", str(tmp_path / "d")]) == 0
    reference = np.genfromtxt(tmp_path / "d" / "localized.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(located["x"], reference["x"])


def test_compressed_and_mono_images_become_bgr(tiny_dataset: Dataset, tmp_path: Path) -> None:
    """CompressedImage (PNG: lossless) and mono8 Image messages decode to the same BGR."""
    from gtslam.inputs.bag_writer import BagWriter

    image = tiny_dataset.sessions[0][3].image()
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    path = tmp_path / "kinds_ros2"
    with BagWriter(path, "ros2") as bag:
        ok, png = cv2.imencode(".png", image)
        assert ok
        compressed = bag.message(
            "sensor_msgs/msg/CompressedImage",
            header=bag.header(5, "cam"),
            format="bgr8; png compressed bgr8",
            data=png.ravel(),
        )
        bag.write("/compressed", 5, compressed)
        mono = bag.message(
            "sensor_msgs/msg/Image",
            header=bag.header(6, "cam"),
            height=gray.shape[0],
            width=gray.shape[1],
            encoding="mono8",
            is_bigendian=0,
            step=gray.shape[1],
            data=gray.ravel(),
        )
        bag.write("/mono", 6, mono)
    (frame,) = open_input(path, 0, InputOptions(image_topic="/compressed")).frames()
    np.testing.assert_array_equal(frame.load(), image)
    assert frame.timestamp_ns == 5
    (frame,) = open_input(path, 0, InputOptions(image_topic="/mono")).frames()
    np.testing.assert_array_equal(frame.load(), cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))


def test_an_image_that_cannot_be_converted_is_named(tmp_path: Path) -> None:
    from gtslam.inputs.bag_writer import BagWriter

    path = tmp_path / "bad.bag"
    with BagWriter(path, "ros1") as bag:
        broken = bag.message(
            "sensor_msgs/msg/CompressedImage",
            header=bag.header(1, "cam"),
            format="png",
            data=np.frombuffer(b"not a png at all", dtype=np.uint8),
        )
        bag.write("/camera/image/compressed", 1, broken)
    with pytest.raises(DatasetError, match="message 0: an empty or undecodable image"):
        open_input(path, 0, InputOptions())


def test_odometry_topic_and_base_frame_options(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    """--odom-topic must name an odometry topic of the bag; a --base-frame that /tf_static does
    not chain to the images' frame gives no mounting (the run then asks for one)."""
    with pytest.raises(ConfigError, match=r"--odom-topic /wheels is not a nav_msgs/Odometry"):
        open_input(recordings / "s0_ros2", 0, InputOptions(odom_topic="/wheels"))
    chosen = open_input(recordings / "s0_ros2", 0, InputOptions(odom_topic="/odom"))
    assert chosen.odometry is not None
    assert chosen.odometry.topic == "/odom"
    assert open_input(recordings / "s0.bag", 0, InputOptions()).mounting is not None
    elsewhere = open_input(recordings / "s0.bag", 0, InputOptions(base_frame="chassis"))
    assert elsewhere.mounting is None
    unmounted = tmp_path / "cam.yaml"
    write_calibration(unmounted, tiny_dataset.camera, "ros")
    unmounted.write_text(unmounted.read_text().split("mount:")[0])
    with pytest.raises(DatasetError, match="record /tf_static from the robot frame"):
        input_camera([elsewhere], read_calibration(unmounted), None)


def test_rosbags_is_imported_only_for_a_bag(recordings: Path) -> None:
    """The ``gtslam[ros]`` extra stays unimported by gtslam, its command line and runs over
    videos and folders; a bag input imports it."""
    import subprocess
    import sys

    code = (
        "import sys, gtslam, gtslam.cli, gtslam.inputs\n"
        "from gtslam.inputs import InputOptions, open_input\n"
        f"open_input({str(recordings / 's0.mkv')!r}, 0, InputOptions())\n"
        f"open_input({str(recordings / 's0_images')!r}, 0, InputOptions())\n"
        "print('rosbags' in sys.modules)\n"
        f"open_input({str(recordings / 's0.bag')!r}, 0, InputOptions())\n"
        "print('rosbags' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.split() == ["False", "True"]


def test_an_interrupted_addition_to_a_map_resumes_with_first_session(
    recordings: Path, tiny_dataset: Dataset, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A session cut short (here by --end, as by a crash) is continued with --resume and
    --first-session; --resume alone, numbering from 0, refuses rather than feeding nothing.
    Later runs on the map take its camera when no --camera is given."""
    database = str(tmp_path / "m.db")
    common = ["--method", "kld", "--map", database, "--no-progress"]
    first = [str(recordings / "s0.mkv"), "--camera", str(tiny_dataset.root)]
    assert main(["run", *first, *common, "--out", str(tmp_path / "a")]) == 0
    second = str(recordings / "s1.mkv")
    assert main(["run", second, "--end", "5", *common, "--out", str(tmp_path / "b")]) == 0
    caplog.clear()
    assert main(["run", second, *common, "--resume", "--out", str(tmp_path / "c")]) == 1
    assert "does not include the map's last session 1 (5 frames)" in caplog.text
    assert "--first-session 1" in caplog.text
    resumed = ["run", second, *common, "--resume", "--first-session", "1"]
    assert main([*resumed, "--out", str(tmp_path / "d")]) == 0
    frames = np.genfromtxt(tmp_path / "d" / "frames.csv", delimiter=",", names=True)
    assert frames["frame"][frames["session"] == 1].tolist() == list(range(12))
