"""`Slam.observe` and `Slam.insert_frames`: the pipelined front end builds the same map as
inserting frame by frame, and a bad frame stops it without losing the frames before."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from gtslam import Config, Dataset, FrameError, FrameInput, Session, Slam
from gtslam.place import Vocabulary


def _inputs(session: Session) -> list[FrameInput]:
    """The session's frames as the paper's driver feeds them, images loaded on demand."""
    return [
        FrameInput(f.image, f.pose if f.index == 0 else None, (session.session, f.index))
        for f in session
    ]


def _loops(slam: Slam) -> list[tuple[object, ...]]:
    return [
        (loop.frame, loop.cand_frame, loop.bow_score, loop.matches, loop.pose, loop.accepted)
        for loop in slam.loop_closures()
    ]


@pytest.mark.parametrize(
    ("method", "profile"), [("kld", "default"), ("jih", "default"), ("kld", "paper")]
)
def test_insert_frames_builds_the_same_map(
    method: str, profile: str, tiny_dataset: Dataset, vocabulary: Vocabulary
) -> None:
    config = Config.for_profile(profile, method)
    one = Slam(config, tiny_dataset.camera, vocabulary)
    piped = Slam(config, tiny_dataset.camera, vocabulary)
    for session in tiny_dataset.sessions:
        one.new_session(session.session)
        piped.new_session(session.session)
        ids = [one.insert_frame(f.image(), f.prior, f.source) for f in _inputs(session)]
        assert list(piped.insert_frames(_inputs(session))) == ids
    for key, poses in one.poses().items():
        np.testing.assert_array_equal(piped.poses()[key], poses)
    assert _loops(piped) == _loops(one)
    for a, b in zip(one.frames(), piped.frames(), strict=True):
        assert (a.frame, a.session, a.odometry, a.source) == (
            b.frame,
            b.session,
            b.odometry,
            b.source,
        )
        assert a.kld == b.kld or (np.isnan(a.kld) and np.isnan(b.kld))
        assert b.times.total_s >= b.times.features_s > 0.0  # the worker's time is counted


def test_an_observation_made_ahead_is_the_image(tiny_dataset: Dataset) -> None:
    image = tiny_dataset.sessions[0][0].image()
    slam = Slam(Config.default("kld"), tiny_dataset.camera)
    observation = slam.observe(image)
    assert observation.counts is not None
    assert observation.counts.sum() == 3 * image.shape[0] * image.shape[1]
    assert observation.gray_png is None
    assert observation.seconds > 0.0
    direct = Slam(Config.default("kld"), tiny_dataset.camera)
    direct.insert_frame(image)
    slam.insert_frame(observation)
    np.testing.assert_array_equal(slam.poses()[0], direct.poses()[0])
    other = Slam(Config.default("original-single"), tiny_dataset.camera)
    with pytest.raises(ValueError, match="different method"):
        other.insert_frame(observation)
    assert other.frames() == []


@pytest.mark.parametrize("method", ["kld", "jih", "original-single"])
def test_a_features_only_observation_is_completed_where_it_is_inserted(
    method: str, tiny_dataset: Dataset
) -> None:
    images = [frame.image() for frame in tiny_dataset.sessions[0]][:6]
    config = Config.default(method)
    whole = Slam(config, tiny_dataset.camera)
    split = Slam(config, tiny_dataset.camera)
    for k, image in enumerate(images):
        prior = (0.0, 0.0, 0.0) if k == 0 else None
        found = split.observe(image, features_only=True)
        assert not found.complete
        assert (found.counts, found.gray_png, found.thumbnail) == (None, None, None)
        done = whole.observe(image)
        assert done.complete
        np.testing.assert_array_equal(found.features.descriptors, done.features.descriptors)
        whole.insert_frame(done, prior)
        split.insert_frame(found, prior)
    for key, poses in whole.poses().items():
        np.testing.assert_array_equal(split.poses()[key], poses)
    for a, b in zip(whole.frames(), split.frames(), strict=True):
        assert a.odometry == b.odometry
        assert a.kld == b.kld or (np.isnan(a.kld) and np.isnan(b.kld))
        assert b.times.features_s > 0.0
    place = split.localize(split.observe(images[3], features_only=True))
    expected = whole.localize(images[3])
    assert (place is None) == (expected is None)
    if place is not None and expected is not None:
        np.testing.assert_allclose(place.pose, expected.pose)


def test_a_bad_frame_stops_insert_frames_after_the_good_ones(tiny_dataset: Dataset) -> None:
    session = tiny_dataset.sessions[0]
    inputs = _inputs(session)[:4]
    inputs[2] = FrameInput(session[2].image()[:100])  # wrong size
    slam = Slam(Config.default("kld"), tiny_dataset.camera)
    slam.new_session(0)
    frames = slam.insert_frames(inputs)
    assert [next(frames), next(frames)] == [0, 1]
    with pytest.raises(FrameError, match="320x180"):
        next(frames)
    assert len(slam.frames()) == 2

    def unreadable() -> np.ndarray:
        raise OSError("disk gone")

    with pytest.raises(OSError, match="disk gone"):
        list(slam.insert_frames([FrameInput(session[2].image), FrameInput(unreadable)]))
    assert len(slam.frames()) == 3
    with pytest.raises(TypeError, match="FrameInput items, got ndarray"):
        list(slam.insert_frames([session[3].image()]))  # type: ignore[list-item]
    assert len(slam.frames()) == 3
    # A bad next item or a failing input iterator: the frame before it still goes in.
    for bad in (session[4].image(), None):
        with pytest.raises(TypeError, match="FrameInput items"):
            list(slam.insert_frames([FrameInput(session[3].image), bad]))  # type: ignore[list-item]
    assert len(slam.frames()) == 5

    def failing() -> Iterator[FrameInput]:
        yield FrameInput(session[5].image)
        raise RuntimeError("camera unplugged")

    with pytest.raises(RuntimeError, match="unplugged"):
        list(slam.insert_frames(failing()))
    assert len(slam.frames()) == 6


def test_the_switch_interval_is_lowered_while_frames_are_pipelined(
    tiny_dataset: Dataset,
) -> None:
    import sys

    from gtslam.lookahead import SWITCH_INTERVAL_S, quick_switching

    before = sys.getswitchinterval()
    assert before > SWITCH_INTERVAL_S  # CPython's 5 ms
    with quick_switching():
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
        with quick_switching():  # overlapping pipelines: the last one out restores
            pass
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
    assert sys.getswitchinterval() == before
    slam = Slam(Config.default("kld"), tiny_dataset.camera)
    slam.new_session(0)
    frames = slam.insert_frames(_inputs(tiny_dataset.sessions[0])[:3])
    next(frames)
    assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
    list(frames)
    assert sys.getswitchinterval() == before
    frames = slam.insert_frames(_inputs(tiny_dataset.sessions[0])[3:6])
    next(frames)
    frames.close()  # abandoned half way
    assert sys.getswitchinterval() == before
