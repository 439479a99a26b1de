"""Texture similarity: intensity histograms, the paper's KLD score and its JIH score.

The kernels run in Rust on the image memory itself (any strides, no copy) and release the GIL.
Images are ``uint8`` NumPy arrays of shape ``(H, W)`` (gray) or ``(H, W, C)`` with
``1 <= C <= 4`` (colour channels in stored order, e.g. BGR as OpenCV decodes them).

The paper's Method 1 compares each new image with the session-0 baseline: pool session 0 in a
:class:`HistogramAccumulator`, then call :func:`kld_score`. Method 3 scores a loop-closure pair
with :func:`jih_score`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gtslam import _core
from gtslam._arrays import as_float64, as_image
from gtslam._core import HistogramAccumulator

__all__ = [
    "HistogramAccumulator",
    "histogram_counts",
    "histograms",
    "jih_score",
    "kl_divergence",
    "kld_score",
    "kld_score_counts",
]


def histograms(image: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Normalised intensity histogram of each channel of an image.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, C) with 1 <= C <= 4
        Any strides (crops, channel slices and flipped views are read in place).

    Returns
    -------
    ndarray of float64, shape (C, 256)
        Row ``c`` holds the fraction of pixels of channel ``c`` with each intensity 0..255
        (a gray image gives one row); every row sums to 1.

    Raises
    ------
    TypeError
        If ``image`` is not a uint8 NumPy array.
    ValueError
        If it is empty or its shape is not one of the above.

    Examples
    --------
    >>> import numpy as np
    >>> p = histograms(np.array([[0, 0, 0, 255]], np.uint8))
    >>> p.shape, float(p[0, 0]), float(p[0, 255])
    ((1, 256), 0.75, 0.25)
    """
    return _core.histograms(as_image(image, "image"))


def histogram_counts(image: NDArray[np.uint8]) -> NDArray[np.uint64]:
    """Intensity counts of each channel of an image: :func:`histograms` before dividing by the
    pixel count. Count an image once and use the counts for both :func:`kld_score_counts` and
    :meth:`HistogramAccumulator.add_counts`.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, C) with 1 <= C <= 4
        Any strides.

    Returns
    -------
    ndarray of uint64, shape (C, 256)
        Row ``c`` counts the pixels of channel ``c`` with each intensity; every row sums to
        ``H * W``.

    Raises
    ------
    TypeError
        If ``image`` is not a uint8 NumPy array.
    ValueError
        If it is empty or its shape is not one of the above.

    Examples
    --------
    >>> import numpy as np
    >>> counts = histogram_counts(np.array([[0, 0, 0, 255]], np.uint8))
    >>> counts.dtype, int(counts[0, 0]), int(counts[0, 255])
    (dtype('uint64'), 3, 1)
    """
    return _core.histogram_counts(as_image(image, "image"))


def kl_divergence(p: ArrayLike, q: ArrayLike, eps: float = 1e-20, skip_empty: bool = True) -> float:
    """The paper's per-channel divergence ``KLD_c = Σ_b p_b · ln((p_b + eps) / (q_b + eps))``.

    Parameters
    ----------
    p, q : array_like of float, shape (N,)
        Distributions of equal, non-zero length with finite, non-negative entries. They are used
        as given, not renormalised.
    eps : float, default 1e-20
        The paper's epsilon inside the logarithm; finite and >= 0.
    skip_empty : bool, default True
        Sum only over bins where both ``p_b`` and ``q_b`` are non-zero, as the authors' code
        does. The result is then no true divergence: for normalised inputs it can be negative
        unless ``q`` is non-zero wherever ``p`` is. With False every bin with ``p_b > 0``
        counts (bins with ``p_b = 0`` always contribute 0); then the result is >= 0 for
        normalised inputs, and ``inf`` if ``eps = 0`` and some ``q_b = 0 < p_b``.

    Returns
    -------
    float
        The divergence in nats (natural logarithm).

    Raises
    ------
    TypeError
        If ``p`` or ``q`` does not hold real numbers.
    ValueError
        On unequal or zero lengths, a wrong number of dimensions, negative or non-finite
        entries, or an invalid ``eps``.

    Examples
    --------
    >>> round(kl_divergence([0.5, 0.5, 0.0], [0.25, 0.25, 0.5], eps=0.0), 6)
    0.693147
    """
    return _core.kl_divergence(as_float64(p, "p"), as_float64(q, "q"), eps, skip_empty)


