"""The SLAM pipeline end to end: every method in both profiles, the API's contracts, robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gtslam import Config, Dataset, Slam
from gtslam.config import PROFILES
from gtslam.features import extract_features
from gtslam.methods import METHODS
from gtslam.metrics import located_fraction, orientation_rmse_deg, position_rmse_m
from gtslam.place import Vocabulary
from gtslam.runner import RunResult, run_dataset


def _vocabulary(dataset: Dataset, config: Config) -> Vocabulary:
    return Vocabulary.train(
        [
            extract_features(
                f.image(), dataset.camera, config.orb, config.ground.projection
            ).descriptors
            for f in dataset.sessions[0]
        ]
    )


def _truth(dataset: Dataset) -> dict[int, np.ndarray]:
    return {s.session: s.poses() for s in dataset.sessions}


@pytest.fixture(scope="module")
def tiny_vocabularies(tiny_dataset: Dataset) -> dict[str, Vocabulary]:
    return {p: _vocabulary(tiny_dataset, Config.for_profile(p)) for p in PROFILES}


@pytest.mark.parametrize("method", tuple(METHODS))
@pytest.mark.parametrize("profile", PROFILES)
def test_every_method_runs_on_tiny(
    method: str, profile: str, tiny_dataset: Dataset, tiny_vocabularies: dict[str, Vocabulary]
) -> None:
    config = Config.for_profile(profile, method)
    result = run_dataset(tiny_dataset, config, tiny_vocabularies[profile], progress=False)
    truth = _truth(tiny_dataset)
    assert len(result.frames) == tiny_dataset.frame_count  # no frame dropped
    for session in tiny_dataset.sessions:
        for poses in (result.snapshots, result.final):
            assert poses[session.session].shape == (len(session), 3)
        # the ground-truth prior (variance 1e-5) pins each session's first frame
        first = result.snapshots[session.session][0]
        assert math.hypot(*(first[:2] - session[0].pose[:2])) < 0.01
    statuses = [r.odometry for r in result.frames]
    firsts = [statuses[i] for i in (0, 12, 24)]
    if profile == "paper":
        # The tiny preset's 320x180 images give only 0-14 matches per successive pair, so
        # some odometry steps fall back to the previous transform: measured RMSE 0.41 m for
        # every method (no loop passes the 30-frame window in 36 frames but one candidate).
        for poses in (result.snapshots, result.final):
            assert all(np.isfinite(p).all() for p in poses.values())
        assert position_rmse_m(result.snapshots, truth) < 0.6
        assert orientation_rmse_deg(result.snapshots, truth) < 15.0
        assert "fallback" in statuses  # the run recovered from failed odometry
        if method != "original-many":
            assert set(firsts[1:]) <= {"boundary", "boundary-skipped"}
    else:
        # The default profile invents no motion: a step that cannot be verified (0-3 ORB
        # matches between some successive tiny images) starts a fragment, and fragments
        # join the map only through agreeing loops. Measured: 42 % (no loops) to 58 % of the
        # frames located, within 7.6 mm / 0.51 deg.
        located = located_fraction(result.final, truth)
        assert located >= (0.4 if method in ("odometry", "original-many") else 0.55)
        assert position_rmse_m(result.snapshots, truth) < 0.02
        assert orientation_rmse_deg(result.snapshots, truth) < 1.5
        assert "fallback" not in statuses
        assert "fragment" in statuses
        assert firsts == ["first"] * 3
    _check_loops(result, method)


def _check_loops(result: RunResult, method: str) -> None:
    config = result.config
    frames = result.frames
    for loop in result.loops:
        # The window applies within one part of the map only; each session's first part (at
        # its prior, here) is on the map from the start, later fragments may float.
        if frames[loop.frame].fragment == frames[loop.cand_frame].fragment == 0:
            assert loop.frame - loop.cand_frame >= config.loop.window_frames
        assert loop.bow_score >= config.loop.bow_min_score
        if loop.cov is not None:
            assert loop.log10_lambda_max == pytest.approx(
                math.log10(np.linalg.eigvalsh(loop.cov).max())
            )
            assert loop.accepted == (loop.log10_lambda_max <= config.loop.max_log10_lambda)
            if method in ("kld", "kld-gray", "kld-overlap"):
                assert loop.cov_scale == pytest.approx(1.0 + result.frames[loop.frame].kld)
            elif method != "jih":
                assert loop.cov_scale == 1.0
        else:
            assert not loop.accepted
    if method == "odometry":
        assert result.loops == []


@pytest.fixture
def tiny_slam(tiny_dataset: Dataset, tiny_vocabularies: dict[str, Vocabulary]) -> Slam:
    return Slam(Config.default("kld"), tiny_dataset.camera, tiny_vocabularies["default"])


def test_sessions_and_kld_scores(tiny_dataset: Dataset, tiny_slam: Slam) -> None:
    s0, s1 = tiny_dataset.sessions[0], tiny_dataset.sessions[1]
    assert tiny_slam.new_session() == 0
    ids = [tiny_slam.insert_frame(f.image(), f.pose if f.index == 0 else None) for f in s0[:3]]
    assert ids == [0, 1, 2]
    assert tiny_slam.new_session(session_id=7) == 7
    assert tiny_slam.new_session() == 8
    with pytest.raises(ValueError, match="already exists"):
        tiny_slam.new_session(7)
    for f in s1[:2]:
        tiny_slam.insert_frame(f.image(), f.pose if f.index == 0 else None)
    scores = tiny_slam.kld_scores()
    np.testing.assert_array_equal(scores[0], np.zeros(3))
    assert scores[7].shape == (0,)
    assert (scores[8] > 0).all()
    poses = tiny_slam.poses()
    assert [len(poses[k]) for k in (0, 7, 8)] == [3, 0, 2]


def test_bad_input_is_refused_and_no_frame_is_recorded(
    tiny_dataset: Dataset, tiny_slam: Slam
) -> None:
    image = tiny_dataset.sessions[0][0].image()
    with pytest.raises(TypeError, match="uint8"):
        tiny_slam.insert_frame(image.astype(np.float32))
    with pytest.raises(ValueError, match="320x180"):
        tiny_slam.insert_frame(image[:100])
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        tiny_slam.insert_frame(image[:, :, 0])  # kld compares colour histograms
    with pytest.raises(ValueError, match="finite"):
        tiny_slam.insert_frame(image, prior=(0.0, math.nan, 0.0))
    assert tiny_slam.frames() == []
    assert tiny_slam.insert_frame(image) == 0


def test_paper_session_without_prior_is_its_own_component(tiny_dataset: Dataset) -> None:
    """The paper profile: no prior anywhere, a session's first frame is held by the weak prior
    (at the origin, or where the cross-session odometry factor puts it); the solver neither
    crashes nor moves the first frame away from there."""
    slam = Slam(Config.paper("original-single"), tiny_dataset.camera)
    for session in tiny_dataset.sessions:
        slam.new_session(session.session)
        for frame in session:
            slam.insert_frame(frame.image())
    poses = slam.poses()
    for session_poses in poses.values():
        assert np.isfinite(session_poses).all()
    np.testing.assert_allclose(poses[0][0], 0.0, atol=1e-6)
    assert {r.odometry for r in slam.frames() if r.index == 0} <= {
        "first",
        "boundary",
        "boundary-skipped",
    }
    # no vocabulary given: one was trained from the first session when it ended
    assert slam.vocabulary is not None


def test_session_without_prior_floats_until_loops_place_it(
    tiny_dataset: Dataset, tiny_vocabularies: dict[str, Vocabulary]
) -> None:
    """Default profile: a later session without a prior starts as a floating fragment. Its
    frames have no pose (NaN) until verified loops agree on where it lies; then they are on
    the map where they truly are. Measured on tiny: session 1 joins with 6 of its 12 frames
    within 11 mm; session 2 finds too few loops and stays off the map (the paper profile's
    weak prior puts it 0.9 m off instead)."""
    slam = Slam(Config.default("kld"), tiny_dataset.camera, tiny_vocabularies["default"])
    for session in tiny_dataset.sessions:
        slam.new_session(session.session)
        for frame in session:
            first = frame.index == 0 and session.session == 0
            slam.insert_frame(frame.image(), frame.pose if first else None)
    poses = slam.poses()
    assert np.isfinite(poses[0]).all()
    located = np.isfinite(poses[1]).all(axis=1)
    assert 0 < located.sum() < len(located)
    assert not np.isfinite(poses[1][0]).any()  # its first frame was placed by nothing
    truth = tiny_dataset.sessions[1].poses()
    assert np.hypot(*(poses[1][located, :2] - truth[located, :2]).T).max() < 0.03
    assert {r.odometry for r in slam.frames() if r.session == 1 and r.index == 0} == {"first"}
    assert any(loop.reason == "link" for loop in slam.loop_closures())


def _three_frames_and_a_blank(config: Config, dataset: Dataset) -> tuple[Slam, np.ndarray]:
    """A map of the first three frames of tiny's first session and a blank image after them
    (no features: odometry cannot register it); returns the map and the blank image."""
    blank = np.zeros_like(dataset.sessions[0][0].image())
    slam = Slam(config, dataset.camera)
    slam.new_session()
    for frame in dataset.sessions[0][:3]:
        slam.insert_frame(frame.image(), frame.pose if frame.index == 0 else None)
    slam.insert_frame(blank)
    return slam, blank


def test_paper_profile_falls_back_and_skips_the_boundary(tiny_dataset: Dataset) -> None:
    """The paper profile: a blank image has no features, so odometry falls back to the
    previous transform with the fallback covariance; across a session boundary the factor is
    skipped."""
    slam, blank = _three_frames_and_a_blank(Config.paper("odometry"), tiny_dataset)
    session = tiny_dataset.sessions[0]
    slam.new_session()
    slam.insert_frame(blank, prior=session[5].pose)
    slam.insert_frame(blank)
    statuses = [r.odometry for r in slam.frames()]
    assert statuses == ["first", "ok", "ok", "fallback", "boundary-skipped", "fallback"]
    poses = slam.poses()
    # the fallback repeats the previous step
    step = poses[0][2, :2] - poses[0][1, :2]
    assert np.linalg.norm(poses[0][3, :2] - poses[0][2, :2]) == pytest.approx(
        np.linalg.norm(step), rel=0.05
    )
    np.testing.assert_allclose(poses[1][0], session[5].pose, atol=0.01)


def test_a_bad_image_costs_one_frame_and_invents_no_motion(tiny_dataset: Dataset) -> None:
    """Default profile: a blank image cannot be verified, so it starts a fragment of its own
    (no pose, no factor with a made-up motion); the next frame is tried against the last
    verified frame and joins the map there."""
    slam, _ = _three_frames_and_a_blank(Config.default("odometry"), tiny_dataset)
    session = tiny_dataset.sessions[0]
    slam.insert_frame(session[3].image())
    records = slam.frames()
    assert [r.odometry for r in records] == ["first", "ok", "ok", "fragment", "ok"]
    assert (records[3].reason, records[3].fragment, records[3].step) == ("few-matches", 1, None)
    assert (records[4].odometry_from, records[4].fragment) == (2, 0)
    poses = slam.poses()[0]
    assert np.isnan(poses[3]).all()
    np.testing.assert_allclose(poses[4, :2], session[3].pose[:2], atol=0.01)
    # a blank frame alone, away from the map, never attaches: no loops in this method
    with pytest.raises(KeyError):
        slam.marginal_covariance(3)


def test_original_many_keeps_finished_sessions(
    tiny_dataset: Dataset, tiny_vocabularies: dict[str, Vocabulary]
) -> None:
    config = Config.paper("original-many")
    result = run_dataset(tiny_dataset, config, tiny_vocabularies["paper"], progress=False)
    for session in tiny_dataset.sessions:
        np.testing.assert_array_equal(
            result.final[session.session], result.snapshots[session.session]
        )
    assert all(loop.session == loop.cand_session for loop in result.loops)


@pytest.mark.small
@pytest.mark.parametrize("method", ["kld", "original-single"])
@pytest.mark.parametrize("profile", PROFILES)
def test_small_preset_accuracy(method: str, profile: str, small_dataset: Dataset) -> None:
    """On the small preset (1266x711, 3 x 40 frames) loop closures make the map accurate.

    Measured (seed 0): default profile 1.0-1.5 mm position RMSE for both methods (odometry
    alone 37 mm before the fit checks, 1.5 mm over 96.7 % of the frames since); paper profile
    69 mm (its sigma = 1 m
    estimator from the identity is coarser; odometry alone 126 mm). The bounds leave 2-3x
    room for platform differences."""
    config = Config.for_profile(profile, method)
    result = run_dataset(small_dataset, config, _vocabulary(small_dataset, config), progress=False)
    truth = _truth(small_dataset)
    bound_m, bound_deg = (0.003, 0.1) if profile == "default" else (0.15, 8.0)
    assert position_rmse_m(result.snapshots, truth) < bound_m
    assert orientation_rmse_deg(result.snapshots, truth) < bound_deg
    assert position_rmse_m(result.final, truth) <= position_rmse_m(result.snapshots, truth)
    # Measured 81-87 in the paper profile; the default accepts at most one loop per frame
    # (loop.max_loops = 1) from frame 30 on: 49.
    assert sum(loop.accepted for loop in result.loops) >= (40 if profile == "default" else 50)
    _check_loops(result, method)


@pytest.mark.parametrize("live_frames", [250, 20, 0])
def test_sessions_freeze_once_the_map_outgrows_live_frames(
    live_frames: int,
    tiny_dataset: Dataset,
    vocabulary: Vocabulary,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A loop to an older session anchors the frame (the session is frozen) exactly when more
    than ``session.live_frames`` frames were inserted since that session began; otherwise it
    links the two poses. The tiny preset (3 x 12 frames) with a 5-frame window closes loops
    across sessions."""
    from dataclasses import replace

    from gtslam.graph import PoseGraph

    config = Config.default("kld")
    config = replace(
        config,
        loop=replace(config.loop, window_frames=5),
        session=replace(config.session, live_frames=live_frames),
        # Without the checks tiny's unverifiable steps fall back instead of starting fragments,
        # so every session is one part and its loops are plain factors (or anchors).
        checks=replace(config.checks, enabled=False),
    )
    anchored: list[int] = []
    add_anchor = PoseGraph.add_anchor

    def spy(self: PoseGraph, key: int, *args: object, **kwargs: object) -> None:
        anchored.append(key)
        add_anchor(self, key, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(PoseGraph, "add_anchor", spy)
    slam = Slam(config, tiny_dataset.camera, vocabulary)
    first_frame = {}
    for session in tiny_dataset.sessions:
        slam.new_session(session.session)
        for f in session:
            frame_id = slam.insert_frame(f.image(), f.pose if f.index == 0 else None)
            first_frame.setdefault(session.session, frame_id)
    older = [
        c for c in slam.loop_closures() if c.reason == "accepted" and c.cand_session < c.session
    ]
    assert len(older) >= 5
    expected = [c.frame for c in older if c.frame + 1 - first_frame[c.cand_session] > live_frames]
    assert anchored == expected
    assert (expected == []) == (live_frames == 250)
    assert 0 < len(expected) < len(older) or live_frames != 20


def test_an_observer_sees_every_frame_and_one_that_fails_is_detached(
    tiny_dataset: Dataset, caplog: pytest.LogCaptureFixture
) -> None:
    """The observer (a live view) is shown each inserted frame; one that raises is logged and
    detached, and the map goes on exactly as without it."""

    class Counting:
        def __init__(self, fail_at: int | None = None) -> None:
            self.frames: list[int] = []
            self.fail_at = fail_at

        def frame_inserted(self, event: object) -> None:
            frame = event.record.frame  # type: ignore[attr-defined]
            if frame == self.fail_at:
                raise RuntimeError("the viewer went away")
            self.frames.append(frame)

    session = tiny_dataset.sessions[0]
    seen, failing = Counting(), Counting(fail_at=3)
    maps = [
        Slam(Config.default("kld"), tiny_dataset.camera),
        Slam(Config.default("kld"), tiny_dataset.camera, observer=seen),
        Slam(Config.default("kld"), tiny_dataset.camera, observer=failing),
    ]
    for slam in maps:
        slam.new_session(session.session)
        for index, frame in enumerate(session):
            slam.insert_frame(frame.image(), session.poses()[0] if index == 0 else None)
    assert seen.frames == list(range(len(session)))
    assert failing.frames == [0, 1, 2]
    assert "failed on frame 3 and is detached: RuntimeError: the viewer went away" in caplog.text
    for slam in maps[1:]:
        np.testing.assert_array_equal(slam.poses()[0], maps[0].poses()[0])
        assert len(slam.frames()) == len(session)
