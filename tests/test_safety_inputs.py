"""Inputs that cannot vanish, reach outside the dataset or exhaust memory (issues 22 and 23,
items 5, 7, 9, 10 and 17): path files that are not files and truncated images are errors, a
dataset reads nothing outside its folder unless allowed, image headers are checked before
decoding, and a compressed vocabulary inflates no further than its header allows."""

from __future__ import annotations

import gzip
import logging
import os
import shutil
import struct
import tracemalloc
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from gtslam import Dataset, DatasetError, FormatError, Vocabulary
from gtslam.cli import main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


@pytest.fixture
def data(tiny_dataset: Dataset, tmp_path: Path) -> Path:
    """A copy of the tiny dataset to spoil."""
    root = tmp_path / "data"
    shutil.copytree(tiny_dataset.root, root)
    return root


def _png(width: int, height: int, depth: int = 8, color: int = 2, body: bytes = b"") -> bytes:
    """A PNG file of that header, with ``body`` as its IDAT data (no pixels by default)."""

    def chunk(kind: bytes, payload: bytes) -> bytes:
        crc = zlib.crc32(kind + payload)
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, depth, color, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", body) + chunk(b"IEND", b"")
    )


def _relist(root: Path, session: int, position: int, image: str) -> None:
    """Make path file ``session`` list ``image`` as its frame ``position``."""
    path_file = root / f"path{session}_meters.txt"
    lines = path_file.read_text().splitlines()
    lines[2 * position] = image
    path_file.write_text("\n".join(lines) + "\n")


# --- item 5: inputs that vanish -------------------------------------------------------------


@pytest.mark.parametrize("kind", ["dangling", "loop", "folder"])
def test_a_path_file_that_is_not_a_file_is_an_error(kind: str, data: Path) -> None:
    path_file = data / "path1_meters.txt"
    path_file.unlink()
    if kind == "dangling":
        path_file.symlink_to(data / "gone.txt")
    elif kind == "loop":
        path_file.symlink_to(path_file)
    else:
        path_file.mkdir()
    expected = {"dangling": "dangling symbolic link", "loop": "loop", "folder": "is a folder"}
    with pytest.raises(DatasetError, match=rf"path1_meters\.txt: .*{expected[kind]}"):
        Dataset.open(data)
    argv = ["run", str(data), "--method", "odometry", "--out", str(data.parent / "out")]
    assert main([*argv, "--no-progress"]) == 1  # not a run with a session missing


@pytest.mark.parametrize("suffix", [".jpg", ".png"])
def test_a_truncated_image_is_an_error_naming_it(suffix: str, data: Path) -> None:
    image = cv2.imread(str(data / "session_0" / "000003.png"))
    name = f"session_0/cut{suffix}"
    assert cv2.imwrite(str(data / name), image)
    content = (data / name).read_bytes()
    (data / name).write_bytes(content[: int(len(content) * 0.4)])
    _relist(data, 0, 3, name)
    frame = Dataset.open(data).session(0)[3]
    with pytest.raises(DatasetError, match=rf"cut\{suffix}: .*cut short.*path0_meters\.txt:7"):
        frame.image()


# --- item 7: reads outside the dataset ---------------------------------------------------


@pytest.mark.parametrize("how", ["absolute", "dotdot", "symlink"])
def test_images_outside_the_dataset_are_refused_unless_allowed(
    how: str, data: Path, tiny_dataset: Dataset
) -> None:
    outside = data.parent / "secret.png"
    shutil.copyfile(tiny_dataset.sessions[0][0].image_path, outside)
    if how == "absolute":
        name = str(outside)
    elif how == "dotdot":
        name = "session_0/../../secret.png"
    else:
        (data / "session_0" / "link.png").symlink_to(outside)
        name = "session_0/link.png"
    _relist(data, 0, 1, name)
    with pytest.raises(DatasetError, match=r"path0_meters\.txt:3: image .* (lies|leads) out"):
        Dataset.open(data)
    argv = ["run", str(data), "--method", "odometry", "--no-progress"]
    assert main([*argv, "--out", str(data.parent / "refused")]) == 1
    assert not (data.parent / "refused").exists()
    allowed = Dataset.open(data, allow_outside=True)
    assert allowed.session(0)[1].image().shape == (180, 320, 3)
    assert main([*argv, "--allow-outside", "--out", str(data.parent / "allowed")]) == 0


