"""``gtslam sweep`` (issue 21): the spec and its grid, the results table and the runs' files,
failed runs, resuming a killed sweep, and the Ray executor against the local one."""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from typing import Any

import pytest
from gtslam import Config, Dataset
from gtslam.cli import main
from gtslam.errors import ConfigError, OutputError
from gtslam.executors import LocalExecutor, RayExecutor, WorkerLostError, parse_executor
from gtslam.sweep import read_spec, sweep
from gtslam.sweep.results import ResultsTable

#: A small grid: two seeds of the tiny preset, a method without loops and one with, and two
#: covariance gates (8 runs of about a second).
TINY_SPEC = """\
presets = ["tiny"]
seeds = [0, 1]
methods = ["odometry", "kld"]

[set]
loop.max_log10_lambda = [-4.0, -3.0]
"""


def _spec(folder: Path, text: str = TINY_SPEC, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def _table(out: Path, timing: bool = False) -> list[dict[str, Any]]:
    """The results table's rows by run name, without the timing columns (``*_s``)."""
    with closing(ResultsTable(out / "results.sqlite")) as table:
        rows = table.rows()
    return [{k: v for k, v in row.items() if timing or not k.endswith("_s")} for row in rows]


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny spec swept once on two local worker processes."""
    folder = tmp_path_factory.mktemp("sweep")
    summary = sweep(_spec(folder), folder / "out", LocalExecutor(2), progress=False)
    assert summary.runs == 8
    assert summary.skipped == 0
    assert not summary.failed
    return summary.out


# --- the spec -----------------------------------------------------------------------------------


def test_the_grid_is_the_cross_product_in_order(tmp_path: Path) -> None:
    spec = read_spec(_spec(tmp_path))
    runs = spec.runs()
    assert len(runs) == 2 * 2 * 2
    assert [(r.seed, r.method, r.overrides[0][1]) for r in runs[:4]] == [
        (0, "odometry", -4.0),
        (0, "odometry", -3.0),
        (0, "kld", -4.0),
        (0, "kld", -3.0),
    ]
    assert len({r.name for r in runs}) == len(runs)
    assert runs[3].config().loop.max_log10_lambda == -3.0
    assert runs[3].config().method == "kld"
    assert spec.swept() == ["seed", "method", "loop.max_log10_lambda"]


def test_dotted_and_nested_keys_and_list_values_are_alike(tmp_path: Path) -> None:
    nested = read_spec(
        _spec(
            tmp_path,
            'presets = ["tiny"]\n[set.session]\nweak_prior_sigmas = [[1.0, 1.0, 0.1], '
            '[2.0, 2.0, 0.2]]\npriors = "first"\n',
            "a.toml",
        )
    )
    dotted = read_spec(
        _spec(
            tmp_path,
            'presets = ["tiny"]\n[set]\n"session.weak_prior_sigmas" = [[1.0, 1.0, 0.1], '
            '[2.0, 2.0, 0.2]]\n"session.priors" = "first"\n',
            "b.toml",
        )
    )
    assert nested.grid == dotted.grid
    assert [r.name for r in nested.runs()] == [r.name for r in dotted.runs()]
    configs = [r.config() for r in nested.runs()]
    assert [c.session.weak_prior_sigmas for c in configs] == [(1.0, 1.0, 0.1), (2.0, 2.0, 0.2)]
    assert all(c.session.priors == "first" for c in configs)
    # A list-valued key given one list is one value, not a grid.
    single = read_spec(
        _spec(tmp_path, 'presets = ["tiny"]\n[set]\nsession.weak_prior_sigmas = [3.0, 3.0, 0.3]\n')
    )
    assert [r.config().session.weak_prior_sigmas for r in single.runs()] == [(3.0, 3.0, 0.3)]


def test_a_sample_is_seeded_and_in_grid_order(tmp_path: Path) -> None:
    full = read_spec(_spec(tmp_path)).runs()
    text = TINY_SPEC + "\n[sample]\nsize = 3\nseed = 7\n"
    first = read_spec(_spec(tmp_path, text, "s1.toml")).runs()
    again = read_spec(_spec(tmp_path, text, "s2.toml")).runs()
    assert first == again
    assert len(first) == 3
    positions = [full.index(run) for run in first]
    assert positions == sorted(positions)
    other = read_spec(_spec(tmp_path, text.replace("seed = 7", "seed = 8"), "s3.toml")).runs()
    assert other != first


def test_the_example_sweeps_are_valid_specs() -> None:
    """The README's seed study and the threshold sweep parse and expand as documented."""
    examples = Path(__file__).resolve().parent.parent / "examples" / "sweeps"
    study = read_spec(examples / "false_loops.toml")
    assert len(study.runs()) == 24
    assert {(r.method, r.profile) for r in study.runs()} == {
        ("original-single", "paper"),
        ("kld", "paper"),
    }
    threshold = read_spec(examples / "kld_threshold.toml")
    assert len(threshold.runs()) == 30
    assert threshold.swept() == ["seed", "loop.max_log10_lambda", "checks.enabled"]


#: 11^5 = 161 051 runs: beyond the cap without a sample.
HUGE_GRID = 'presets = ["tiny"]\n[set]\n' + "".join(
    f"{key} = {list(range(2, 13))}\n"
    for key in (
        "loop.window_frames",
        "loop.min_matches",
        "session.live_frames",
        "backend.heal_after",
        "backend.isam2_relinearize_skip",
    )
)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('presets = ["tiny"]\nmethod = ["kld"]\n', "unknown key 'method'"),
        ('presets = ["tiny"]\n[set]\nloop.no_such_key = [1]\n', "set.loop.no_such_key"),
        ('presets = ["tiny"]\n[set]\nnosection.x = [1]\n', "set.nosection.x"),
        ('presets = ["tiny"]\nmethods = []\n', "empty grid: methods"),
        ('presets = ["tiny"]\n[set]\nloop.max_log10_lambda = []\n', "empty grid"),
        ('methods = ["kld"]\n', "empty grid: give presets"),
        ('datasets = ["nowhere"]\nseeds = [1]\n', "seeds render synthetic presets"),
        ('presets = ["tiny"]\n[set]\nloop.max_log10_lambda = ["low"]\n', "loop.max_log10_lambda"),
        ('presets = ["tiny"]\n[set]\nloop.window_frames = [2.5]\n', "loop.window_frames"),
        ('presets = ["tiny"]\nseeds = [0, "one"]\n', "seeds must be integers from 0 to 2^63 - 1"),
        ('presets = ["huge"]\n', "unknown presets huge"),
        ('presets = ["tiny"]\nmethods = ["kdl"]\n', "unknown methods kdl"),
        ('presets = ["tiny"]\nprofiles = ["fast"]\n', "unknown profiles fast"),
        ('presets = "tiny"\n', "presets must be a list"),
        ('presets = ["tiny", "tiny"]\n', "repeats a value"),
        ('datasets = ["nowhere"]\n', "nowhere"),
        ('presets = ["tiny"]\n[sample]\nsize = 0\n', "size must be an integer >= 1"),
        ('presets = ["tiny"]\n[sample]\ncount = 2\n', "unknown key sample.count"),
        ('presets = ["tiny"]\n[set]\nmethod = ["kld"]\n', "top-level methods"),
        ('presets = ["tiny"]\ncpus_per_run = 0\n', "cpus_per_run"),
        ('presets = ["tiny"]\nvocabulary = "missing.bow"\n', "missing.bow"),
        ('presets = ["tiny"\n', "invalid TOML"),
        ('presets = ["tiny"]\n[set]\nloop.max_log10_lambda = [-3.0, -3.0]\n', "repeats a value"),
        ('presets = ["tiny"]\nseeds = [99999999999999999999]\n', "2^63 - 1"),
        ('presets = ["tiny"]\n[set]\nloop.window_frames = [1, 99999999999999999999]\n', "64 bits"),
        ('presets = ["tiny"]\n[sample]\nseed = 3\n', "sample.size is missing"),
        (HUGE_GRID, "more than 100000; take a [sample]"),
    ],
)
def test_a_bad_spec_is_refused_before_any_run(tmp_path: Path, text: str, message: str) -> None:
    path = _spec(tmp_path, text)
    with pytest.raises(ConfigError, match=r"spec\.toml") as caught:
        sweep(path, tmp_path / "out", LocalExecutor(1), progress=False)
    assert message in str(caught.value)
    assert not (tmp_path / "out").exists()


