"""ORB extraction on the floor against bare OpenCV and an independent floor projection."""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import cv2
import numpy as np
import pytest
import reference
from gtslam.camera import Camera
from gtslam.errors import ConfigError
from gtslam.features import (
    PAPER_ORB,
    SPREAD_GRID,
    Features,
    OrbConfig,
    extract_features,
    features_in,
    spread_keypoints,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

WIDTH, HEIGHT = 1266, 711


def textured(seed: int, height: int = HEIGHT, width: int = WIDTH) -> NDArray[np.uint8]:
    """A carpet-like BGR texture: colour noise summed over five scales."""
    rng = np.random.default_rng(seed)
    total = np.zeros((height, width, 3))
    for scale, weight in [(1, 0.35), (2, 0.3), (4, 0.2), (8, 0.1), (32, 0.05)]:
        small = rng.random((height // scale + 1, width // scale + 1, 3)).astype(np.float32)
        total += weight * cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
    total = (total - total.min()) / (total.max() - total.min())
    return (255 * total).astype(np.uint8)


def tilted_camera() -> Camera:
    """The paper's camera: 0.72 m up, ahead of the robot's origin and slightly tilted."""
    K = np.array([[918.6, 0.0, 634.3], [0.0, 919.9, 353.6], [0.0, 0.0, 1.0]])
    pitch, roll = np.radians(91.4), np.radians(0.8)
    ry = np.array(
        [[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]]
    )
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    T_RC = np.eye(4)
    T_RC[:3, :3] = ry @ rx
    T_RC[:3, 3] = (0.095, -0.012, 0.72)
    return Camera(K, T_RC, WIDTH, HEIGHT)


IMAGE = textured(0)
CAMERA = tilted_camera()


def bare_orb(gray: NDArray[np.uint8]) -> tuple[NDArray[np.float64], NDArray[np.uint8]]:
    """OpenCV alone, with the paper's parameters spelled out."""
    orb = cv2.ORB.create(
        nfeatures=1000,
        scaleFactor=1.75,
        nlevels=2,
        edgeThreshold=31,
        firstLevel=0,
        WTA_K=2,
        scoreType=cv2.ORB_HARRIS_SCORE,
        patchSize=36,
        fastThreshold=12,
    )
    keypoints, descriptors = orb.detectAndCompute(gray, None)
    return np.array([kp.pt for kp in keypoints], dtype=np.float64), descriptors


def test_extract_features_matches_bare_opencv() -> None:
    features = extract_features(IMAGE, CAMERA)
    assert isinstance(features, Features)
    n = len(features)
    assert 900 <= n <= 1000
    assert features.points_m.shape == (n, 2)
    assert features.points_m.dtype == np.float64
    assert features.descriptors.shape == (n, 32)
    assert features.descriptors.dtype == np.uint8
    assert features.keypoints_px.shape == (n, 2)
    assert features.keypoints_px.dtype == np.float64
    pixels, descriptors = bare_orb(cv2.cvtColor(IMAGE, cv2.COLOR_BGR2GRAY))
    assert np.array_equal(features.keypoints_px, pixels)
    assert np.array_equal(features.descriptors, descriptors)
    for array in (features.points_m, features.descriptors, features.keypoints_px):
        assert not array.flags.writeable


def test_points_are_the_floor_points_of_the_keypoints() -> None:
    features = extract_features(IMAGE, CAMERA)
    assert np.array_equal(features.points_m, CAMERA.ground_points(features.keypoints_px))
    exact = reference.ground_points_homography(features.keypoints_px, CAMERA.K, CAMERA.T_RC)
    np.testing.assert_allclose(features.points_m, exact, rtol=0, atol=1e-9)
    paper = extract_features(IMAGE, CAMERA, mode="paper")
    assert np.array_equal(paper.points_m, CAMERA.ground_points(paper.keypoints_px, "paper"))
    # The footprint of a 0.72 m camera is about 1 m x 0.56 m around a point 0.1 m ahead.
    assert np.all(np.abs(features.points_m - (0.095, -0.012)) < (0.4, 0.6))


def test_gray_strided_and_single_channel_inputs_agree() -> None:
    gray = cv2.cvtColor(IMAGE, cv2.COLOR_BGR2GRAY)
    reference_features = extract_features(IMAGE, CAMERA)
    padded = np.zeros((HEIGHT + 10, WIDTH + 8, 3), dtype=np.uint8)
    padded[5:-5, 4:-4] = IMAGE
    for image in (gray, gray[:, :, None], padded[5:-5, 4:-4]):
        features = extract_features(image, CAMERA)
        assert np.array_equal(features.descriptors, reference_features.descriptors)
        assert np.array_equal(features.points_m, reference_features.points_m)


def test_an_image_without_corners_gives_empty_features() -> None:
    features = extract_features(np.full((HEIGHT, WIDTH, 3), 128, np.uint8), CAMERA)
    assert len(features) == 0
    assert features.points_m.shape == (0, 2)
    assert features.descriptors.shape == (0, 32)
    assert features.keypoints_px.shape == (0, 2)


def test_other_orb_settings_are_honoured() -> None:
    orb = dataclasses.replace(PAPER_ORB, nfeatures=200, patch_size=31, score_type="fast")
    features = extract_features(IMAGE, CAMERA, orb)
    assert len(features) > 150  # FAST scoring may keep a few more than nfeatures
    keypoints, descriptors = cv2.ORB.create(
        nfeatures=200,
        scaleFactor=1.75,
        nlevels=2,
        patchSize=31,
        fastThreshold=12,
        scoreType=cv2.ORB_FAST_SCORE,
    ).detectAndCompute(cv2.cvtColor(IMAGE, cv2.COLOR_BGR2GRAY), None)
    assert len(keypoints) == len(features)
    assert np.array_equal(features.descriptors, descriptors)


def test_extraction_is_thread_safe() -> None:
    images = [textured(seed, 360, 640) for seed in range(6)]
    camera = Camera(CAMERA.K * [[0.5], [0.5], [1]], CAMERA.T_RC, 640, 360)
    serial = [extract_features(image, camera).descriptors for image in images]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda im: extract_features(im, camera).descriptors, images * 3))
    for i, descriptors in enumerate(parallel):
        assert np.array_equal(descriptors, serial[i % len(images)])


@pytest.mark.parametrize(
    ("image", "error", "match"),
    [
        (IMAGE.astype(np.float32), TypeError, "uint8"),
        (IMAGE.tolist(), TypeError, "uint8"),
        (np.zeros((HEIGHT, WIDTH, 4), np.uint8), ValueError, r"\(H, W, 3\)"),
        (np.zeros((HEIGHT, WIDTH, 2), np.uint8), ValueError, r"\(H, W, 3\)"),
        (np.zeros(WIDTH, np.uint8), ValueError, "shape"),
        (np.zeros((HEIGHT, WIDTH + 1, 3), np.uint8), ValueError, "calibrated"),
        (np.zeros((0, 0), np.uint8), ValueError, "calibrated"),
    ],
)
def test_bad_images_are_rejected(image: Any, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        extract_features(image, CAMERA)


def test_orb_config_defaults_are_the_papers() -> None:
    orb = OrbConfig().create()
    assert orb.getMaxFeatures() == 1000
    assert orb.getScaleFactor() == pytest.approx(1.75)
    assert orb.getNLevels() == 2
    assert orb.getEdgeThreshold() == 31
    assert orb.getFirstLevel() == 0
    assert orb.getWTA_K() == 2
    assert orb.getScoreType() == cv2.ORB_HARRIS_SCORE
    assert orb.getPatchSize() == 36
    assert orb.getFastThreshold() == 12


@pytest.mark.parametrize(
    "change",
    [
        {"nfeatures": -1},
        {"scale_factor": 1.0},
        {"levels": 0},
        {"edge_threshold": 0},
        {"first_level": -1},
        {"first_level": 2},
        {"wta_k": 5},
        {"patch_size": 0},
        {"fast_threshold": 0},
        {"score_type": "orb"},
        {"levels": 2.0},
        {"nfeatures": True},
        {"scale_factor": "1.5"},
    ],
)
def test_orb_config_rejects_invalid_values(change: dict[str, Any]) -> None:
    with pytest.raises(ConfigError, match=next(iter(change))):
        OrbConfig(**change)


@settings(max_examples=60, deadline=None)
@given(
    levels=st.integers(-2, 6),
    first_level=st.integers(-2, 6),
    wta_k=st.integers(0, 6),
    scale_factor=st.floats(0.5, 3.0),
)
def test_orb_config_accepts_exactly_the_valid_range(
    levels: int, first_level: int, wta_k: int, scale_factor: float
) -> None:
    valid = levels > 0 and 0 <= first_level <= levels - 1 and wta_k in (2, 3, 4)
    valid = valid and scale_factor > 1
    kwargs = {"levels": levels, "first_level": first_level, "wta_k": wta_k}
    if valid:
        OrbConfig(scale_factor=scale_factor, **kwargs)
    else:
        with pytest.raises(ConfigError):
            OrbConfig(scale_factor=scale_factor, **kwargs)


def _spread_reference(
    points: NDArray[np.float64], response: NDArray[np.float64], shape: tuple[int, int], count: int
) -> set[int]:
    """Independent reference of ``spread_keypoints``: per cell its strongest ``quota``, then the
    strongest of the rest."""
    columns, rows = SPREAD_GRID
    height, width = shape
    quota = count // (columns * rows)
    cell_of = [
        (min(int(x * columns / width), columns - 1), min(int(y * rows / height), rows - 1))
        for x, y in points
    ]
    chosen: set[int] = set()
    for cell in set(cell_of):
        members = [i for i, c in enumerate(cell_of) if c == cell]
        members.sort(key=lambda i: (-response[i], i))
        chosen.update(members[:quota])
    rest = sorted(set(range(len(points))) - chosen, key=lambda i: (-response[i], i))
    chosen.update(rest[: max(count - len(chosen), 0)])
    return chosen


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(0, 400),
    count=st.integers(1, 300),
    seed=st.integers(0, 2**32 - 1),
)
def test_spread_keypoints_keep_each_cells_share_then_the_strongest(
    n: int, count: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(20, 800)), int(rng.integers(20, 1400)))
    # Clustered points, so that some cells are crowded and others empty; distinct responses.
    centre = rng.uniform((0, 0), (shape[1], shape[0]), (3, 2))
    points = np.clip(
        centre[rng.integers(0, 3, n)] + rng.normal(0, shape[1] / 8, (n, 2)),
        0,
        (shape[1] - 1, shape[0] - 1),
    )
    response = rng.permutation(n).astype(np.float64) + 1.0
    keypoints = [
        cv2.KeyPoint(float(x), float(y), 31.0, -1.0, float(r))
        for (x, y), r in zip(points, response, strict=True)
    ]
    chosen = spread_keypoints(keypoints, shape, count)
    assert len(chosen) == min(n, count)
    index = {id(k): i for i, k in enumerate(keypoints)}
    picked = {index[id(k)] for k in chosen}
    assert len(picked) == len(chosen)  # each at most once
    assert picked == _spread_reference(points, response, shape, count)


def test_spread_features_cover_the_quiet_part_of_the_image() -> None:
    """On an image whose right half has strong new stripes (tape), ORB's strongest corners sit
    on the stripes; spread, the quiet carpet of the left half keeps its share."""
    image = textured(11)
    quiet = (0.5 * image.astype(np.float64) + 64).astype(np.uint8)  # low contrast carpet
    image = quiet.copy()
    for x in range(WIDTH // 2, WIDTH, 60):
        image[:, x : x + 25] = 255  # bright tape strips with hard edges
        image[::40, x : x + 25] = 0
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    camera = tilted_camera()
    plain = features_in(gray, camera, PAPER_ORB, "exact")
    spread = features_in(gray, camera, PAPER_ORB, "exact", spread=True)
    left = lambda f: float((f.keypoints_px[:, 0] < WIDTH / 2).mean())  # noqa: E731
    assert len(spread.points_m) >= 0.95 * len(plain.points_m)
    assert left(plain) < 0.05  # measured 0.1 %
    assert left(spread) > 0.45  # measured 50 %: 20 of the 40 cells
    assert spread.descriptors.shape == (len(spread.points_m), 32)
    assert np.allclose(spread.points_m, camera.ground_points(spread.keypoints_px))