def test_whether_a_file_outside_exists_is_not_revealed(data: Path) -> None:
    (data.parent / "present.png").write_bytes(b"anything")
    messages = []
    for target in (data.parent / "missing.png", data.parent / "present.png"):
        _relist(data, 0, 1, str(target))
        with pytest.raises(DatasetError) as caught:
            Dataset.open(data)
        messages.append(str(caught.value).replace(target.name, "TARGET"))
    assert messages[0] == messages[1]
    assert "does not exist" not in messages[0]


def test_camera_files_and_vocabulary_outside_are_refused(data: Path, tmp_path: Path) -> None:
    elsewhere = tmp_path / "camera_matrix.txt"
    (data / "camera_matrix.txt").rename(elsewhere)
    (data / "camera_matrix.txt").symlink_to(elsewhere)
    with pytest.raises(DatasetError, match=r"camera_matrix\.txt leads out"):
        Dataset.open(data)
    assert Dataset.open(data, allow_outside=True).camera.width == 320


# --- item 9: image bombs ---------------------------------------------------------------------


def test_a_frame_of_another_size_is_refused_from_its_header(data: Path) -> None:
    (data / "session_1" / "bomb.png").write_bytes(_png(30_000, 30_000))
    _relist(data, 1, 2, "session_1/bomb.png")
    frame = Dataset.open(data).session(1)[2]
    with pytest.raises(
        DatasetError, match="30000x30000 pixels but the dataset's images are 320x180"
    ):
        frame.image()


@pytest.mark.parametrize("side", [30_000, 40_000])
def test_a_huge_first_image_is_refused_before_decoding(side: int, data: Path) -> None:
    (data / "session_0" / "000000.png").write_bytes(_png(side, side))
    with pytest.raises(DatasetError, match=f"claims {side}x{side} pixels, more than the"):
        Dataset.open(data)


