"""Reading and writing the authors' dataset layout: round trips and every malformed case."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam import Camera, Dataset, DatasetError, Frame, OutputError
from gtslam.camera import R_CO
from gtslam.layout import format_pose, parse_pose
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

WIDTH, HEIGHT = 64, 48
Image = NDArray[np.uint8]


def body_mounting(
    pitch_rad: float = math.pi / 2 - 0.05, height_m: float = 0.72
) -> NDArray[np.float64]:
    """A downward camera in the body convention: Ry(pitch) (x, the optical axis, points down)."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    T = np.eye(4)
    T[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    T[:3, 3] = [0.12, -0.03, height_m]
    return T


def make_camera(T_RC: NDArray[np.float64] | None = None) -> Camera:
    K = np.array([[61.5, 0.25, 31.7], [0.0, 60.5, 24.2], [0.0, 0.0, 1.0]])
    return Camera(K, body_mounting() if T_RC is None else T_RC, WIDTH, HEIGHT)


def random_frames(rng: np.random.Generator, count: int) -> list[tuple[Image, tuple[float, ...]]]:
    images = rng.integers(0, 256, size=(count, HEIGHT, WIDTH, 3), dtype=np.uint8)
    poses = rng.uniform([-5.0, -5.0, -math.pi], [5.0, 5.0, math.pi], size=(count, 3))
    return [(image, tuple(pose)) for image, pose in zip(images, poses, strict=True)]


@pytest.fixture
def content(rng: np.random.Generator) -> dict[int, list[tuple[Image, tuple[float, ...]]]]:
    """Three sessions with a gap in the numbering, frames of varying count."""
    return {0: random_frames(rng, 4), 2: random_frames(rng, 3), 5: random_frames(rng, 1)}


@pytest.fixture
def root(tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]) -> Path:
    Dataset.write(tmp_path / "data", make_camera(), content.items())
    return tmp_path / "data"


