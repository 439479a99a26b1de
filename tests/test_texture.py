"""Histograms, the histogram accumulator, KL divergence, KLD and JIH against NumPy and OpenCV."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest
import reference
from gtslam import (
    HistogramAccumulator,
    histogram_counts,
    histograms,
    jih_score,
    kl_divergence,
    kld_score,
    kld_score_counts,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.typing import NDArray

Image = NDArray[np.uint8]


def smooth_image(rng: np.random.Generator, height: int, width: int, channels: int) -> Image:
    """A blurry texture (upsampled noise): long runs of equal values, narrow histograms."""
    coarse = rng.normal(128.0, 30.0, (height // 8 + 2, width // 8 + 2, channels))
    fine = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_LINEAR)
    image = np.clip(fine.reshape(height, width, channels), 0, 255).astype(np.uint8)
    return image[:, :, 0] if channels == 1 else image


def random_image(rng: np.random.Generator, shape: tuple[int, ...]) -> Image:
    return rng.integers(0, 256, shape, dtype=np.uint8)


def as_3d(image: Image) -> Image:
    return image[:, :, None] if image.ndim == 2 else image


# --- histograms ------------------------------------------------------------------------------


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_histograms_match_bincount_and_calchist(rng: np.random.Generator, channels: int) -> None:
    # Small (one thread) and large (blocks shared among threads), random and smooth.
    images = [
        random_image(rng, (37, 53, channels)),
        random_image(rng, (300, 411, channels)),
        smooth_image(rng, 333, 405, channels),
    ]
    for image in images:
        p = histograms(image)
        assert p.shape == (channels, 256)
        assert p.dtype == np.float64
        np.testing.assert_array_equal(p, reference.histograms_ref(image))
        for c in range(channels):
            counts = cv2.calcHist([image], [c], None, [256], [0, 256]).ravel()
            np.testing.assert_array_equal(
                p[c], counts.astype(np.float64) / (image.shape[0] * image.shape[1])
            )


def test_histograms_match_the_authors_density_histogram(rng: np.random.Generator) -> None:
    image = smooth_image(rng, 120, 160, 3)
    p = histograms(image)
    for c in range(3):
        np.testing.assert_allclose(
            p[c], reference.authors_histogram(image[:, :, c]), rtol=0, atol=1e-12
        )


def test_gray_image_gives_one_row(rng: np.random.Generator) -> None:
    gray = random_image(rng, (40, 50))
    np.testing.assert_array_equal(histograms(gray), histograms(gray[:, :, None]))
    assert histograms(gray).shape == (1, 256)


@pytest.mark.parametrize("value", [0, 77, 255])
def test_single_colour_image_is_one_bin(value: int) -> None:
    image = np.full((31, 17, 3), value, np.uint8)
    expected = np.zeros((3, 256))
    expected[:, value] = 1.0
    np.testing.assert_array_equal(histograms(image), expected)


@pytest.mark.parametrize(
    "view",
    [
        lambda im: im[::2, 1::3],
        lambda im: im[:, :, 1],
        lambda im: im[:, :, 1:3],
        lambda im: im[::-1],
        lambda im: im[:, ::-1],
        lambda im: im[13:-7, 5:-11],
        lambda im: im.transpose(1, 0, 2),
        lambda im: im[::-3, ::-2, ::-1],
        lambda im: np.broadcast_to(im[:1, :1], im.shape),
    ],
)
def test_strided_views_are_read_in_place(rng: np.random.Generator, view: object) -> None:
    image = smooth_image(rng, 310, 290, 3)
    strided = view(image)  # type: ignore[operator]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(
        histograms(strided), reference.histograms_ref(np.ascontiguousarray(strided))
    )


@pytest.mark.parametrize("shape", [(0, 5), (5, 0), (0, 4, 3), (6, 0, 1)])
def test_empty_image_is_an_error(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match="empty"):
        histograms(np.zeros(shape, np.uint8))


@pytest.mark.parametrize(
    "image", [np.zeros((4, 4, 3)), np.zeros((4, 4), np.uint16), np.zeros((4, 4), np.int8)]
)
def test_wrong_dtype_is_a_type_error(image: NDArray[np.generic]) -> None:
    with pytest.raises(TypeError, match="uint8"):
        histograms(image)  # type: ignore[arg-type]


def test_lists_are_a_type_error() -> None:
    with pytest.raises(TypeError, match="uint8"):
        histograms([[1, 2], [3, 4]])  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(16,), (2, 3, 4, 1), (4, 4, 5), (4, 4, 0)])
def test_wrong_shape_is_a_value_error(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"\(H, W\) or \(H, W, C\)"):
        histograms(np.zeros(shape, np.uint8))


# --- accumulator -----------------------------------------------------------------------------


def test_accumulator_equals_histogram_of_concatenated_images(rng: np.random.Generator) -> None:
    images = [smooth_image(rng, 90, 120, 3), random_image(rng, (33, 47, 3))]
    images.append(images[0][::-1, ::3])
    acc = HistogramAccumulator()
    for image in images:
        acc.add(image)
    pooled = np.concatenate([im.reshape(-1, 3) for im in images])[:, None, :]
    np.testing.assert_array_equal(acc.distribution(), reference.histograms_ref(pooled))
    counts = acc.counts()
    assert counts.dtype == np.uint64
    np.testing.assert_array_equal(counts, [np.bincount(ch, minlength=256) for ch in pooled[:, 0].T])
    assert (acc.channels, acc.images) == (3, 3)
    assert repr(acc) == f"HistogramAccumulator(channels=3, images=3, pixels={len(pooled)})"


def test_counts_round_trip_through_from_counts(rng: np.random.Generator) -> None:
    acc = HistogramAccumulator()
    acc.add(random_image(rng, (20, 30)))
    restored = HistogramAccumulator.from_counts(acc.counts())
    assert (restored.channels, restored.images) == (1, 0)
    np.testing.assert_array_equal(restored.distribution(), acc.distribution())
    # Restoring continues the pooled counts.
    more = random_image(rng, (5, 7))
    restored.add(more)
    acc.add(more)
    np.testing.assert_array_equal(restored.counts(), acc.counts())
    assert restored.images == 1


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint32, np.uint8])
def test_from_counts_accepts_integer_dtypes(dtype: type[np.integer]) -> None:
    counts = np.zeros((2, 256), dtype)
    counts[:, 3] = 4
    acc = HistogramAccumulator.from_counts(counts)
    assert acc.counts().dtype == np.uint64
    np.testing.assert_array_equal(acc.counts(), counts)


def test_from_counts_refuses_bad_counts() -> None:
    good = np.ones((3, 256), np.int64)
    negative = good.copy()
    negative[1, 7] = -1
    with pytest.raises(ValueError, match="non-negative, found -1"):
        HistogramAccumulator.from_counts(negative)
    with pytest.raises(TypeError, match="integer"):
        HistogramAccumulator.from_counts(good.astype(np.float64))  # type: ignore[arg-type]
    for shape in [(3, 255), (5, 256), (0, 256), (256,), (1, 2, 256)]:
        with pytest.raises(ValueError, match=r"\(C, 256\)"):
            HistogramAccumulator.from_counts(np.ones(shape, np.uint64))
    unequal = good.copy()
    unequal[0, 0] = 2
    with pytest.raises(ValueError, match="equal sums"):
        HistogramAccumulator.from_counts(unequal)


def test_mismatched_channels_are_refused_and_change_nothing(rng: np.random.Generator) -> None:
    acc = HistogramAccumulator()
    acc.add(random_image(rng, (8, 8, 3)))
    before = acc.counts()
    with pytest.raises(ValueError, match="expected 3 channels, got 1"):
        acc.add(random_image(rng, (8, 8)))
    np.testing.assert_array_equal(acc.counts(), before)
    assert acc.images == 1


def test_empty_accumulator() -> None:
    acc = HistogramAccumulator()
    assert (acc.channels, acc.images) == (None, 0)
    with pytest.raises(ValueError, match="no pixels"):
        acc.distribution()
    with pytest.raises(ValueError, match="no counts"):
        acc.counts()
    with pytest.raises(ValueError, match="no pixels"):
        HistogramAccumulator.from_counts(np.zeros((1, 256), np.uint64)).distribution()
    with pytest.raises(ValueError, match="empty"):
        acc.add(np.zeros((0, 3, 3), np.uint8))
    assert acc.channels is None


def test_accumulator_is_thread_safe(rng: np.random.Generator) -> None:
    images = [random_image(rng, (300, 250, 3)) for _ in range(8)]
    acc = HistogramAccumulator()
    with ThreadPoolExecutor(4) as pool:
        list(pool.map(acc.add, images * 4))
    expected = (
        sum(
            np.stack([np.bincount(im[:, :, c].ravel(), minlength=256) for c in range(3)])
            for im in images
        )
        * 4
    )
    np.testing.assert_array_equal(acc.counts(), expected)
    assert acc.images == 32


# --- KL divergence and KLD -------------------------------------------------------------------


def random_distribution(rng: np.random.Generator, n: int, zeros: float) -> NDArray[np.float64]:
    weights = rng.random(n) * (rng.random(n) >= zeros)
    weights[rng.integers(n)] += 0.1
    return weights / weights.sum()


@pytest.mark.parametrize("zeros", [0.0, 0.3, 0.8])
@pytest.mark.parametrize("skip_empty", [True, False])
@pytest.mark.parametrize("eps", [1e-20, 1e-3])
def test_kl_divergence_matches_numpy(
    rng: np.random.Generator, zeros: float, skip_empty: bool, eps: float
) -> None:
    for _ in range(20):
        p, q = random_distribution(rng, 256, zeros), random_distribution(rng, 256, zeros)
        expected = reference.kl_divergence_ref(p, q, eps, skip_empty)
        assert kl_divergence(p, q, eps, skip_empty) == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_kl_divergence_of_itself_is_zero(rng: np.random.Generator) -> None:
    p = random_distribution(rng, 256, 0.5)
    assert kl_divergence(p, p) == 0.0
    assert kl_divergence(p, p, skip_empty=False) == 0.0


def test_kl_divergence_is_not_renormalised() -> None:
    p, q = np.array([2.0, 1.0, 0.0]), np.array([1.0, 1.0, 1.0])
    assert kl_divergence(p, q, eps=0.0) == pytest.approx(2 * np.log(2.0), rel=1e-15)
    # Lists and integer arrays are converted to float64.
    assert kl_divergence([2, 1, 0], [1, 1, 1], eps=0.0) == kl_divergence(p, q, eps=0.0)


def test_skip_empty_drops_bins_and_can_go_negative() -> None:
    p, q = np.array([0.5, 0.5, 0.0]), np.array([0.0, 0.6, 0.4])
    assert kl_divergence(p, q) == pytest.approx(0.5 * np.log(0.5 / 0.6), rel=1e-14)
    assert kl_divergence(p, q) < 0
    assert kl_divergence(p, q, eps=0.0, skip_empty=False) == np.inf


@pytest.mark.parametrize(
    ("p", "q", "eps", "message"),
    [
        ([0.5, 0.5], [1.0], 1e-20, "equal lengths, got 2 and 1"),
        ([], [], 1e-20, "at least one bin"),
        ([0.5, -0.5], [0.5, 0.5], 1e-20, r"p\[1\] = -0.5"),
        ([0.5, 0.5], [np.nan, 0.5], 1e-20, r"q\[0\] = NaN"),
        ([np.inf, 0.5], [0.5, 0.5], 1e-20, r"p\[0\] = inf"),
        ([0.5, 0.5], [0.5, 0.5], -1.0, "eps must be finite"),
        ([0.5, 0.5], [0.5, 0.5], np.nan, "eps must be finite"),
        ([[0.5, 0.5]], [[0.5, 0.5]], 1e-20, r"shape \(N,\)"),
    ],
)
def test_kl_divergence_refuses_bad_inputs(p: object, q: object, eps: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        kl_divergence(p, q, eps)  # type: ignore[arg-type]


def test_kl_divergence_refuses_non_real_dtypes() -> None:
    with pytest.raises(TypeError, match="real numbers"):
        kl_divergence(np.array([1j, 0]), np.array([0.5, 0.5]))


@pytest.mark.parametrize("channels", [1, 3])
def test_kld_score_matches_numpy(rng: np.random.Generator, channels: int) -> None:
    acc = HistogramAccumulator()
    for _ in range(3):
        acc.add(smooth_image(rng, 80, 100, channels))
    baseline = acc.distribution()
    for image in [smooth_image(rng, 90, 70, channels), random_image(rng, (50, 60, channels))]:
        for skip_empty in (True, False):
            expected = reference.kld_score_ref(as_3d(image), baseline, 1e-20, skip_empty)
            score = kld_score(image, baseline, skip_empty=skip_empty)
            assert score == pytest.approx(expected, rel=1e-12, abs=1e-14)
        assert kld_score(image, acc) == kld_score(image, baseline)
        assert kld_score(image[::-1, ::2], baseline) == pytest.approx(
            reference.kld_score_ref(as_3d(np.ascontiguousarray(image[::-1, ::2])), baseline),
            rel=1e-12,
        )


def test_kld_score_of_the_baseline_itself_is_zero(rng: np.random.Generator) -> None:
    image = smooth_image(rng, 64, 64, 3)
    assert kld_score(image, histograms(image)) == 0.0


def test_kld_score_refuses_bad_baselines(rng: np.random.Generator) -> None:
    image = random_image(rng, (10, 10, 3))
    with pytest.raises(ValueError, match="expected 1 channels, got 3"):
        kld_score(image, np.full((1, 256), 1 / 256))
    with pytest.raises(ValueError, match=r"shape \(C, 256\)"):
        kld_score(image, np.full((3, 255), 1 / 255))
    bad = np.full((3, 256), 1 / 256)
    bad[2, 9] = np.nan
    with pytest.raises(ValueError, match=r"baseline\[2, 9\] = NaN"):
        kld_score(image, bad)
    with pytest.raises(ValueError, match="no pixels"):
        kld_score(image, HistogramAccumulator())
    with pytest.raises(TypeError, match="uint8"):
        kld_score(image.astype(np.float32), bad)  # type: ignore[arg-type]


def test_histogram_counts_match_bincount(rng: np.random.Generator) -> None:
    image = random_image(rng, (37, 41, 3))
    counts = histogram_counts(image[:, ::-1])
    assert counts.dtype == np.uint64
    for c in range(3):
        np.testing.assert_array_equal(counts[c], np.bincount(image[:, :, c].ravel(), minlength=256))
    np.testing.assert_array_equal(histogram_counts(image[:, :, 1])[0], counts[1])


@given(
    hnp.arrays(np.uint8, hnp.array_shapes(min_dims=3, max_dims=3, min_side=1, max_side=24)),
    st.booleans(),
)
@settings(max_examples=60, deadline=None)
def test_kld_score_counts_is_kld_score_bit_for_bit(image: NDArray[np.uint8], skip: bool) -> None:
    image = image[:, :, : max(1, min(image.shape[2], 4))]
    baseline = HistogramAccumulator()
    baseline.add(np.roll(image, 1, axis=0) // 2)
    counts = histogram_counts(image)
    assert kld_score_counts(counts, baseline, skip_empty=skip) == kld_score(
        image, baseline, skip_empty=skip
    )


def test_add_counts_is_add_and_bad_counts_change_nothing(rng: np.random.Generator) -> None:
    images = [random_image(rng, (20, 30, 3)), random_image(rng, (9, 7, 3))]
    by_image, by_counts = HistogramAccumulator(), HistogramAccumulator()
    for image in images:
        by_image.add(image)
        by_counts.add_counts(histogram_counts(image).astype(np.int64))
    np.testing.assert_array_equal(by_counts.counts(), by_image.counts())
    assert by_counts.images == by_image.images == 2
    unequal = np.zeros((3, 256), np.uint64)
    unequal[0, 0] = 1
    for bad, error, message in [
        (unequal, ValueError, "equal sums"),
        (np.zeros((3, 256), np.uint64), ValueError, "no pixels"),
        (np.ones((1, 256), np.uint64), ValueError, "expected 3 channels"),
        (np.ones((3, 256)), TypeError, "integer array"),
    ]:
        with pytest.raises(error, match=message):
            by_counts.add_counts(bad)
        with pytest.raises(error, match=message if bad.shape[0] == 3 else "channels"):
            kld_score_counts(bad, by_image)
    np.testing.assert_array_equal(by_counts.counts(), by_image.counts())


# --- JIH -------------------------------------------------------------------------------------


@pytest.mark.parametrize("bins", [10, 256, 1, 2, 16, 64, 128])
def test_jih_matches_histogram2d(rng: np.random.Generator, bins: int) -> None:
    pairs = [
        (random_image(rng, (40, 70)), random_image(rng, (40, 70))),
        (smooth_image(rng, 300, 330, 1), smooth_image(rng, 300, 330, 1)),
    ]
    a = smooth_image(rng, 200, 300, 1)
    pairs.append(
        (a, np.clip(a.astype(int) + rng.integers(-20, 30, a.shape), 0, 255).astype(np.uint8))
    )
    for a, b in pairs:
        expected = reference.jih_score_ref(a, b, bins)
        assert jih_score(a, b, bins) == pytest.approx(expected, rel=1e-12)


def test_jih_default_bins_of_the_authors(rng: np.random.Generator) -> None:
    a, b = smooth_image(rng, 120, 90, 1), smooth_image(rng, 120, 90, 1)
    # The authors call np.histogram2d without bins, i.e. numpy's default 10.
    H, _, _ = np.histogram2d(a.ravel(), b.ravel(), range=((0, 256), (0, 256)))
    s, d = np.linalg.norm((H + H.T) / 2), np.linalg.norm((H - H.T) / 2)
    assert jih_score(a, b, bins=10) == pytest.approx(0.5 * ((s - d) / (s + d) + 1), rel=1e-12)


def test_jih_extremes(rng: np.random.Generator) -> None:
    a = smooth_image(rng, 100, 120, 1)
    assert jih_score(a, a) == 1.0
    assert jih_score(a, a, bins=10) == 1.0
    # The "antisymmetric partner": every pair (i, j) has i < j, so H has no transposed twin.
    low = (a // 2).astype(np.uint8)
    assert jih_score(low, low + 128) == 0.5
    assert jih_score(low + 128, low) == 0.5


def test_jih_single_colour_images() -> None:
    black, white = np.zeros((20, 30), np.uint8), np.full((20, 30), 255, np.uint8)
    assert jih_score(black, black) == 1.0
    assert jih_score(black, white) == 0.5
    assert jih_score(black, white, bins=1) == 1.0
    grey = np.full((20, 30), 100, np.uint8)
    assert jih_score(grey, grey + 5, bins=2) == 1.0  # same bin
    assert jih_score(grey, grey + 5) == 0.5


def test_jih_strided_views(rng: np.random.Generator) -> None:
    a, b = smooth_image(rng, 260, 300, 3), smooth_image(rng, 260, 300, 3)
    views = [
        (a[:, :, 0], b[:, :, 2]),
        (a[:4:-1, ::2, 1], b[:-5, ::-2, 0]),
        (a[:, :, 0].T, b[:, :, 0].T),
    ]
    for va, vb in views:
        contiguous = (np.ascontiguousarray(va), np.ascontiguousarray(vb))
        for bins in (10, 256):
            assert jih_score(va, vb, bins) == jih_score(*contiguous, bins)
            assert jih_score(va, vb, bins) == pytest.approx(
                reference.jih_score_ref(*contiguous, bins), rel=1e-12
            )


def test_jih_refuses_bad_arguments(rng: np.random.Generator) -> None:
    a = random_image(rng, (10, 12))
    with pytest.raises(ValueError, match=r"equal shapes, got \(10, 12\) and \(12, 10\)"):
        jih_score(a, a.T.copy())
    for bins in [0, 3, 100, 257, 512, -1]:
        with pytest.raises(ValueError, match=f"divisor of 256.*got {bins}"):
            jih_score(a, a, bins)
    with pytest.raises(ValueError, match=r"gray image of shape \(H, W\)"):
        jih_score(random_image(rng, (10, 12, 3)), random_image(rng, (10, 12, 3)))
    with pytest.raises(ValueError, match="empty"):
        jih_score(np.zeros((0, 4), np.uint8), np.zeros((0, 4), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        jih_score(a.astype(np.float64), a)  # type: ignore[arg-type]


# --- properties ------------------------------------------------------------------------------

weights = hnp.arrays(np.float64, st.integers(1, 300), elements=st.floats(0.0, 1.0))


def normalise(w: NDArray[np.float64]) -> NDArray[np.float64]:
    return w / w.sum()


@settings(max_examples=60, deadline=None)
@given(weights, st.booleans())
def test_property_kl_of_itself_is_zero(w: NDArray[np.float64], skip_empty: bool) -> None:
    if w.sum() > 0:
        p = normalise(w)
        assert kl_divergence(p, p, skip_empty=skip_empty) == 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 300).flatmap(
        lambda n: st.tuples(*[hnp.arrays(np.float64, n, elements=st.floats(0.0, 1.0))] * 2)
    )
)
def test_property_kl_is_non_negative(pair: tuple[NDArray[np.float64], NDArray[np.float64]]) -> None:
    wp, wq = pair
    if wp.sum() > 0 and wq.sum() > 0:
        p, q = normalise(wp), normalise(wq)
        # A true divergence without skipping; with skipping only when q covers p's support.
        assert kl_divergence(p, q, skip_empty=False) >= -1e-12
        q_full = normalise(wq + 1e-6)
        assert kl_divergence(p, q_full, skip_empty=True) >= -1e-12


images = st.tuples(st.integers(1, 40), st.integers(1, 40)).flatmap(
    lambda shape: st.tuples(*[hnp.arrays(np.uint8, shape)] * 2)
)


@settings(max_examples=60, deadline=None)
@given(images, st.sampled_from([1, 8, 10, 256]))
def test_property_jih_bounded_reflexive_symmetric(pair: tuple[Image, Image], bins: int) -> None:
    a, b = pair
    score = jih_score(a, b, bins)
    assert 0.5 <= score <= 1.0
    assert jih_score(b, a, bins) == score
    assert jih_score(a, a, bins) == 1.0
