"""Texture kernels against the best NumPy/OpenCV alternatives on 1266x711 images.

Run ``pytest benches/python/test_bench_texture.py --benchmark-enable --benchmark-only`` to
time; by default each benchmark runs once as a correctness test. Inputs are floor-like textures
(octaves of upsampled noise), not white noise, whose histograms are narrow like real floors'.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import cv2
import gtslam
import numpy as np
import pytest
from numpy.typing import NDArray

HEIGHT, WIDTH = 711, 1266
Image = NDArray[np.uint8]
Benchmark = Callable[..., Any]


def floor_texture(seed: int, channels: int) -> Image:
    """Octaves of bilinearly upsampled noise (cells of 1 to 64 px, amplitude ∝ cell^¼),
    shared by the channels with a per-channel tint, mean 120."""
    rng = np.random.default_rng(seed)
    field = np.zeros((HEIGHT, WIDTH, channels), np.float32)
    for octave in range(7):
        cell = 2**octave
        coarse = rng.standard_normal((HEIGHT // cell + 2, WIDTH // cell + 2)).astype(np.float32)
        up = cv2.resize(coarse, None, fx=cell, fy=cell, interpolation=cv2.INTER_LINEAR)
        tint = 1.0 + 0.2 * rng.standard_normal(channels).astype(np.float32)
        field += cell**0.25 * up[:HEIGHT, :WIDTH, None] * tint
    image = np.clip(120.0 + 7.0 * field, 0, 255).astype(np.uint8)
    return image[:, :, 0] if channels == 1 else image


@pytest.fixture(scope="module")
def bgr() -> Image:
    return floor_texture(1, 3)


@pytest.fixture(scope="module")
def gray_pair() -> tuple[Image, Image]:
    return floor_texture(7, 1), floor_texture(8, 1)


@pytest.fixture(scope="module")
def baseline() -> NDArray[np.float64]:
    acc = gtslam.HistogramAccumulator()
    for seed in (3, 4, 5):
        acc.add(floor_texture(seed, 3))
    return acc.distribution()


def expected_histograms(image: Image) -> NDArray[np.float64]:
    pixels = image.reshape(-1, image.shape[2])
    return np.stack([np.bincount(ch, minlength=256) for ch in pixels.T]) / len(pixels)


# --- histograms ------------------------------------------------------------------------------


def cv2_histograms(image: Image) -> NDArray[np.float64]:
    counts = [cv2.calcHist([image], [c], None, [256], [0, 256]).ravel() for c in range(3)]
    return np.stack(counts).astype(np.float64) / (image.shape[0] * image.shape[1])


def bincount_histograms(image: Image) -> NDArray[np.float64]:
    n = image.shape[0] * image.shape[1]
    return np.stack([np.bincount(image[:, :, c].ravel(), minlength=256) / n for c in range(3)])


@pytest.mark.benchmark(group="histograms")
@pytest.mark.parametrize(
    "kernel",
    [gtslam.histograms, cv2_histograms, bincount_histograms],
    ids=["gtslam", "cv2_calcHist_x3", "np_bincount_x3"],
)
def test_histograms(benchmark: Benchmark, bgr: Image, kernel: Callable[[Image], Any]) -> None:
    result = benchmark(kernel, bgr)
    np.testing.assert_allclose(result, expected_histograms(bgr), rtol=0, atol=1e-15)


# --- JIH -------------------------------------------------------------------------------------


def symmetry(H: NDArray[Any]) -> float:
    """JIH of a joint histogram. Frobenius norms as square sums: ``np.linalg.norm`` goes through
    BLAS, whose thread wake-up costs ~15 ms per call on this VM."""
    H = H.astype(np.float64)
    S, A = (H + H.T) / 2, (H - H.T) / 2
    s, d = np.sqrt(np.sum(S * S)), np.sqrt(np.sum(A * A))
    return float(0.5 * ((s - d) / (s + d) + 1))


def jih_histogram2d(a: Image, b: Image) -> float:
    H, _, _ = np.histogram2d(a.ravel(), b.ravel(), bins=256, range=((0, 256), (0, 256)))
    return symmetry(H)


def jih_cv2(a: Image, b: Image) -> float:
    merged = cv2.merge([a, b])
    return symmetry(cv2.calcHist([merged], [0, 1], None, [256, 256], [0, 256, 0, 256]))


def jih_bincount(a: Image, b: Image) -> float:
    index = a.ravel().astype(np.intp) * 256 + b.ravel()
    return symmetry(np.bincount(index, minlength=65536).reshape(256, 256))


@pytest.mark.benchmark(group="jih")
@pytest.mark.parametrize(
    "kernel",
    [gtslam.jih_score, jih_histogram2d, jih_cv2, jih_bincount],
    ids=["gtslam_256", "np_histogram2d", "cv2_merge_calcHist_2d", "np_bincount_a256b"],
)
def test_jih(
    benchmark: Benchmark, gray_pair: tuple[Image, Image], kernel: Callable[[Image, Image], float]
) -> None:
    a, b = gray_pair
    score = benchmark(kernel, a, b)
    assert score == pytest.approx(jih_bincount(a, b), rel=1e-12)
    assert 0.5 < score < 1.0


@pytest.mark.benchmark(group="jih")
def test_jih_cv2_histogram_only(benchmark: Benchmark, gray_pair: tuple[Image, Image]) -> None:
    """The histogram alone, on an already merged image: a lower bound for any cv2 route."""
    a, b = gray_pair
    merged = cv2.merge([a, b])
    H = benchmark(cv2.calcHist, [merged], [0, 1], None, [256, 256], [0, 256, 0, 256])
    assert symmetry(H) == pytest.approx(gtslam.jih_score(a, b), rel=1e-12)


@pytest.mark.benchmark(group="jih")
def test_jih_gtslam_10_bins(benchmark: Benchmark, gray_pair: tuple[Image, Image]) -> None:
    a, b = gray_pair
    score = benchmark(gtslam.jih_score, a, b, 10)
    H, _, _ = np.histogram2d(a.ravel(), b.ravel(), range=((0, 256), (0, 256)))
    assert score == pytest.approx(symmetry(H), rel=1e-12)


# --- KLD -------------------------------------------------------------------------------------


def kld_numpy(image: Image, baseline: NDArray[np.float64]) -> float:
    p = bincount_histograms(image)
    keep = (p != 0) & (baseline != 0)
    return float(np.sum(p[keep] * np.log((p[keep] + 1e-20) / (baseline[keep] + 1e-20))) / 3)


@pytest.mark.benchmark(group="kld")
@pytest.mark.parametrize("kernel", [gtslam.kld_score, kld_numpy], ids=["gtslam", "numpy"])
def test_kld(
    benchmark: Benchmark,
    bgr: Image,
    baseline: NDArray[np.float64],
    kernel: Callable[[Image, NDArray[np.float64]], float],
) -> None:
    score = benchmark(kernel, bgr, baseline)
    assert score == pytest.approx(kld_numpy(bgr, baseline), rel=1e-12)
    assert score > 0
