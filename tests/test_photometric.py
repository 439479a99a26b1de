"""The photometric agreement check: thumbnails, the floor-induced warp against a point-by-point
NumPy reference, and true against aliased fits on the aliased floor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gtslam import Camera, ground_points
from gtslam.photometric import (
    THUMBNAIL_BYTES,
    Thumbnail,
    photometric_agreement,
    thumbnail,
    thumbnail_factor,
    warp_thumbnail,
)
from gtslam.se2 import compose
from gtslam.synthetic import PRESETS, Scene
from gtslam.synthetic.aliased import TILE_M
from gtslam.synthetic.presets import PAPER_RIG, TINY_RIG
from gtslam.synthetic.render import pixel_from_world
from numpy.typing import NDArray

Pose = tuple[float, float, float]


@pytest.fixture(scope="module")
def aliased_pairs() -> dict[str, tuple[Thumbnail, Thumbnail, Pose, Camera]]:
    """Two rendered frames a step of 40 % overlap apart (b in a: ``STEP``) on the tiles and on
    the quilted stone of the tiny-aliased floor, as thumbnails."""
    scene = Scene(PRESETS["tiny-aliased"], 0)
    floor = scene.floor(0)
    rng = np.random.default_rng(1)
    pairs = {}
    for name, start in (("tiles", (0.7, 0.1, 0.3)), ("stone", (-0.7, 0.1, 0.3))):
        a = scene.renderer.render(floor, start, rng)
        b = scene.renderer.render(floor, tuple(compose(start, STEP)), rng)
        pairs[name] = (thumbnail(a), thumbnail(b), STEP, scene.camera)
    return pairs


STEP: Pose = (0.33, 0.02, 0.1)


def test_thumbnails_fit_the_budget_and_average_boxes() -> None:
    for rig, factor, shape in ((PAPER_RIG, 12, (59, 105)), (TINY_RIG, 3, (60, 106))):
        assert thumbnail_factor(rig.width, rig.height) == factor
        image = np.random.default_rng(0).integers(0, 256, (rig.height, rig.width, 3), np.uint8)
        thumb = thumbnail(image)
        assert thumb.factor == factor
        assert thumb.pixels.shape == shape
        assert thumb.nbytes == shape[0] * shape[1] <= THUMBNAIL_BYTES
        assert not thumb.pixels.flags.writeable
    gray = np.random.default_rng(1).integers(0, 256, (711, 1266), np.uint8)
    thumb = thumbnail(gray)
    boxes = gray[: 59 * 12, : 105 * 12].reshape(59, 12, 105, 12).mean(axis=(1, 3))
    assert np.abs(thumb.pixels.astype(float) - boxes).max() <= 0.5 + 1e-9
    with pytest.raises(TypeError):
        thumbnail(gray.astype(np.float32))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shape"):
        thumbnail(np.zeros((4, 4, 2), np.uint8))


def test_floor_homography_inverts_ground_points() -> None:
    camera = PAPER_RIG.camera()
    u, v = np.meshgrid(np.linspace(0, 1265, 9), np.linspace(0, 710, 7))
    pixels = np.column_stack([u.ravel(), v.ravel()])
    floor = ground_points(pixels, camera.K, camera.T_RC)  # Rust's ray-plane intersection
    mapped = np.column_stack([floor, np.ones(len(floor))]) @ camera.pixel_from_floor().T
    assert np.abs(mapped[:, :2] / mapped[:, 2:] - pixels).max() < 1e-9
    np.testing.assert_allclose(
        camera.pixel_from_floor(), pixel_from_world(camera, (0.0, 0.0, 0.0)), rtol=1e-12
    )


def project(camera: Camera, points_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Robot-frame floor points to pixels, one pinhole projection at a time (the reference)."""
    R_CO = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    out = []
    for x, y in points_m:
        in_camera = np.linalg.solve(camera.T_RC, np.array([x, y, 0.0, 1.0]))[:3]
        optical = R_CO.T @ in_camera
        uvw = camera.K @ optical
        out.append(uvw[:2] / uvw[2])
    return np.array(out)


def bilinear(image: NDArray[np.uint8], u: float, v: float) -> float | None:
    """The bilinear sample of ``image`` at ``(u, v)``; ``None`` unless all four neighbours
    lie inside."""
    i, j = math.floor(v), math.floor(u)
    if i < 0 or j < 0 or i + 1 >= image.shape[0] or j + 1 >= image.shape[1]:
        return None
    dv, du = v - i, u - j
    top = (1 - du) * float(image[i, j]) + du * float(image[i, j + 1])
    bottom = (1 - du) * float(image[i + 1, j]) + du * float(image[i + 1, j + 1])
    return (1 - dv) * top + dv * bottom