def test_round_trip_is_exact(
    tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    camera = make_camera()
    written = Dataset.write(tmp_path / "data", camera, content.items())
    dataset = Dataset.open(tmp_path / "data")
    assert dataset.camera == camera == written.camera
    assert (dataset.camera.width, dataset.camera.height) == (WIDTH, HEIGHT)
    assert [s.session for s in dataset.sessions] == [0, 2, 5]
    assert dataset.frame_count == 8
    assert dataset.vocabulary_path is None
    for session in dataset.sessions:
        expected = content[session.session]
        assert len(session) == len(expected)
        np.testing.assert_allclose(
            session.poses(), [pose for _, pose in expected], rtol=0, atol=1e-12
        )
        for frame, (image, pose) in zip(session, expected, strict=True):
            assert frame.session == session.session
            assert frame.image_path.is_absolute()
            assert frame.pose[:2] == pose[:2]  # printed with repr: bit-exact
            assert np.array_equal(frame.image(), image)
        assert [frame.index for frame in session] == list(range(len(expected)))
    assert dataset.session(2) is dataset.sessions[1]


def test_write_consumes_images_one_at_a_time(tmp_path: Path, rng: np.random.Generator) -> None:
    root = tmp_path / "data"

    def frames() -> Iterator[tuple[Image, tuple[float, float, float]]]:
        for index, (image, _) in enumerate(random_frames(rng, 5)):
            if index > 0:  # the previous image is on disk before the next one is asked for
                # (in the new folder that takes the name `data` once the dataset is complete)
                written = tmp_path.glob(f".data.new.*/session_3/{index - 1:06d}.png")
                assert len(list(written)) == 1
            yield image, (0.1 * index, 0.0, 0.0)

    dataset = Dataset.write(root, make_camera(), iter([(3, frames())]))
    assert len(dataset.session(3)) == 5


def test_write_accepts_strided_views(tmp_path: Path, rng: np.random.Generator) -> None:
    wide = rng.integers(0, 256, size=(HEIGHT, 2 * WIDTH, 3), dtype=np.uint8)
    view = wide[:, ::-2]  # negative, non-unit stride
    dataset = Dataset.write(tmp_path / "data", make_camera(), [(0, [(view, (0.0, 0.0, 0.0))])])
    assert np.array_equal(dataset.session(0)[0].image(), view)


def test_written_files_follow_the_authors_format(root: Path) -> None:
    lines = (root / "path0_meters.txt").read_text().splitlines()
    assert lines[0] == "session_0/000000.png"
    values = [float(v) for v in lines[1].split(" ")]
    assert len(values) == 9
    assert values[6:] == [0.0, 0.0, 1.0]
    pose = np.array(values).reshape(3, 3)
    assert pose[0, 0] == pose[1, 1]
    assert pose[0, 1] == -pose[1, 0]
    K_rows = (root / "camera_matrix.txt").read_text().splitlines()
    assert [len(row.split(" ")) for row in K_rows] == [3, 3, 3]
    assert np.array_equal(np.loadtxt(root / "camera_pose.txt"), make_camera().T_RC)


@given(
    x=st.floats(-1e4, 1e4),
    y=st.floats(-1e4, 1e4),
    theta=st.floats(-math.pi, math.pi),
)
def test_pose_lines_round_trip(x: float, y: float, theta: float) -> None:
    parsed = parse_pose(Path("p.txt"), 2, format_pose((x, y, theta)))
    assert parsed[:2] == (x, y)
    difference = math.remainder(parsed[2] - theta, 2 * math.pi)
    assert abs(difference) <= 1e-12


def test_starred_pose_lines_are_dropped_and_indices_renumbered(
    root: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    path_file = root / "path0_meters.txt"
    lines = path_file.read_text().splitlines()
    lines[3] = "*" + lines[3]  # frame 1: a leading star, as the authors mark unreliable poses
    lines[5] = lines[5].replace(" ", " * ", 1)  # frame 2: a star anywhere in the line counts
    path_file.write_text("\n".join(lines) + "\n")
    session = Dataset.open(root).session(0)
    assert [frame.index for frame in session] == [0, 1]
    assert [frame.image_path.name for frame in session] == ["000000.png", "000003.png"]
    kept = [content[0][0], content[0][3]]
    np.testing.assert_allclose(session.poses(), [pose for _, pose in kept], atol=1e-12)
    assert np.array_equal(session[1].image(), kept[1][0])


def test_crlf_line_endings_and_trailing_blank_lines_are_accepted(root: Path) -> None:
    before = Dataset.open(root)
    for name in ("path0_meters.txt", "camera_matrix.txt", "camera_pose.txt"):
        file = root / name
        file.write_bytes(file.read_bytes().replace(b"\n", b"\r\n") + b"\r\n\r\n")
    after = Dataset.open(root)
    assert after.camera == before.camera
    assert np.array_equal(after.session(0).poses(), before.session(0).poses())


def replace_line(file: Path, line: int, text: str) -> None:
    lines = file.read_text().splitlines()
    lines[line - 1] = text
    file.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 4, "1 0 0.5 0 1 abc 0 0 1"),
            r"path0_meters\.txt:4: non-numeric value 'abc'",
            id="non-numeric pose",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 6, "1 0 0.5 0 1 0.5 0 0"),
            r"path0_meters\.txt:6: expected 9 pose values .*got 8",
            id="8 values",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 2, "1 0 0.5 0 1 nan 0 0 1"),
            r"path0_meters\.txt:2: non-finite value 'nan'",
            id="NaN pose",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 2, "1.5 0 0.5 0 1 0.5 0 0 1"),
            r"path0_meters\.txt:2: not a rigid SE\(2\) pose: the rotation block is not orthonormal",
            id="scaled rotation",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 2, "1 0 0.5 0 -1 0.5 0 0 1"),
            r"path0_meters\.txt:2: not a rigid SE\(2\) pose: .*reflection",
            id="reflection",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 8, "1 0 0.5 0 1 0.5 0.2 0 1"),
            r"path0_meters\.txt:8: not a rigid SE\(2\) pose: the last row is 0.2 0 1",
            id="last row",
        ),
        pytest.param(
            lambda r: (r / "path2_meters.txt").write_text(
                (r / "path2_meters.txt").read_text() + "session_2/000000.png\n"
            ),
            r"path2_meters\.txt:7: odd number of lines \(7\)",
            id="odd line count",
        ),
        pytest.param(
            lambda r: replace_line(r / "path0_meters.txt", 3, "   "),
            r"path0_meters\.txt:3: empty image path",
            id="empty image path",
        ),
        pytest.param(
            lambda r: (r / "session_2" / "000001.png").unlink(),
            r"path2_meters\.txt:3: image session_2/000001\.png does not exist",
            id="missing image",
        ),
        pytest.param(
            lambda r: replace_line(r / "path5_meters.txt", 2, "* " + "1 0 0 0 1 0 0 0 1"),
            r"path5_meters\.txt: the session has no frames \(1 pairs, all marked with '\*'\)",
            id="empty session",
        ),
        pytest.param(
            lambda r: (r / "path5_meters.txt").write_text(""),
            r"path5_meters\.txt: the session has no frames$",
            id="empty path file",
        ),
        pytest.param(
            lambda r: (r / "path0_meters.txt").write_bytes(b"\xff\xfe\x00garbage"),
            r"path0_meters\.txt: not a UTF-8 text file",
            id="binary path file",
        ),
        pytest.param(
            lambda r: (r / "camera_matrix.txt").unlink(),
            r"camera_matrix\.txt: missing camera file",
            id="missing camera_matrix.txt",
        ),
        pytest.param(
            lambda r: (r / "camera_pose.txt").unlink(),
            r"camera_pose\.txt: missing camera file",
            id="missing camera_pose.txt",
        ),
        pytest.param(
            lambda r: (r / "camera_matrix.txt").write_text("60 0 32\n0 60 24\n"),
            r"camera_matrix\.txt:2: expected a 3x3 matrix, got 2 rows",
            id="K with 2 rows",
        ),
        pytest.param(
            lambda r: (r / "camera_matrix.txt").write_text("60 0 32 1\n0 60 24\n0 0 1\n"),
            r"camera_matrix\.txt:1: expected 3 values, got 4",
            id="K with 4 columns",
        ),
        pytest.param(
            lambda r: (r / "camera_matrix.txt").write_text("60 0 32\n0 60 24\n0 0 2\n"),
            r"camera_matrix\.txt: K must be \[\[fx, s, cx\], \[0, fy, cy\], \[0, 0, 1\]\]",
            id="K last row",
        ),
        pytest.param(
            lambda r: (r / "camera_matrix.txt").write_text("-60 0 32\n0 60 24\n0 0 1\n"),
            r"camera_matrix\.txt: the focal lengths fx = -60, fy = 60 must be > 0",
            id="negative focal length",
        ),
        pytest.param(
            lambda r: replace_line(r / "camera_pose.txt", 3, "-1 0 x 0.72"),
            r"camera_pose\.txt:3: non-numeric value 'x'",
            id="non-numeric T_RC",
        ),
        pytest.param(
            lambda r: (r / "camera_pose.txt").write_text("1 0 0\n0 1 0\n0 0 1\n"),
            r"camera_pose\.txt:3: expected a 4x4 matrix, got 3 rows",
            id="3x3 T_RC",
        ),
        pytest.param(
            lambda r: replace_line(r / "camera_pose.txt", 4, "0 0 0 2"),
            r"camera_pose\.txt: T_RC is not a rigid transform: the last row is 0 0 0 2",
            id="T_RC last row",
        ),
        pytest.param(
            lambda r: np.savetxt(r / "camera_pose.txt", body_mounting(height_m=-0.2)),
            r"camera_pose\.txt: the camera height T_RC\[2, 3\] = -0.2 m must be positive",
            id="camera below the floor",
        ),
        pytest.param(
            lambda r: np.savetxt(r / "camera_pose.txt", body_mounting(pitch_rad=0.0)),
            r"camera_pose\.txt: the camera does not look down at the floor in either convention: "
            r"its optical axis is 90° from straight down read as the camera body frame .* and 180°",
            id="camera looking ahead",
        ),
        pytest.param(
            lambda r: (r / "session_0" / "000000.png").write_bytes(b"not a png at all"),
            r"session_0/000000\.png: cannot decode the image .*path0_meters\.txt:1\)",
            id="corrupt first image",
        ),
    ],
)
def test_malformed_dataset_is_refused_naming_file_and_line(
    root: Path, edit: object, message: str
) -> None:
    assert callable(edit)
    edit(root)
    with pytest.raises(DatasetError, match=message):
        Dataset.open(root)


