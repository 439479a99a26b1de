"""Fragments (docs/method.md §10.2): a part of a session that no verified step joins floats on
its own graph until agreeing loops (or a prior) place it, and then joins the map where it
truly lies."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtslam import Config, Dataset, Slam
from gtslam.fragments import Link, agreeing_links, part_from_part
from gtslam.se2 import as_array, between, inverse
from gtslam.synthetic import PRESETS, Scene


def _pose(rng: np.random.Generator) -> np.ndarray:
    return np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])


def test_part_from_part_matches_gtsam(rng: np.random.Generator) -> None:
    for _ in range(50):
        a_from_frame, b_from_candidate, frame_from_candidate = (_pose(rng) for _ in range(3))
        link = Link(0, 1, tuple(frame_from_candidate), np.eye(3))
        expected = (
            gtsam.Pose2(*a_from_frame)
            .compose(gtsam.Pose2(*frame_from_candidate))
            .compose(gtsam.Pose2(*b_from_candidate).inverse())
        )
        got = part_from_part(link, a_from_frame, b_from_candidate)
        np.testing.assert_allclose(got, as_array(expected), atol=1e-12)


def test_inverse_matches_gtsam(rng: np.random.Generator) -> None:
    for _ in range(50):
        pose = _pose(rng)
        np.testing.assert_allclose(
            inverse(pose), as_array(gtsam.Pose2(*pose).inverse()), atol=1e-12
        )


def test_agreeing_links_finds_the_largest_consistent_set(rng: np.random.Generator) -> None:
    true = np.array([1.0, -0.5, 0.3])
    agreeing = [true + rng.normal(0, [0.003, 0.003, 0.002]) for _ in range(4)]
    stray = [_pose(rng) for _ in range(3)]
    alias = [true + np.array([0.3, 0.0, 0.0]), true + np.array([0.301, 0.0, 0.0])]  # smaller
    transforms = [stray[0], agreeing[0], alias[0], agreeing[1], stray[1], alias[1]]
    transforms += [agreeing[2], stray[2], agreeing[3]]
    assert agreeing_links(transforms, 0.02, 0.02) == [1, 3, 6, 8]
    assert agreeing_links([], 0.02, 0.02) == []
    # the tolerance is in the hypothesis's frame and wraps the angle
    wrapped = [np.array([0.0, 0.0, np.pi - 0.005]), np.array([0.0, 0.0, -np.pi + 0.005])]
    assert agreeing_links(wrapped, 0.02, 0.02) == [0, 1]
    assert between(wrapped[0], wrapped[1])[2] == pytest.approx(0.01)


@pytest.fixture(scope="module")
def aliased() -> Scene:
    return Scene(PRESETS["tiny-aliased"], 0)


def test_fragments_of_an_aliased_floor_join_the_map_where_they_truly_lie(
    aliased: Scene,
) -> None:
    """tiny-aliased, default profile: steps that cannot be verified start fragments, loops
    between parts are held as links until three agree, and the joined frames lie within 1 cm
    of the truth. Measured: 19 of 24 frames located, 2.7 mm RMSE; no wrong step accepted."""
    slam = Slam(Config.default("kld"), aliased.camera)
    truth = []
    for session in range(len(aliased.preset.frames)):
        slam.new_session(session)
        for index, (image, pose) in enumerate(aliased.frames(session)):
            slam.insert_frame(image, prior=pose if index == 0 else None)
            truth.append(pose)
    records = slam.frames()
    poses = np.vstack([slam.poses()[k] for k in sorted(slam.poses())])
    located = np.isfinite(poses).all(axis=1)
    assert any(r.odometry == "fragment" for r in records)
    joined = [r.frame for r in records if r.fragment > 0 and located[r.frame]]
    assert joined  # fragments that floated and then joined
    assert any(loop.reason == "link" for loop in slam.loop_closures())
    errors = np.hypot(*(poses[located, :2] - np.array(truth)[located, :2]).T)
    assert errors.max() < 0.01
    assert located.mean() >= 0.7
    for r in records:  # no accepted step is wrong
        if r.step is not None:
            error = between(between(truth[r.odometry_from], truth[r.frame]), np.array(r.step))
            assert np.hypot(*error[:2]) < 0.01
            assert abs(np.degrees(error[2])) < 1.0


def test_a_prior_takes_a_floating_fragment_onto_the_map(tiny_dataset: Dataset) -> None:
    """A session that starts without a pose floats; a prior on a later frame of the same
    fragment places the whole fragment, frames before it included. (Tiny's first session
    registers step by step; its frames 4-7 are fed again as a second session.)"""
    slam = Slam(Config.default("odometry"), tiny_dataset.camera)
    frames = tiny_dataset.sessions[0]
    slam.new_session(0)
    for frame in frames[:3]:
        slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)
    slam.new_session(1)
    for frame in frames[4:6]:
        slam.insert_frame(frame.image())
    assert np.isnan(slam.poses()[1]).all()
    slam.insert_frame(frames[6].image(), prior=frames[6].pose)
    slam.insert_frame(frames[7].image())
    assert [r.odometry for r in slam.frames()[3:]] == ["first", "ok", "ok", "ok"]
    poses = slam.poses()[1]
    truth = np.array([f.pose for f in frames[4:8]])
    np.testing.assert_allclose(poses[:, :2], truth[:, :2], atol=0.01)