def test_a_dataset_named_twice_is_refused(tmp_path: Path, tiny_dataset: Dataset) -> None:
    link = tmp_path / "data"
    link.symlink_to(tiny_dataset.root, target_is_directory=True)
    with pytest.raises(ConfigError, match="one folder twice"):
        read_spec(_spec(tmp_path, 'datasets = ["data", "./data"]\n'))


def test_a_sample_of_a_huge_grid_is_drawn_without_listing_it(tmp_path: Path) -> None:
    keys = ("window_frames", "min_matches")
    text = 'presets = ["tiny"]\n[sample]\nsize = 4\n[set]\n'
    text += "".join(f"loop.{k} = {list(range(2, 1002))}\n" for k in keys)
    text += f"backend.heal_after = {list(range(1, 101))}\n"
    spec = read_spec(_spec(tmp_path, text))
    assert spec.size() == 1000 * 1000 * 100
    runs = spec.runs()
    assert len(runs) == 4
    assert len({r.name for r in runs}) == 4
    assert all(2 <= dict(r.overrides)["loop.window_frames"] < 1002 for r in runs)


def test_the_command_line_refuses_a_bad_spec_with_a_message(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = _spec(tmp_path, 'presets = ["tiny"]\n[set]\nloop.max_log10_lambda = ["low"]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 1
    assert 'set.loop.max_log10_lambda = "low"' in caplog.text
    assert not (tmp_path / "out").exists()


# --- executors ----------------------------------------------------------------------------------


def test_executor_names() -> None:
    assert parse_executor("local", 3) == LocalExecutor(3)
    assert parse_executor("ray", num_cpus=2) == RayExecutor(None, 2)
    assert parse_executor("ray=10.0.0.1:6379") == RayExecutor("10.0.0.1:6379")
    for bad in ("ray=", "dask", "Local"):
        with pytest.raises(ValueError, match="ray"):
            parse_executor(bad)
    with pytest.raises(ValueError, match="workers"):
        LocalExecutor(0)


def _dies_on_b(name: str) -> str:
    """A task whose worker process dies (as in a crash) for ``b``."""
    if name == "b":
        os._exit(3)
    return name.upper()


def test_a_worker_that_dies_fails_its_own_task_only() -> None:
    tasks = {name: (name,) for name in "abcde"}
    results = dict(LocalExecutor(2, isolated=True).run(_dies_on_b, tasks, failures=True))
    assert set(results) == set(tasks)
    assert isinstance(results["b"], WorkerLostError)
    assert {k: v for k, v in results.items() if k != "b"} == {
        "a": "A",
        "c": "C",
        "d": "D",
        "e": "E",
    }
    with pytest.raises(WorkerLostError, match="running b"):
        list(LocalExecutor(2, isolated=True).run(_dies_on_b, tasks))


def test_ray_missing_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ConfigError, match=r"gtslam\[cluster\]"):
        list(RayExecutor().run(print, {"a": ()}))


# --- the results ----------------------------------------------------------------------------------


def test_one_row_per_run_with_its_values_scores_and_files(tiny_sweep: Path) -> None:
    rows = _table(tiny_sweep, timing=True)
    spec = read_spec(tiny_sweep / "sweep.toml")
    assert sorted(r["run"] for r in rows) == sorted(r.name for r in spec.runs())
    columns = set(rows[0])
    for column in (
        "preset",
        "seed",
        "method",
        "profile",
        "loop.max_log10_lambda",
        "position_rmse_m",
        "session_2_position_rmse_m",
        "final_position_rmse_m",
        "located",
        "loops_accepted",
        "loops_false",
        "fragments",
        "total_s",
        "match_s",
    ):
        assert column in columns, column
    for row in rows:
        assert row["status"] == "ok"
        assert row["error"] is None
        assert 0 < row["located"] <= 1
        assert row["position_rmse_m"] < 0.05
        assert row["total_s"] > 0
        expected = {"poses.csv", "poses_final.csv", "loops.csv", "frames.csv", "config.toml"}
        assert expected <= {p.name for p in (tiny_sweep / "runs" / row["run"]).iterdir()}
    odometry = [r for r in rows if r["method"] == "odometry"]
    assert all(r["loops_candidates"] == 0 for r in odometry)
    assert any(r["loops_accepted"] > 0 for r in rows if r["method"] == "kld")


def test_a_run_is_what_gtslam_run_writes(tiny_sweep: Path, tmp_path: Path) -> None:
    """The sweep's run folder holds the poses ``gtslam run`` writes for the same dataset and
    configuration (same seed rendered anew, the config from the run's own file)."""
    row = next(r for r in _table(tiny_sweep) if r["method"] == "kld" and r["seed"] == 1)
    folder = tiny_sweep / "runs" / row["run"]
    config = Config.from_toml(folder / "config.toml")
    assert config.loop.max_log10_lambda == row["loop.max_log10_lambda"]
    from gtslam.synthetic import generate_dataset

    data = generate_dataset(tmp_path / "data", "tiny", seed=1, progress=False)
    (tmp_path / "config.toml").write_text(config.to_toml(), encoding="utf-8")
    args = ["run", str(data.root), "--config", str(tmp_path / "config.toml")]
    assert main([*args, "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    for name in ("poses.csv", "poses_final.csv", "loops.csv"):
        assert (tmp_path / "run" / name).read_bytes() == (folder / name).read_bytes(), name


def test_the_false_loops_column_counts_accepted_loops_off_the_truth(
    tiny_sweep: Path, tiny_dataset: Dataset
) -> None:
    from gtslam.evaluation.loops import label_loops
    from gtslam.evaluation.rundata import RunData, ground_truth

    for row in _table(tiny_sweep):
        if row["seed"] != 0:
            continue
        run = RunData.read(tiny_sweep / "runs" / row["run"])
        labelled = label_loops(run.loops, ground_truth(tiny_dataset), tiny_dataset.camera)
        false = sum(
            1
            for accepted, overlap, err_m, err_deg in zip(
                labelled["accepted"],
                labelled["true_overlap_m2"],
                labelled["err_m"],
                labelled["err_deg"],
                strict=True,
            )
            if accepted and (overlap <= 0 or err_m > 0.05 or err_deg > 2.0)
        )
        assert row["loops_false"] == false
        assert row["loops_accepted"] == int(labelled["accepted"].sum())


def test_parquet_and_figures(tiny_sweep: Path) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(tiny_sweep / "results.parquet").to_pylist()
    with closing(ResultsTable(tiny_sweep / "results.sqlite")) as results:
        rows = results.rows()
    assert sorted(table, key=lambda r: r["run"]) == rows
    for name in ("seed", "loop.max_log10_lambda"):
        assert (tiny_sweep / "figures" / f"{name}.png").stat().st_size > 10_000


def test_a_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    from gtslam.synthetic import generate_dataset

    data = generate_dataset(tmp_path / "broken", "tiny", seed=0, progress=False)
    image = data.sessions[1].frames[3].image_path
    image.write_bytes(b"not a png")
    path = _spec(tmp_path, 'presets = ["tiny"]\ndatasets = ["broken"]\nmethods = ["odometry"]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 1
    rows = {r["preset"] or "broken": r for r in _table(tmp_path / "out")}
    assert rows["tiny"]["status"] == "ok"
    assert rows["broken"]["status"] == "failed"
    assert image.name in rows["broken"]["error"]
    assert rows["broken"]["position_rmse_m"] is None
    assert not (tmp_path / "out" / "runs" / rows["broken"]["run"]).exists()


def test_a_sweep_of_another_spec_is_not_mixed_in(tiny_sweep: Path, tmp_path: Path) -> None:
    other = _spec(tmp_path, TINY_SPEC.replace("[0, 1]", "[0, 2]"))
    with pytest.raises(OutputError, match="another spec"):
        sweep(other, tiny_sweep, LocalExecutor(1), progress=False)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep", encoding="utf-8")
    with pytest.raises(OutputError, match="not a sweep's folder"):
        sweep(other, tmp_path / "mine", LocalExecutor(1), progress=False, overwrite=True)
    assert (tmp_path / "mine" / "notes.txt").read_text(encoding="utf-8") == "keep"


def test_booleans_and_mixed_values_in_the_table_parquet_and_figures(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    text = (
        'presets = ["tiny"]\nmethods = ["odometry"]\n[set]\nchecks.enabled = [true, false]\n'
        'loop.max_candidates = ["none", 5]\n'
    )
    summary = sweep(_spec(tmp_path, text), tmp_path / "out", LocalExecutor(2), progress=False)
    assert summary.runs == 4
    assert not summary.failed
    table = pq.read_table(summary.out / "results.parquet")
    assert sorted(table.column("checks.enabled").to_pylist()) == [False, False, True, True]
    assert str(table.schema.field("checks.enabled").type) == "bool"
    assert sorted(table.column("loop.max_candidates").to_pylist()) == ["5", "5", "none", "none"]
    assert {p.name for p in summary.figures} == {"checks.enabled.png", "loop.max_candidates.png"}


def test_a_sweep_running_into_a_folder_refuses_a_second(tmp_path: Path) -> None:
    import fcntl

    spec, out = _spec(tmp_path, 'presets = ["tiny"]\nmethods = ["odometry"]\n'), tmp_path / "out"
    out.mkdir()
    with (out / ".lock").open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(OutputError, match="another sweep is running"):
            sweep(spec, out, LocalExecutor(1), progress=False)


def test_jobs_with_ray_is_refused(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    spec = _spec(tmp_path, 'presets = ["tiny"]\n')
    command = ["sweep", str(spec), "--out", str(tmp_path / "out"), "--executor", "ray"]
    assert main([*command, "--jobs", "2", "--no-progress"]) == 1
    assert "--jobs sets the local worker processes" in caplog.text


# --- resuming -----------------------------------------------------------------------------------


def _ok_rows(database: Path) -> int:
    if not database.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{database}?mode=ro", uri=True, timeout=1) as db:
            return int(db.execute("SELECT count(*) FROM runs WHERE status = 'ok'").fetchone()[0])
    except sqlite3.OperationalError:  # the table is not there yet
        return 0


def _gtslam(*args: str) -> list[str]:
    return [sys.executable, "-m", "gtslam", *args]


def test_a_killed_sweep_resumes_to_the_same_table(tiny_sweep: Path, tmp_path: Path) -> None:
    spec, out = _spec(tmp_path), tmp_path / "out"
    command = _gtslam("sweep", str(spec), "--out", str(out), "--jobs", "1", "--no-progress")
    process = subprocess.Popen(command, start_new_session=True, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while _ok_rows(out / "results.sqlite") < 3 and process.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    done = _ok_rows(out / "results.sqlite")
    assert 3 <= done < 8, "the sweep was not killed mid-way"
    summary = sweep(spec, out, LocalExecutor(1), progress=False)
    assert summary.skipped >= done
    assert summary.runs == 8
    assert not summary.failed
    assert _table(out) == _table(tiny_sweep)
    assert sweep(spec, out, LocalExecutor(1), progress=False).skipped == 8
    assert not list((out / "runs").glob(".*"))


# --- Ray ----------------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A Ray head started on 127.0.0.1 with two CPUs (``ray start --head``); its address."""
    pytest.importorskip("ray", reason="the cluster extra is installed by make test")
    ray = Path(sys.executable).with_name("ray")
    temp = tmp_path_factory.mktemp("ray")
    errors = []
    for _ in range(2):  # a port found free may be taken before Ray binds it: once more
        port = _free_port()
        start = [
            str(ray),
            "start",
            "--head",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            f"--temp-dir={temp}",
            "--disable-usage-stats",
        ]
        started = subprocess.run(start, capture_output=True, timeout=180)
        if started.returncode == 0:
            break
        errors.append(started.stderr.decode(errors="replace")[-3000:])
        subprocess.run([str(ray), "stop", "--force"], capture_output=True, timeout=180)
    else:
        pytest.fail("ray start --head failed twice:\n" + "\n---\n".join(errors))
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([str(ray), "stop", "--force"], capture_output=True, timeout=180)


def test_ray_gives_the_local_table(ray_cluster: str, tiny_sweep: Path, tmp_path: Path) -> None:
    spec, out = _spec(tmp_path), tmp_path / "out"
    command = _gtslam("sweep", str(spec), "--out", str(out), "--executor", f"ray={ray_cluster}")
    result = subprocess.run([*command, "--no-progress"], capture_output=True, timeout=600)
    assert result.returncode == 0, result.stderr.decode()
    assert _table(out) == _table(tiny_sweep)
    local_times = {r["run"]: r["total_s"] for r in _table(tiny_sweep, timing=True)}
    assert set(local_times) == {r["run"] for r in _table(out, timing=True)}


def test_runs_no_node_can_hold_are_refused(ray_cluster: str, tmp_path: Path) -> None:
    spec = _spec(tmp_path, 'presets = ["tiny"]\nmethods = ["odometry"]\ncpus_per_run = 64\n')
    command = _gtslam("sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress")
    result = subprocess.run(
        [*command, "--executor", f"ray={ray_cluster}"], capture_output=True, timeout=300
    )
    assert result.returncode == 1
    assert (
        "asks for 64 CPUs but the largest node of the Ray cluster has 2" in result.stderr.decode()
    )


def test_evaluate_on_ray_matches_local(
    ray_cluster: str, tiny_dataset: Dataset, tmp_path: Path
) -> None:
    reports = {}
    for executor in ("local", f"ray={ray_cluster}"):
        out = tmp_path / executor.replace(":", "_").replace("=", "_")
        command = _gtslam(
            "evaluate", str(tiny_dataset.root), "--methods", "odometry,kld", "--out", str(out)
        )
        command += ["--executor", executor, "--timing-methods", "none", "--no-progress"]
        result = subprocess.run(command, capture_output=True, timeout=600)
        assert result.returncode == 0, result.stderr.decode()
        reports[executor] = (out / "metrics.json").read_text(encoding="utf-8")
    assert len(set(reports.values())) == 1


def test_a_ray_instance_on_this_machine_runs_a_sweep(tmp_path: Path) -> None:
    """``--executor ray`` starts a Ray instance of its own here (beside the one ``ray start``
    started, when the module's cluster still runs)."""
    pytest.importorskip("ray", reason="the cluster extra is installed by make test")
    text = 'presets = ["tiny"]\nmethods = ["odometry"]\nseeds = [0, 1]\n'
    spec, out = _spec(tmp_path, text), tmp_path / "out"
    command = _gtslam("sweep", str(spec), "--out", str(out), "--executor", "ray", "--no-progress")
    result = subprocess.run(command, capture_output=True, timeout=600)
    assert result.returncode == 0, result.stderr.decode()
    rows = _table(out)
    assert [r["seed"] for r in rows] == [0, 1]
    assert all(r["status"] == "ok" for r in rows)