def test_warp_and_ncc_match_a_point_by_point_reference(
    aliased_pairs: dict[str, tuple[Thumbnail, Thumbnail, Pose, Camera]],
) -> None:
    thumb_a, thumb_b, a_from_b, camera = aliased_pairs["tiles"]
    warped, mask = warp_thumbnail(thumb_b, a_from_b, camera)
    rows, cols = thumb_a.pixels.shape
    f = thumb_a.factor
    # Each thumbnail pixel of a: its centre in full pixels, its floor point (Rust), that point
    # in frame b, its pixel in b (NumPy pinhole) and in b's thumbnail.
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    centres = np.column_stack([jj.ravel(), ii.ravel()]) * f + (f - 1) / 2
    in_a = ground_points(centres, camera.K, camera.T_RC)
    x, y, theta = a_from_b
    c, s = math.cos(theta), math.sin(theta)
    in_b = (in_a - (x, y)) @ np.array([[c, -s], [s, c]])
    in_thumb_b = (project(camera, in_b) - (f - 1) / 2) / f
    reference = np.full(rows * cols, np.nan)
    for k, (u, v) in enumerate(in_thumb_b):
        sample = bilinear(thumb_b.pixels, u, v)
        reference[k] = np.nan if sample is None else sample
    reference = reference.reshape(rows, cols)
    seen = ~np.isnan(reference)
    assert 0.3 < seen.mean() < 0.5  # a 40 % overlap
    assert np.mean(seen != mask) < 0.01  # the masks differ only on the rim
    both = seen & mask
    difference = np.abs(warped[both] - reference[both])
    assert np.median(difference) <= 0.5
    assert difference.max() <= 4
    a = thumb_a.pixels[both].astype(float)
    r = reference[both]
    ncc = float(np.corrcoef(a, r)[0, 1])
    agreement = photometric_agreement(thumb_a, thumb_b, a_from_b, camera)
    assert agreement.overlap_px == int(mask.sum())
    assert agreement.overlap_fraction == pytest.approx(mask.mean())
    assert agreement.ncc == pytest.approx(ncc, abs=0.01)


@pytest.mark.parametrize("floor", ["tiles", "stone"])
def test_a_true_fit_agrees_and_aliased_ones_do_not(
    floor: str, aliased_pairs: dict[str, tuple[Thumbnail, Thumbnail, Pose, Camera]]
) -> None:
    thumb_a, thumb_b, (x, y, theta), camera = aliased_pairs[floor]
    true = photometric_agreement(thumb_a, thumb_b, (x, y, theta), camera)
    assert true.judged
    assert true.ncc > 0.8
    # A quarter turn (a tile's print turned) and a shift by one tile period (a grid alias).
    for wrong in ((x, y, theta + math.pi / 2), (x - TILE_M, y, theta)):
        agreement = photometric_agreement(thumb_a, thumb_b, wrong, camera)
        assert agreement.judged, (floor, wrong)
        assert agreement.ncc < 0.4, (floor, wrong, agreement)


def test_too_small_an_overlap_is_not_judged(
    aliased_pairs: dict[str, tuple[Thumbnail, Thumbnail, Pose, Camera]],
) -> None:
    thumb_a, thumb_b, _, camera = aliased_pairs["tiles"]
    far = photometric_agreement(thumb_a, thumb_b, (2.0, 0.0, 0.0), camera)
    assert not far.judged
    assert math.isnan(far.ncc)
    assert far.overlap_px == 0
    # A sliver of about 3 % of the image: seen, but below the default minimum of 5 %.
    sliver = photometric_agreement(thumb_a, thumb_b, (0.535, 0.0, 0.0), camera)
    assert 0 < sliver.overlap_fraction < 0.05
    assert not sliver.judged
    judged = photometric_agreement(
        thumb_a, thumb_b, (0.535, 0.0, 0.0), camera, min_overlap_fraction=0.0
    )
    assert judged.judged
    assert judged.overlap_px == sliver.overlap_px


def test_thumbnails_of_another_size_are_refused(
    aliased_pairs: dict[str, tuple[Thumbnail, Thumbnail, Pose, Camera]],
) -> None:
    thumb_a, _, pose, camera = aliased_pairs["tiles"]
    other = thumbnail(np.zeros((711, 1266), np.uint8))
    with pytest.raises(ValueError, match="same factor"):
        photometric_agreement(thumb_a, other, pose, camera)
    with pytest.raises(ValueError, match="do not come from"):
        photometric_agreement(other, other, pose, camera)
