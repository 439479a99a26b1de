"""Outputs that never mix runs nor touch files gtslam did not write (issue 22, items 4, 6 and
8): an output folder is refused unless it is empty or, with ``--overwrite``, a previous output
of the same command, which is then replaced whole; files are written through nothing planted
and replace only regular files; messages escape control characters."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gtslam import Dataset, OutputError, Vocabulary
from gtslam.cli import main

MANIFEST = ".gtslam-output.json"


def _run(dataset: Dataset, out: Path, *flags: str) -> int:
    argv = ["run", str(dataset.root), "--method", "odometry", "--out", str(out), "--no-progress"]
    return main([*argv, *flags])


def _names(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


# --- item 4: outputs that mix runs --------------------------------------------------------


def test_run_refuses_a_non_empty_folder_and_replaces_its_own_output_whole(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert _run(tiny_dataset, out) == 0
    assert {"poses_s0.tum", "poses_s1.tum", "poses_s2.tum"} <= _names(out)
    before = {name: (out / name).read_bytes() for name in _names(out) if (out / name).is_file()}
    assert _run(tiny_dataset, out, "--sessions", "1") == 1  # refused: the folder is not empty
    assert {n: (out / n).read_bytes() for n in before} == before
    assert _run(tiny_dataset, out, "--sessions", "1", "--overwrite") == 0
    assert "poses_s0.tum" not in _names(out)  # nothing of the older run is left beside
    assert "poses_s1.tum" in _names(out)
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["command"] == "run"
    assert set(manifest["entries"]) == _names(out) - {MANIFEST}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_overwrite_never_replaces_a_folder_holding_other_files(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert _run(tiny_dataset, out) == 0
    (out / "notes.txt").write_text("mine")
    assert _run(tiny_dataset, out, "--overwrite") == 1
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "poses.csv").is_file()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "poses.csv").write_text("a user's own file")
    assert _run(tiny_dataset, foreign, "--overwrite") == 1  # no manifest: not gtslam's
    assert (foreign / "poses.csv").read_text() == "a user's own file"


def test_evaluate_refuses_a_non_empty_folder_before_any_work(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    out.mkdir()
    (out / "table.md").write_text("a user's table")
    argv = ["evaluate", str(tiny_dataset.root), "--methods", "odometry", "--out", str(out)]
    argv += ["--timing-methods", "none", "--no-progress"]
    assert main(argv) == 1
    assert main([*argv, "--overwrite"]) == 1
    assert _names(out) == {"table.md"}
    (out / "table.md").unlink()
    assert main(argv) == 0
    first = _names(out)
    assert main([*argv, "--overwrite"]) == 0
    assert _names(out) == first


def test_synth_overwrite_keeps_a_users_files(tmp_path: Path) -> None:
    out = tmp_path / "data"
    argv = ["synth", str(out), "--preset", "tiny", "--no-progress"]
    assert main(argv) == 0
    notes = out / "session_notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("mine")
    (out / "path9_meters.txt").write_text("my own path file\n")
    assert main([*argv, "--overwrite"]) == 1
    assert (notes / "todo.txt").read_text() == "mine"
    assert (out / "path9_meters.txt").read_text() == "my own path file\n"


def test_bench_replaces_its_own_previous_output(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    argv = ["bench", "--preset", "tiny", "--frames", "0", "--window", "4", "--out", str(out)]
    assert main([*argv, "--compare-frames", "12", "--no-progress"]) == 0
    assert (out / "compare_paper.csv").is_file()
    assert main([*argv, "--compare-frames", "10", "--no-progress"]) == 0  # twice in a row
    (out / "mine.txt").write_text("mine")
    assert main([*argv, "--compare-frames", "10", "--no-progress"]) == 1
    assert (out / "mine.txt").read_text() == "mine"


def test_demo_runs_twice_in_a_row_and_refuses_a_foreign_report(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    (tmp_path / "data").symlink_to(tiny_dataset.root, target_is_directory=True)
    argv = ["demo", "--out", str(tmp_path), "--jobs", "2", "--timing-methods", "none"]
    assert main([*argv, "--no-progress"]) == 0
    assert main([*argv, "--no-progress"]) == 0  # `make demo` twice
    assert (tmp_path / "report" / "report.md").is_file()
    (tmp_path / "report" / "mine.txt").write_text("mine")
    assert main([*argv, "--no-progress"]) == 1
    assert (tmp_path / "report" / "mine.txt").read_text() == "mine"


def test_dataset_write_fails_whole(tmp_path: Path, tiny_dataset: Dataset) -> None:
    image = tiny_dataset.sessions[0][0].image()
    sessions = [(0, [(image, (0.0, 0.0, 0.0))]), (1, [(image[:10], (0.0, 0.0, 0.0))])]
    with pytest.raises(ValueError, match="session 1, frame 0"):
        Dataset.write(tmp_path / "data", tiny_dataset.camera, sessions)
    assert list(tmp_path.iterdir()) == []  # nothing half-written is left


# --- item 6: nothing planted is followed, only regular files are replaced ---------------


def _vocabulary(rng: np.random.Generator) -> Vocabulary:
    images = [rng.integers(0, 256, (50, 32), dtype=np.uint8) for _ in range(3)]
    return Vocabulary.train(images, k=3, levels=2)


def test_saving_never_writes_through_a_planted_temporary_file(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    out = tmp_path / "vocabulary.bow"
    Path(f"{out}.tmp").symlink_to(victim)
    vocabulary = _vocabulary(rng)
    vocabulary.save(out)
    assert victim.read_text() == "keep me"
    assert Vocabulary.load(out) == vocabulary


@pytest.mark.parametrize("kind", ["symlink", "fifo", "folder"])
def test_saving_replaces_only_a_regular_file(
    kind: str, tmp_path: Path, rng: np.random.Generator
) -> None:
    victim = tmp_path / "precious.txt"
    victim.write_text("keep me")
    out = tmp_path / "vocabulary.bow"
    if kind == "symlink":
        out.symlink_to(victim)
    elif kind == "fifo":
        os.mkfifo(out)
    else:
        out.mkdir()
    with pytest.raises(OutputError, match="replaces only regular files"):
        _vocabulary(rng).save(out)
    assert victim.read_text() == "keep me"
    assert out.is_symlink() == (kind == "symlink")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["precious.txt", "vocabulary.bow"]


def test_vocab_command_refuses_a_target_that_is_not_a_regular_file(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    out = tmp_path / "vocabulary.bow"
    os.mkfifo(out)
    argv = ["vocab", str(tiny_dataset.root), str(out), "--k", "3", "--levels", "2"]
    assert main([*argv, "--no-progress"]) == 1
    assert not out.is_file()


# --- item 8: control characters in file names are escaped ---------------------------------


def test_control_characters_in_file_names_are_escaped(
    tiny_dataset: Dataset, tmp_path: Path
) -> None:
    data = tmp_path / "data"
    shutil.copytree(tiny_dataset.root, data)
    path_file = data / "path1_meters.txt"
    lines = path_file.read_text().splitlines()
    lines[2] = "session_1/\x1b]2;owned\x07\x1b[2J.png"  # the second image: missing, and a trap
    path_file.write_text("\n".join(lines) + "\n")
    argv = ["run", str(data), "--method", "odometry", "--out", str(tmp_path / "out")]
    done = subprocess.run(
        [sys.executable, "-m", "gtslam", *argv, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 1
    assert not {"\x1b", "\x07"} & set(done.stderr)
    assert "session_1/\\x1b]2;owned\\x07\\x1b[2J.png does not exist" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1  # one line, no traceback


def test_error_messages_escape_control_characters() -> None:
    from gtslam import DatasetError

    error = DatasetError("a\x1b[31mred\u202eb\udcff\n")
    assert str(error) == "a\\x1b[31mred\\u202eb\\xff\\x0a"
