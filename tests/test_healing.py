"""The graph that heals (docs/method.md §10.3): a wrong odometry factor or a false loop put
into the graph past every check, on synthetic pose graphs with exact measurements (GTSAM
alone), and in real runs (``small-aliased``) against the same run without the fault."""

from __future__ import annotations

import math
from contextlib import AbstractContextManager, nullcontext
from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtslam.config import BackendConfig, Config
from gtslam.dataset import Dataset
from gtslam.driver import dataset_sources, drive
from gtslam.evaluation.faults import false_loop, wrong_odometry
from gtslam.graph import PoseGraph
from gtslam.healing import least_plausible_step, loop_free_run
from gtslam.metrics import position_rmse_m
from gtslam.runner import dataset_vocabulary
from gtslam.slam import Slam
from numpy.typing import NDArray

LAP = 40
ODOMETRY_COV = np.diag([1e-6, 1e-6, 1e-6])
LOOP_COV = np.diag([1e-6, 1e-6, 1e-6])
WRONG = (0.5, 0.0, math.radians(30))


def _truth(frames: int) -> NDArray[np.float64]:
    """Two laps of a 1 m circle, looking along it."""
    angles = 2 * np.pi * np.arange(frames) / LAP
    return np.column_stack([np.cos(angles), np.sin(angles), angles + np.pi / 2])


def _pose(row: NDArray[np.float64]) -> gtsam.Pose2:
    return gtsam.Pose2(*(float(v) for v in row))


def _run(
    backend: BackendConfig,
    wrong_step: int | None = None,
    false_loop_at: int | None = None,
    no_loops: range = range(0),
) -> tuple[PoseGraph, NDArray[np.float64]]:
    """Build the graph frame by frame as the session core does: the first lap odometry only,
    the second lap with a loop from each frame to the frame one lap before (none in
    ``no_loops``); the odometry step into ``wrong_step`` is wrong by :data:`WRONG`, and
    ``false_loop_at`` also closes a loop to a frame across the circle."""
    truth = _truth(2 * LAP)
    graph = PoseGraph(backend, log=True)
    graph.add_prior(0, _pose(truth[0]), (1e-3, 1e-3, 1e-3))
    graph.insert(0, _pose(truth[0]))
    graph.optimize()
    for frame in range(1, 2 * LAP):
        step = _pose(truth[frame - 1]).between(_pose(truth[frame]))
        if frame == wrong_step:
            step = step.compose(gtsam.Pose2(*WRONG))
        graph.add_between(frame - 1, frame, step, ODOMETRY_COV)
        graph.insert(frame, graph.pose(frame - 1).compose(step))
        if frame >= LAP and frame not in no_loops:
            loop = _pose(truth[frame]).between(_pose(truth[frame - LAP]))
            graph.add_between(frame, frame - LAP, loop, LOOP_COV, "cauchy", 1.0, loop=True)
        if frame == false_loop_at:
            graph.add_between(
                frame, frame - LAP - LAP // 2, gtsam.Pose2(), LOOP_COV, "cauchy", 1.0, loop=True
            )
        graph.optimize()
    return graph, truth


def _error_m(graph: PoseGraph, truth: NDArray[np.float64]) -> float:
    poses = graph.poses(list(range(len(truth))))
    return float(np.hypot(*(poses[:, :2] - truth[:, :2]).T).max())


HEALING = BackendConfig()
NO_HEALING = replace(HEALING, heal=False)


def test_a_clean_graph_is_never_healed() -> None:
    graph, truth = _run(HEALING)
    assert graph.heals == 0
    assert _error_m(graph, truth) < 1e-6


@pytest.mark.parametrize("solver", ["isam2", "batch"])
def test_a_wrong_odometry_factor_among_loops_is_rejected(solver: str) -> None:
    wrong = LAP + 10
    held, truth = _run(replace(NO_HEALING, solver=solver), wrong_step=wrong)
    assert _error_m(held, truth) > 0.3  # without healing the loops cannot undo it
    healed, truth = _run(replace(HEALING, solver=solver), wrong_step=wrong)
    assert healed.heals >= 1
    assert _error_m(healed, truth) < 1e-4
    # Every loop is back in the graph at full weight.
    weights = [healed.loop_weight(f, f - LAP) for f in range(LAP, 2 * LAP)]
    assert min(w for w in weights if w is not None) > 0.99


def test_a_healed_graph_replays_to_the_same_poses() -> None:
    # A map file stores the operations, not the healing: replaying them heals again, alike.
    graph, truth = _run(HEALING, wrong_step=LAP + 10)
    replayed = PoseGraph(HEALING)
    for op in graph.drain():
        replayed.apply(op)
    assert replayed.heals == graph.heals >= 1
    keys = list(range(len(truth)))
    np.testing.assert_array_equal(replayed.poses(keys), graph.poses(keys))