def test_the_first_image_must_fit_the_camera(data: Path) -> None:
    small = np.zeros((100, 100, 3), np.uint8)  # the principal point (159.8, 89) lies outside
    assert cv2.imwrite(str(data / "session_0" / "000000.png"), small)
    with pytest.raises(
        DatasetError, match=r"100x100 pixels, so it does not contain the principal point"
    ):
        Dataset.open(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    prefix=st.sampled_from([b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR", b"\xff\xd8", b""]),
    body=st.binary(max_size=200),
    width=st.integers(0, 2**32 - 1),
    height=st.integers(0, 2**32 - 1),
)
def test_any_image_bytes_give_an_image_or_a_dataset_error(
    prefix: bytes, body: bytes, width: int, height: int, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from gtslam.imagefile import MAX_IMAGE_PIXELS, load_image, read_header

    path = tmp_path_factory.mktemp("fuzz") / "image"
    sized = struct.pack(">II", width, height) if prefix.endswith(b"IHDR") else b""
    path.write_bytes(prefix + sized + body)
    try:
        header = read_header(path)
    except DatasetError:
        return
    assert min(header.width, header.height) > 0
    try:
        image = load_image(path)
    except DatasetError:
        return
    assert header.pixels <= MAX_IMAGE_PIXELS
    assert image.shape == (header.height, header.width, 3)


# --- item 10: vocabulary gzip bombs ----------------------------------------------------------


def test_a_gzip_vocabulary_inflates_no_further_than_its_header_allows(tmp_path: Path) -> None:
    path = tmp_path / "vocabulary.bow"
    header = b"%YAML:1.0\n---\nvocabulary:\n   k: 2\n   L: 1\n"
    with gzip.open(path, "wb", compresslevel=9) as handle:
        handle.write(header)
        for _ in range(100):
            handle.write(b" " * 2**20)  # 100 MB of nothing, 100 KB on disk
    assert path.stat().st_size < 2**20
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match=r"inflates beyond .* its vocabulary header allows"):
            Vocabulary.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20


def test_a_gzip_vocabulary_still_loads(tmp_path: Path, rng: np.random.Generator) -> None:
    images = [rng.integers(0, 256, (60, 32), dtype=np.uint8) for _ in range(3)]
    vocabulary = Vocabulary.train(images, k=3, levels=2)
    path = tmp_path / "vocabulary.bow"
    path.write_bytes(gzip.compress(vocabulary.to_bytes()))
    assert Vocabulary.load(path) == vocabulary
    path.write_bytes(gzip.compress(vocabulary.to_bytes())[:-9])
    with pytest.raises(FormatError, match="truncated"):
        Vocabulary.load(path)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["binary", "yaml", "other"]),
    nodes=st.integers(0, 2**32 - 1),
    k=st.integers(0, 50),
    levels=st.integers(0, 50),
    padding=st.integers(0, 3 * 2**20),
    tail=st.binary(max_size=64),
)
def test_any_gzip_vocabulary_inflates_within_its_bound(
    kind: str,
    nodes: int,
    k: int,
    levels: int,
    padding: int,
    tail: bytes,
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    from gtslam.place import MAX_VOCABULARY_BYTES, _promised_bytes

    if kind == "binary":
        head = b"GTSLVOC\0" + struct.pack("<IIIBBI", 1, k, levels, 0, 0, nodes)
    elif kind == "yaml":
        head = f"%YAML:1.0\nvocabulary:\n   k: {k}\n   L: {levels}\n".encode()
    else:
        head = b"hello"
    content = head + b"\0" * padding + tail
    path = tmp_path_factory.mktemp("gz") / "vocabulary.bow"
    path.write_bytes(gzip.compress(content, compresslevel=1))
    promised = _promised_bytes(content[: 1 << 16])
    limit = None if promised is None else min(promised, MAX_VOCABULARY_BYTES)
    with pytest.raises(FormatError) as caught:  # never a valid vocabulary: no checksum
        Vocabulary.load(path)
    beyond = "inflates beyond" in str(caught.value)
    assert beyond == (limit is not None and len(content) > limit)


# --- item 17: conversions announced -------------------------------------------------------


@pytest.mark.parametrize(
    ("convert", "kind"),
    [
        (lambda image: cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), "8-bit gray"),
        (lambda image: image.astype(np.uint16) * 257, "16-bit color"),
    ],
)
def test_gray_and_16_bit_images_are_announced(
    convert: object, kind: str, data: Path, caplog: pytest.LogCaptureFixture
) -> None:
    for path in data.glob("session_*/*.png"):
        assert cv2.imwrite(str(path), convert(cv2.imread(str(path))))  # type: ignore[operator]
    with caplog.at_level(logging.WARNING, logger="gtslam"):
        dataset = Dataset.open(data)
    assert f"the images are {kind}" in caplog.text
    assert dataset.sessions[0][1].image().dtype == np.uint8


def test_an_image_of_another_kind_than_the_first_is_refused(data: Path) -> None:
    path = data / "session_2" / "000004.png"
    assert cv2.imwrite(str(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))
    frame = Dataset.open(data).session(2)[4]
    with pytest.raises(
        DatasetError, match="is 8-bit gray but the dataset's images are 8-bit color"
    ):
        frame.image()


def test_images_are_read_only_from_regular_files(data: Path) -> None:
    target = data / "session_0" / "000005.png"
    target.unlink()
    os.mkfifo(target)  # opening it for reading would wait forever
    with pytest.raises(DatasetError, match=r"image session_0/000005\.png is not a regular file"):
        Dataset.open(data)
