"""Fetching the real dataset, end to end against a fake Hub on 127.0.0.1 (never the network)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fake_hub import FakeHub
from gtslam import Camera, Dataset, DatasetError, FetchError
from gtslam.cli import main
from gtslam.fetch import REPO_ID, fetch_dataset
from gtslam.outputs import MANIFEST

REPO_ROOT = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT = 32, 24


def tiny_camera() -> Camera:
    T_RC = np.eye(4)
    T_RC[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    T_RC[2, 3] = 0.72
    K = np.array([[30.0, 0.0, 16.0], [0.0, 30.0, 12.0], [0.0, 0.0, 1.0]])
    return Camera(K, T_RC, WIDTH, HEIGHT)


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """A two-session dataset with a vocabulary, as the Hub repository holds it under data/."""
    rng = np.random.default_rng(7)
    vocabulary = tmp_path_factory.mktemp("vocab") / "vocabulary.bow"
    vocabulary.write_text("%YAML:1.0\n")
    sessions = [
        (
            number,
            [
                (
                    rng.integers(0, 256, size=(HEIGHT, WIDTH, 3), dtype=np.uint8),
                    (0.1 * i, -0.05 * i, math.radians(10 * i)),
                )
                for i in range(count)
            ],
        )
        for number, count in ((0, 3), (1, 2))
    ]
    root = tmp_path_factory.mktemp("repo") / "data"
    dataset = Dataset.write(root, tiny_camera(), sessions, vocabulary=vocabulary)
    (root / MANIFEST).unlink()  # a Hub repository holds the layout, not gtslam's output manifest
    return dataset


def repository(dataset: Dataset) -> dict[str, bytes]:
    """The repository files: the dataset under data/, plus files the fetcher must not fetch."""
    files = {
        f"data/{path.relative_to(dataset.root).as_posix()}": path.read_bytes()
        for path in sorted(dataset.root.rglob("*"))
        if path.is_file()
    }
    files["README.md"] = b"# Multi-session ground texture data\n"
    files["intermediate/measurements.pkl"] = bytes(4096)
    return files


@pytest.fixture
def hub(source: Dataset) -> Iterator[FakeHub]:
    with FakeHub(REPO_ID, repository(source)) as server:
        yield server


def downloaded(dest: Path) -> list[str]:
    files = (p.relative_to(dest) for p in dest.rglob("*") if p.is_file())
    return sorted(p.as_posix() for p in files if ".cache" not in p.parts)


def assert_same_dataset(fetched: Dataset, source: Dataset) -> None:
    assert fetched.camera == source.camera
    assert [s.session for s in fetched.sessions] == [s.session for s in source.sessions]
    for got, expected in zip(fetched.sessions, source.sessions, strict=True):
        assert np.array_equal(got.poses(), expected.poses())
        for a, b in zip(got, expected, strict=True):
            assert a.image_path.read_bytes() == b.image_path.read_bytes()


def test_fetch_downloads_the_listed_files_and_opens_them(
    tmp_path: Path, hub: FakeHub, source: Dataset, capsys: pytest.CaptureFixture[str]
) -> None:
    dest = tmp_path / "real"
    dataset = fetch_dataset(dest, endpoint=hub.url, progress=False)
    assert capsys.readouterr().err == ""  # progress=False draws no bars
    assert dataset.root == dest / "data"  # located below the download directory
    assert_same_dataset(dataset, source)
    assert dataset.vocabulary_path == dest / "data" / "vocabulary.bow"
    assert dataset.frame_count == 5
    # Only the layout files and the listed images: no README, no 4 KB pickle.
    expected = sorted(f"data/{p}" for p in downloaded(source.root))
    assert downloaded(dest) == expected
    assert ("GET", f"/api/datasets/{REPO_ID}/revision/main") in hub.requests


def test_a_complete_download_reopens_offline(tmp_path: Path, hub: FakeHub, source: Dataset) -> None:
    dest = tmp_path / "real"
    fetch_dataset(dest, endpoint=hub.url, progress=False)
    hub.stop()
    hub.requests.clear()
    again = fetch_dataset(dest, endpoint=hub.url, progress=False)
    assert_same_dataset(again, source)
    assert hub.requests == []


def test_offline_with_an_empty_destination_says_what_to_do(tmp_path: Path, hub: FakeHub) -> None:
    hub.stop()
    with pytest.raises(FetchError) as caught:
        fetch_dataset(tmp_path / "real", endpoint=hub.url, progress=False)
    message = str(caught.value)
    assert "\n" not in message  # one paragraph
    assert message.startswith(f"Cannot download the path and camera files of {REPO_ID}")
    assert hub.url in message
    assert "ConnectError" in message
    assert "rerun the same command" in message
    assert "--synthetic" in message


def test_offline_with_a_partial_download_asks_to_resume(tmp_path: Path, hub: FakeHub) -> None:
    dest = tmp_path / "real"
    partial = fetch_dataset(dest, endpoint=hub.url, sessions=[1], progress=False)
    assert [s.session for s in partial.sessions] == [1]
    assert not (dest / "data" / "session_0").exists()
    hub.stop()
    with pytest.raises(FetchError, match=r"holds an incomplete download .* download resumes"):
        fetch_dataset(dest, endpoint=hub.url, progress=False)


def test_unknown_session_or_revision(tmp_path: Path, hub: FakeHub) -> None:
    with pytest.raises(DatasetError, match="no session 4; the dataset has sessions 0, 1"):
        fetch_dataset(tmp_path / "a", endpoint=hub.url, sessions=[0, 4], progress=False)
    with pytest.raises(FetchError, match=f"has no revision 'v9' of {REPO_ID}"):
        fetch_dataset(tmp_path / "b", endpoint=hub.url, revision="v9", progress=False)


def test_a_repository_in_another_layout_is_reported(tmp_path: Path) -> None:
    files = {"README.md": b"# parquet\n", "data/train-00000.parquet": b"PAR1"}
    with (
        FakeHub(REPO_ID, files) as hub,
        pytest.raises(DatasetError) as caught,
    ):
        fetch_dataset(tmp_path / "real", endpoint=hub.url, progress=False)
    message = str(caught.value)
    assert "no session path file (path{K}_meters.txt) was downloaded" in message
    assert "the repository holds 2 files: README.md, data/train-00000.parquet" in message


def test_two_datasets_in_one_repository_are_reported(tmp_path: Path, source: Dataset) -> None:
    files = repository(source)
    files["copy/path0_meters.txt"] = files["data/path0_meters.txt"]
    with FakeHub(REPO_ID, files) as hub, pytest.raises(DatasetError) as caught:
        fetch_dataset(tmp_path / "real", endpoint=hub.url, progress=False)
    assert "several directories hold session path files (copy, data)" in str(caught.value)


def test_path_files_listing_absent_images_are_reported(tmp_path: Path, source: Dataset) -> None:
    files = repository(source)
    del files["data/session_1/000001.png"]
    with FakeHub(REPO_ID, files) as hub, pytest.raises(DatasetError) as caught:
        fetch_dataset(tmp_path / "real", endpoint=hub.url, progress=False)
    message = str(caught.value)
    assert message.startswith(f"Downloaded {REPO_ID} (revision main) to ")
    assert "path1_meters.txt:3: image session_1/000001.png does not exist" in message


def test_cli_fetch_prints_sessions_and_frame_counts(
    tmp_path: Path, hub: FakeHub, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fetch", str(tmp_path / "real"), "--endpoint", hub.url, "--verify"]) == 0
    out = capsys.readouterr().out
    assert "2 sessions, 5 frames, images 32x24" in out
    assert "  session 0: 3 frames (path0_meters.txt)" in out
    assert "  session 1: 2 frames (path1_meters.txt)" in out


def test_cli_rejects_options_that_synthetic_ignores(tmp_path: Path) -> None:
    assert main(["fetch", str(tmp_path), "--synthetic", "--revision", "abc"]) == 2


def test_cli_synthetic_writes_the_paper_preset(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    source: Dataset,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import gtslam.synthetic as synthetic

    calls = []

    def generate_dataset(dest: str, preset: str, seed: int) -> Dataset:
        calls.append((dest, preset, seed))
        sessions = [(s.session, [(f.image(), f.pose) for f in s]) for s in source.sessions]
        return Dataset.write(dest, source.camera, sessions)

    monkeypatch.setattr(synthetic, "generate_dataset", generate_dataset)
    assert main(["fetch", str(tmp_path / "synth"), "--synthetic"]) == 0
    assert calls == [(str(tmp_path / "synth"), "paper", 0)]
    assert "2 sessions, 5 frames" in capsys.readouterr().out


def run_data_fetch(*args: str, home: Path) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "HF_HOME": str(home),
        "HF_HUB_DISABLE_TELEMETRY": "1",
        "HF_HUB_DISABLE_PROGRESS_BARS": "1",
    }
    env.pop("HF_ENDPOINT", None)
    return subprocess.run(
        [sys.executable, str(REPO_ROOT / "data_fetch.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=home,
        timeout=120,
        check=False,
    )


def test_data_fetch_offline_exits_non_zero_with_one_paragraph(tmp_path: Path) -> None:
    with FakeHub(REPO_ID, {}) as hub:
        url = hub.url  # once stopped, nothing listens on this port
    result = run_data_fetch(str(tmp_path / "real"), "--endpoint", url, home=tmp_path)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    errors = [line for line in lines if not line.startswith("INFO: ")]
    assert len(errors) == 1, result.stderr  # one paragraph, after the progress log
    assert errors[0].startswith(f"ERROR: Cannot download the path and camera files of {REPO_ID}")
    assert result.stdout == ""


def test_data_fetch_downloads_from_the_endpoint(tmp_path: Path, hub: FakeHub) -> None:
    result = run_data_fetch(str(tmp_path / "real"), "--endpoint", hub.url, home=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "2 sessions, 5 frames" in result.stdout