def kld_score(
    image: NDArray[np.uint8],
    baseline: ArrayLike | HistogramAccumulator,
    eps: float = 1e-20,
    skip_empty: bool = True,
) -> float:
    """The paper's KLD score: the mean over channels of :func:`kl_divergence` between the
    image's :func:`histograms` and a baseline distribution.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, C) with 1 <= C <= 4
        Any strides.
    baseline : array_like of float, shape (C, 256), or HistogramAccumulator
        The baseline distribution per channel (``C`` as in ``image``), e.g. the pooled
        session-0 images; an accumulator stands for its ``distribution()``.
    eps, skip_empty
        As in :func:`kl_divergence`; the defaults reproduce the authors' code.

    Returns
    -------
    float
        0 when the image's histograms equal the baseline; larger means more different.

    Raises
    ------
    TypeError
        If ``image`` is not a uint8 array or ``baseline`` does not hold real numbers.
    ValueError
        On a wrong or empty image, a baseline of the wrong shape or channel count, invalid
        baseline values, an invalid ``eps``, or an empty accumulator.
    """
    return _core.kld_score(as_image(image, "image"), _distribution(baseline), eps, skip_empty)


def kld_score_counts(
    counts: NDArray[np.integer],
    baseline: ArrayLike | HistogramAccumulator,
    eps: float = 1e-20,
    skip_empty: bool = True,
) -> float:
    """:func:`kld_score` of an image given by its :func:`histogram_counts`; equal to it bit
    for bit.

    Parameters
    ----------
    counts : ndarray of integers, shape (C, 256) with 1 <= C <= 4
        One image's counts: non-negative, every row with the same, positive sum.
    baseline, eps, skip_empty
        As in :func:`kld_score`.

    Raises
    ------
    TypeError
        If ``counts`` is not an integer array or ``baseline`` does not hold real numbers.
    ValueError
        On a wrong shape, negative counts, unequal or zero row sums, or any of
        :func:`kld_score`'s baseline errors.

    Examples
    --------
    >>> import numpy as np
    >>> image = np.full((4, 4, 3), 7, np.uint8)
    >>> baseline = HistogramAccumulator()
    >>> baseline.add(np.full((4, 4, 3), 9, np.uint8))
    >>> kld_score_counts(histogram_counts(image), baseline) == kld_score(image, baseline)
    True
    """
    return _core.kld_score_counts(counts, _distribution(baseline), eps, skip_empty)


def _distribution(baseline: ArrayLike | HistogramAccumulator) -> NDArray[np.float64]:
    if isinstance(baseline, HistogramAccumulator):
        return baseline.distribution()
    return as_float64(baseline, "baseline")


def jih_score(image_a: NDArray[np.uint8], image_b: NDArray[np.uint8], bins: int = 256) -> float:
    """The paper's joint-intensity-histogram symmetry score of two gray images.

    ``H[i, j]`` counts the pixel positions where ``bin(a) = i`` and ``bin(b) = j``, with
    ``bin(v) = floor(v · bins / 256)``. With ``S = (H + Hᵀ) / 2``, ``A = (H − Hᵀ) / 2`` and
    Frobenius norms, ``JIH = ½((‖S‖ − ‖A‖) / (‖S‖ + ‖A‖) + 1)``. The images are compared pixel
    by pixel as given (no registration), as the authors do.

    Parameters
    ----------
    image_a, image_b : ndarray of uint8, shape (H, W)
        Gray images of equal shape, any strides.
    bins : int, default 256
        Bins per axis: a divisor of 256 (1, 2, 4, ..., 256), or 10 to match the authors'
        ``np.histogram2d(a.ravel(), b.ravel(), range=((0, 256), (0, 256)))``.

    Returns
    -------
    float
        1 for a symmetric ``H`` (e.g. identical images). Counts are non-negative, so
        ``‖S‖ >= ‖A‖`` and the score is at least 0.5, reached when no pair of bins occurs in
        both orders (e.g. ``b = a + 128`` with ``a < 128``).

    Raises
    ------
    TypeError
        If an image is not a uint8 array.
    ValueError
        On empty images, images that are not 2-D, unequal shapes or an invalid ``bins``.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.arange(100, dtype=np.uint8).reshape(10, 10)
    >>> jih_score(a, a), jih_score(a, a + 128)
    (1.0, 0.5)
    """
    return _core.jih_score(as_image(image_a, "image_a"), as_image(image_b, "image_b"), bins)
