"""The Rust resampling of a lens's image (``RemapTable``, what ``rectify`` runs) against OpenCV's
``cv2.remap`` with its fixed-point maps, on every lens model, random maps and images; and its
refusals."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from gtslam import rectify
from gtslam._core import RemapTable
from gtslam.lens import Distortion
from gtslam.rectify import rectified
from gtslam.synthetic.presets import PAPER_RIG
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

K = PAPER_RIG.camera().K
LENSES = {
    "barrel k1 = -0.3": Distortion("pinhole", (-0.3, 0.1, 0.0005, -0.0003)),
    "pincushion": Distortion("pinhole", (0.12, -0.05, 0.0004, 0.0002, 0.01, 0.3, -0.02, 0.01)),
    "fisheye": Distortion("fisheye", (0.03, -0.01, 0.002, -0.0005)),
}


def lens_map(distortion: Distortion, width: int, height: int) -> NDArray[np.float32]:
    """Each ideal pixel's observed position: the map rectification samples."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    observed = distortion.distort(np.column_stack([u.ravel(), v.ravel()]), K)
    return observed.reshape(height, width, 2).astype(np.float32)


def opencv(gray: NDArray[np.uint8], map_uv: NDArray[np.float32]) -> NDArray[np.int64]:
    fixed, fraction = cv2.convertMaps(map_uv[..., 0], map_uv[..., 1], cv2.CV_16SC2)
    out = cv2.remap(gray, fixed, fraction, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return np.asarray(out, np.int64)


def texture(rng: np.random.Generator, height: int, width: int) -> NDArray[np.uint8]:
    """Noise blurred a little: edges of every strength, as a floor has."""
    noise = rng.integers(0, 256, (height, width), dtype=np.uint8)
    return np.asarray(cv2.GaussianBlur(noise, (3, 3), 0.7), np.uint8)


@pytest.mark.parametrize("name", sorted(LENSES))
def test_lens_rectification_matches_opencv(name: str) -> None:
    width, height = 1266, 711
    map_uv = lens_map(LENSES[name], width, height)
    table = RemapTable(map_uv, width, height)
    assert table.block_share > 0.98  # the window path, not the pixel-by-pixel one, is tested
    gray = texture(np.random.default_rng(1), height, width)
    ours = table.remap(gray)
    assert ours.shape == (height, width)
    assert ours.dtype == np.uint8
    difference = np.abs(ours.astype(np.int64) - opencv(gray, map_uv))
    # OpenCV rounds four bilinear weights, we round the row then the column: at most 1 DN.
    assert difference.max() <= 1
    assert (difference > 0).mean() < 0.1


@settings(max_examples=60, deadline=None)
@given(
    width=st.integers(1, 90),
    height=st.integers(1, 50),
    angle=st.floats(-0.3, 0.3),
    scale=st.floats(0.7, 1.3),
    shift=st.tuples(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0)),
    seed=st.integers(0, 2**32 - 1),
)
def test_any_smooth_map_matches_opencv(
    width: int,
    height: int,
    angle: float,
    scale: float,
    shift: tuple[float, float],
    seed: int,
) -> None:
    """Rotated, scaled and shifted maps, partly or wholly outside the source, any image size."""
    rng = np.random.default_rng(seed)
    source_height, source_width = int(rng.integers(1, 60)), int(rng.integers(1, 80))
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    map_uv = np.dstack([c * u - s * v + shift[0], s * u + c * v + shift[1]]).astype(np.float32)
    gray = texture(rng, source_height, source_width)
    ours = RemapTable(map_uv, source_width, source_height).remap(gray)
    assert np.abs(ours.astype(np.int64) - opencv(gray, map_uv)).max() <= 1


def test_map_entries_that_are_not_finite_give_black() -> None:
    u, v = np.meshgrid(np.arange(64, dtype=np.float32), np.arange(32, dtype=np.float32))
    map_uv = np.dstack([u, v]) + np.float32(0.25)
    map_uv[5, 7] = (np.nan, 3.0)
    map_uv[9, 20] = (np.inf, np.inf)
    map_uv[0, :16, 1] = -1e30
    gray = np.full((32, 64), 200, np.uint8)
    out = RemapTable(map_uv, 64, 32).remap(gray)
    assert out[5, 7] == 0
    assert out[9, 20] == 0
    assert (out[0, :16] == 0).all()
    assert out[16, 32] == 200


def test_strided_images_are_read_correctly() -> None:
    map_uv = lens_map(LENSES["fisheye"], 120, 60)
    big = texture(np.random.default_rng(4), 120, 240)
    view = big[::2, ::2]
    table = RemapTable(map_uv, 120, 60)
    assert np.array_equal(table.remap(view), table.remap(np.ascontiguousarray(view)))


def test_rectified_is_the_table_and_within_1_dn_of_opencv() -> None:
    camera = replace(PAPER_RIG.camera(), distortion=LENSES["barrel k1 = -0.3"])
    gray = texture(np.random.default_rng(2), camera.height, camera.width)
    map_uv = lens_map(LENSES["barrel k1 = -0.3"], camera.width, camera.height)
    assert np.abs(rectified(gray, camera).astype(np.int64) - opencv(gray, map_uv)).max() <= 1


def test_without_the_vector_kernel_rectify_falls_back_to_opencv(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On a CPU without AVX2 (ARM) the table would compute every pixel alone, 25 times slower:
    ``rectify`` resamples with ``cv2.remap``'s fixed-point maps there."""
    lens = LENSES["fisheye"]
    camera = replace(PAPER_RIG.camera(), distortion=lens)
    gray = texture(np.random.default_rng(5), camera.height, camera.width)
    expected = opencv(gray, lens_map(lens, camera.width, camera.height))
    assert RemapTable.accelerated()  # this machine runs the kernel; pretend it does not
    monkeypatch.setattr(rectify, "RemapTable", SimpleNamespace(accelerated=lambda: False))
    rectify._tables.cache_clear()
    try:
        assert np.array_equal(rectified(gray, camera), expected)
    finally:
        rectify._tables.cache_clear()


def test_bad_arguments_are_refused_with_names() -> None:
    map_uv = lens_map(LENSES["fisheye"], 40, 20)
    with pytest.raises(TypeError, match="map must be a numpy float32 array"):
        RemapTable(map_uv.astype(np.float64), 40, 20)
    with pytest.raises(ValueError, match=r"map must have shape \(H, W, 2\)"):
        RemapTable(map_uv[..., :1], 40, 20)
    with pytest.raises(ValueError, match="map must have shape"):
        RemapTable(map_uv[0], 40, 20)
    with pytest.raises(ValueError, match="source_width must be a positive number"):
        RemapTable(map_uv, 0, 20)
    with pytest.raises(ValueError, match="image width and height must be positive"):
        RemapTable(np.zeros((0, 4, 2), np.float32), 40, 20)
    table = RemapTable(map_uv, 40, 20)
    with pytest.raises(ValueError, match=r"source shape \(20, 40\), got \(20, 41\)"):
        table.remap(np.zeros((20, 41), np.uint8))
    with pytest.raises(ValueError, match=r"gray must be a gray image of shape \(H, W\)"):
        table.remap(np.zeros((20, 40, 3), np.uint8))
    with pytest.raises(TypeError, match="gray must be a numpy uint8 array"):
        table.remap(np.zeros((20, 40), np.float32))