def test_no_path_files_or_no_directory(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"no session path files \(path\{K\}_meters\.txt\)"):
        Dataset.open(tmp_path)
    with pytest.raises(DatasetError, match="not a directory"):
        Dataset.open(tmp_path / "absent")


def test_sessions_can_be_selected(root: Path) -> None:
    dataset = Dataset.open(root, sessions=[5, 0])
    assert [s.session for s in dataset.sessions] == [0, 5]
    with pytest.raises(DatasetError, match="no session 1, 3; the dataset has sessions 0, 2, 5"):
        Dataset.open(root, sessions=[1, 3, 0])
    with pytest.raises(ValueError, match="at least one session"):
        Dataset.open(root, sessions=[])


def test_corrupt_image_is_reported_when_decoded(root: Path) -> None:
    (root / "session_0" / "000002.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(200)))
    dataset = Dataset.open(root)  # existence is checked at open time, content when decoded
    frame = dataset.session(0)[2]
    pattern = (
        r"session_0/000002\.png: cannot decode the image .*\(listed at .*path0_meters\.txt:5\)"
    )
    with pytest.raises(DatasetError, match=pattern):
        frame.image()
    assert dataset.session(0)[1].image().shape == (HEIGHT, WIDTH, 3)


def test_image_of_a_different_size_is_reported(root: Path, rng: np.random.Generator) -> None:
    small = rng.integers(0, 256, size=(24, 32, 3), dtype=np.uint8)
    assert cv2.imwrite(str(root / "session_2" / "000002.png"), small)
    dataset = Dataset.open(root)
    pattern = r"session_2/000002\.png: the image is 32x24 pixels but the dataset's images are 64x48"
    with pytest.raises(DatasetError, match=pattern):
        dataset.session(2)[2].image()


def test_image_deleted_after_open(root: Path) -> None:
    dataset = Dataset.open(root)
    (root / "session_5" / "000000.png").unlink()
    with pytest.raises(DatasetError, match=r"000000\.png: image file does not exist"):
        dataset.session(5)[0].image()


def test_verify_lists_every_bad_image(root: Path, rng: np.random.Generator) -> None:
    Dataset.open(root).verify(progress=False)
    (root / "session_0" / "000003.png").write_bytes(b"garbage")
    assert cv2.imwrite(str(root / "session_2" / "000000.png"), np.zeros((4, 4, 3), np.uint8))
    dataset = Dataset.open(root)
    with pytest.raises(DatasetError) as caught:
        dataset.verify(progress=False)
    text = str(caught.value)
    assert "2 of 8 images are bad" in text
    assert "session_0/000003.png: cannot decode" in text
    assert "session_2/000000.png: the image is 4x4 pixels" in text


def test_optical_frame_mounting_is_explained_or_converted(root: Path) -> None:
    T_body = body_mounting()
    T_optical = T_body.copy()
    T_optical[:3, :3] = T_body[:3, :3] @ R_CO  # the same camera, optical-frame convention
    np.savetxt(root / "camera_pose.txt", T_optical, fmt="%.17g")
    with pytest.raises(DatasetError) as caught:
        Dataset.open(root)
    text = str(caught.value)
    assert "camera_pose.txt" in text
    assert "optical frame" in text
    assert "camera body frame (x along the optical axis, y left, z up" in text
    assert "R_body = R_optical @ R_COᵀ" in text
    assert "camera_frame='optical'" in text
    converted = Dataset.open(root, camera_frame="optical").camera.T_RC
    np.testing.assert_allclose(converted, T_body, rtol=0, atol=1e-15)


def test_body_frame_mounting_opened_as_optical_is_refused(root: Path) -> None:
    with pytest.raises(DatasetError, match="already in the camera body frame"):
        Dataset.open(root, camera_frame="optical")
    with pytest.raises(ValueError, match="camera_frame must be 'body' or 'optical'"):
        Dataset.open(root, camera_frame="camera")  # type: ignore[arg-type]


def test_write_refuses_a_non_empty_directory(
    tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    root = tmp_path / "data"
    root.mkdir()
    keep = root / "notes.txt"
    keep.write_text("mine")
    with pytest.raises(FileExistsError, match="is not empty; pass overwrite=True"):
        Dataset.write(root, make_camera(), content.items())
    assert sorted(p.name for p in root.iterdir()) == ["notes.txt"]
    # A folder holding files gtslam did not write is refused even with overwrite (issue 22).
    with pytest.raises(OutputError, match="is not an output of gtslam dataset"):
        Dataset.write(root, make_camera(), content.items(), overwrite=True)
    assert keep.read_text() == "mine"

    keep.unlink()
    Dataset.write(root, make_camera(), content.items())
    replaced = Dataset.write(root, make_camera(), [(7, content[2])], overwrite=True)
    assert [s.session for s in replaced.sessions] == [7]  # replaced whole: nothing stale
    assert sorted(p.name for p in root.iterdir()) == [
        ".gtslam-output.json",
        "camera_matrix.txt",
        "camera_pose.txt",
        "path7_meters.txt",
        "session_7",
    ]


def test_write_copies_the_vocabulary(
    tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    vocabulary = tmp_path / "vocab.yml"
    vocabulary.write_text("%YAML:1.0\nvocabulary: {k: 9}\n")
    dataset = Dataset.write(
        tmp_path / "data", make_camera(), content.items(), vocabulary=vocabulary
    )
    assert dataset.vocabulary_path == tmp_path / "data" / "vocabulary.bow"
    assert dataset.vocabulary_path.read_text() == vocabulary.read_text()
    again = Dataset.write(
        dataset.root,
        make_camera(),
        content.items(),
        overwrite=True,
        vocabulary=dataset.vocabulary_path,
    )
    assert again.vocabulary_path is not None
    assert again.vocabulary_path.read_text() == vocabulary.read_text()
    with pytest.raises(FileNotFoundError, match="vocabulary file"):
        Dataset.write(tmp_path / "other", make_camera(), content.items(), vocabulary=tmp_path / "x")


def test_jpeg_images_are_written_and_read(
    tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    dataset = Dataset.write(tmp_path / "data", make_camera(), content.items(), image_format="jpg")
    frame = dataset.session(0)[0]
    assert frame.image_path.suffix == ".jpg"
    assert frame.image().shape == (HEIGHT, WIDTH, 3)


@pytest.mark.parametrize(
    ("sessions", "message"),
    [
        ([(0, [(np.zeros((HEIGHT, WIDTH), np.uint8), (0, 0, 0))])], r"BGR uint8 of shape"),
        ([(0, [(np.zeros((HEIGHT, WIDTH, 3), np.float32), (0, 0, 0))])], r"got float32"),
        ([(0, [(np.zeros((HEIGHT + 1, WIDTH, 3), np.uint8), (0, 0, 0))])], r"shape \(48, 64, 3\)"),
        ([(0, [(np.zeros((HEIGHT, WIDTH, 3), np.uint8), (0, math.nan, 0))])], "three finite"),
        ([(0, [(np.zeros((HEIGHT, WIDTH, 3), np.uint8), (0, 0))])], "three finite"),
        ([(0, [])], "session 0 has no frames"),
        ([(-1, [])], "distinct integers >= 0"),
        ([(1, [(np.zeros((HEIGHT, WIDTH, 3), np.uint8), (0, 0, 0))]), (1, [])], "distinct"),
        ([], "no sessions to write"),
    ],
)
def test_write_rejects_invalid_input(tmp_path: Path, sessions: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Dataset.write(tmp_path / "data", make_camera(), sessions)  # type: ignore[arg-type]


def test_write_rejects_an_optical_frame_camera(
    tmp_path: Path, content: dict[int, list[tuple[Image, tuple[float, ...]]]]
) -> None:
    T = body_mounting()
    T[:3, :3] = T[:3, :3] @ R_CO
    with pytest.raises(
        ValueError, match=r"camera\.T_RC: T_RC appears to be given for the camera.s opt"
    ):
        Dataset.write(tmp_path / "data", make_camera(T), content.items())
    assert not (tmp_path / "data").exists()


def test_frame_without_size_decodes_any_image(root: Path) -> None:
    path = root / "session_0" / "000000.png"
    frame = Frame(session=0, index=0, image_path=path, pose=(0.0, 0.0, 0.0))
    assert frame.image().shape == (HEIGHT, WIDTH, 3)


def test_summary_and_repr(root: Path) -> None:
    dataset = Dataset.open(root)
    summary = dataset.summary()
    assert re.search(r"3 sessions, 8 frames, images 64x48, camera 0\.720 m above", summary)
    assert "  session 2: 3 frames (path2_meters.txt)" in summary.splitlines()
    assert repr(dataset).endswith("sessions=[0, 2, 5], frames=8, image=64x48)")
    with pytest.raises(KeyError, match="no session 1"):
        dataset.session(1)