def test_the_wrong_step_of_a_run_without_loops_is_the_one_rejected() -> None:
    # Frames 50-57 have no loop: rejecting any step of the run explains the loops alike; the
    # least plausible (the 0.5 m jump) must be the one to go.
    for wrong in (51, 54, 57):
        graph, truth = _run(HEALING, wrong_step=wrong, no_loops=range(50, 58))
        assert _error_m(graph, truth) < 1e-4, wrong


def test_a_false_loop_is_rejected_and_weighs_nothing() -> None:
    # At the newest frame one false loop against one odometry step is a tie, which goes
    # against the loop; the loops after it confirm.
    false_at = LAP + 20
    graph, truth = _run(HEALING, false_loop_at=false_at)
    assert _error_m(graph, truth) < 1e-4
    assert graph.loop_weight(false_at, false_at - LAP - LAP // 2) == 0.0
    assert graph.loop_weight(false_at, false_at - LAP) == pytest.approx(1.0, abs=1e-3)
    assert graph.loop_weight(3, 1) is None  # no such loop


def test_least_plausible_step_names_the_jump() -> None:
    steps = [gtsam.Pose2(0.03, 0.001 * (i % 3), 0.01) for i in range(8)]
    steps[5] = gtsam.Pose2(0.53, 0.0, 0.53)
    assert least_plausible_step(steps, [1] * 8) == 5
    # Over two frames the jump is half as implausible, and still the least plausible step.
    assert least_plausible_step(steps, [1, 1, 1, 1, 1, 2, 1, 1]) == 5
    assert least_plausible_step(steps[:2], [1, 1]) is None  # too few to tell
    assert least_plausible_step([gtsam.Pose2(0.03, 0, 0)] * 4, [1] * 4) is None  # a tie


def test_loop_free_run_stops_at_held_frames() -> None:
    # A chain 0 -> 1 -> ... -> 6 (slot i joins frame i + 1); frames 1 and 5 are held.
    ends = {slot: (slot, slot + 1) for slot in range(6)}
    into = {frame: frame - 1 for frame in range(1, 7)}
    out_of = {frame: [frame] for frame in range(6)}
    assert loop_free_run(2, ends, into, out_of, {1, 5}) == [1, 2, 3, 4]
    assert loop_free_run(0, ends, into, out_of, {1, 5}) == [0]
    assert loop_free_run(5, ends, into, out_of, {1, 5}) == [5]
    assert loop_free_run(3, ends, into, out_of, set()) == [0, 1, 2, 3, 4, 5]


# --- real runs --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def aliased(small_aliased_dataset: Dataset) -> tuple[Dataset, Config]:
    return small_aliased_dataset, Config.default("kld")


def _real_run(
    dataset: Dataset, config: Config, fault: AbstractContextManager[object]
) -> tuple[float, float, Slam]:
    vocabulary = dataset_vocabulary(dataset, config, progress=False)
    slam = Slam(config, dataset.camera, vocabulary)
    with fault:
        snapshots = drive(slam, dataset_sources(dataset.sessions), progress=False)
    truth = {s.session: s.poses() for s in dataset.sessions}
    return position_rmse_m(snapshots, truth), position_rmse_m(slam.poses(), truth), slam


@pytest.mark.small
def test_injected_faults_cost_at_most_half_the_clean_rmse(
    aliased: tuple[Dataset, Config],
) -> None:
    dataset, config = aliased
    clean_snapshot, clean_final, _ = _real_run(dataset, config, nullcontext())
    sizes = np.cumsum([len(s) for s in dataset.sessions])
    middle_of_second = int(sizes[0] + len(dataset.sessions[1]) // 2)
    late_in_third = int(sizes[1] + 3 * len(dataset.sessions[2]) // 4)
    faults: list[AbstractContextManager[object]] = [
        wrong_odometry(middle_of_second, WRONG),
        wrong_odometry(late_in_third, WRONG),
        false_loop(middle_of_second, 10, (0.0, 0.0, 0.0)),
    ]
    for fault in faults:
        snapshot, final, slam = _real_run(dataset, config, fault)
        assert snapshot <= 1.5 * clean_snapshot, fault
        assert final <= 1.5 * clean_final, fault
    # The false loop (frames whose footprints are apart) weighs nothing in the final graph.
    weights = {
        (loop.frame, loop.cand_frame): weight
        for loop, weight in zip(slam.loop_closures(), slam.loop_weights(), strict=True)
    }
    assert weights[(middle_of_second, 10)] == 0.0
    accepted = [w for w in weights.values() if w is not None]
    assert len(accepted) > 20
    assert np.median(accepted) > 0.8
