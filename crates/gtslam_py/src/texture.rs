//! Bindings of `gtslam_texture`: `histograms`, `histogram_counts`, `HistogramAccumulator`,
//! `kl_divergence`, `kld_score`, `kld_score_counts` and `jih_score`.

use std::sync::{Mutex, MutexGuard, PoisonError};

use gtslam_texture::{HistogramAccumulator, TextureError};
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert;
use crate::errors::IntoPyResult;

const IMAGE: &str = "(H, W) or (H, W, C) with 1 <= C <= 4";
const GRAY: &str = "(H, W)";
const HISTOGRAMS: &str = "(C, 256) with 1 <= C <= 4";

impl<T> IntoPyResult<T> for Result<T, TextureError> {
    fn into_py_result(self) -> PyResult<T> {
        // Every texture error is a caller mistake in an argument's shape or value.
        self.map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// Per-channel normalised intensity histograms, shape (C, 256).
#[pyfunction(name = "histograms")]
fn histograms_py<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let array = convert::readonly_u8(image, "image", IMAGE)?;
    let view = convert::image_view(&array, "image")?;
    let p = py
        .detach(|| gtslam_texture::histograms(view))
        .into_py_result()?;
    Ok(p.into_pyarray(py))
}

/// Per-channel intensity counts of one image, uint64 of shape (C, 256).
#[pyfunction(name = "histogram_counts")]
fn histogram_counts_py<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<u64>>> {
    let array = convert::readonly_u8(image, "image", IMAGE)?;
    let view = convert::image_view(&array, "image")?;
    let counts = py
        .detach(|| gtslam_texture::histogram_counts(view))
        .into_py_result()?;
    Ok(counts.into_pyarray(py))
}

/// The paper's KLD of an image given by its (C, 256) counts against a (C, 256) baseline.
#[pyfunction(
    name = "kld_score_counts",
    signature = (counts, baseline, eps = 1e-20, skip_empty = true)
)]
fn kld_score_counts_py(
    counts: &Bound<'_, PyAny>,
    baseline: &Bound<'_, PyAny>,
    eps: f64,
    skip_empty: bool,
) -> PyResult<f64> {
    let counts = convert::counts_u64(counts, "counts", HISTOGRAMS)?;
    let baseline = convert::readonly_f64_2d(baseline, "baseline", HISTOGRAMS)?;
    gtslam_texture::kld_score_counts(counts.view(), baseline.as_array(), eps, skip_empty)
        .into_py_result()
}

/// The paper's KLD_c of two distributions (natural log).
#[pyfunction(name = "kl_divergence", signature = (p, q, eps = 1e-20, skip_empty = true))]
fn kl_divergence_py(
    p: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    eps: f64,
    skip_empty: bool,
) -> PyResult<f64> {
    let p = convert::vector_f64(p, "p")?;
    let q = convert::vector_f64(q, "q")?;
    gtslam_texture::kl_divergence(&p, &q, eps, skip_empty).into_py_result()
}

/// The paper's KLD of an image against a (C, 256) baseline distribution.
#[pyfunction(name = "kld_score", signature = (image, baseline, eps = 1e-20, skip_empty = true))]
fn kld_score_py(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    baseline: &Bound<'_, PyAny>,
    eps: f64,
    skip_empty: bool,
) -> PyResult<f64> {
    let array = convert::readonly_u8(image, "image", IMAGE)?;
    let view = convert::image_view(&array, "image")?;
    let baseline = convert::readonly_f64_2d(baseline, "baseline", HISTOGRAMS)?;
    let baseline = baseline.as_array();
    py.detach(|| gtslam_texture::kld_score(view, baseline, eps, skip_empty))
        .into_py_result()
}

/// The paper's joint-intensity-histogram symmetry score of two gray images.
#[pyfunction(name = "jih_score", signature = (image_a, image_b, bins = 256))]
fn jih_score_py(
    py: Python<'_>,
    image_a: &Bound<'_, PyAny>,
    image_b: &Bound<'_, PyAny>,
    bins: i64,
) -> PyResult<f64> {
    let array_a = convert::readonly_u8(image_a, "image_a", GRAY)?;
    let array_b = convert::readonly_u8(image_b, "image_b", GRAY)?;
    let a = convert::gray_view(&array_a, "image_a")?;
    let b = convert::gray_view(&array_b, "image_b")?;
    let Ok(bins) = usize::try_from(bins) else {
        return Err(PyValueError::new_err(format!(
            "bins must be a divisor of 256 (1, 2, 4, ..., 256) or 10, got {bins}"
        )));
    };
    py.detach(|| gtslam_texture::jih_score(a, b, bins))
        .into_py_result()
}

/// Pooled per-channel intensity counts over many images, without storing the images: the KLD
/// baseline of a session.
///
/// The channel count is fixed by the first image added. Save the state with ``counts()`` and
/// restore it exactly with ``HistogramAccumulator.from_counts(counts)``. Thread-safe: ``add``
/// releases the GIL while it counts.
///
/// Examples
/// --------
/// >>> import numpy as np
/// >>> from gtslam import HistogramAccumulator, kld_score
/// >>> acc = HistogramAccumulator()
/// >>> for value in (10, 20):
/// ...     acc.add(np.full((4, 4, 3), value, np.uint8))
/// >>> acc
/// HistogramAccumulator(channels=3, images=2, pixels=32)
/// >>> float(acc.distribution()[0, 10])
/// 0.5
/// >>> restored = HistogramAccumulator.from_counts(acc.counts())
/// >>> round(kld_score(np.full((4, 4, 3), 10, np.uint8), restored), 6)
/// 0.693147
#[pyclass(frozen, name = "HistogramAccumulator", module = "gtslam._core")]
pub struct PyHistogramAccumulator {
    inner: Mutex<HistogramAccumulator>,
}

impl PyHistogramAccumulator {
    fn state(&self) -> MutexGuard<'_, HistogramAccumulator> {
        // A panic cannot leave the state half-updated (`merge` validates before it writes).
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

#[pymethods]
impl PyHistogramAccumulator {
    #[new]
    fn new() -> Self {
        Self {
            inner: Mutex::new(HistogramAccumulator::new()),
        }
    }

    /// Restores an accumulator from saved counts.
    ///
    /// Parameters
    /// ----------
    /// counts : ndarray of shape (C, 256), 1 <= C <= 4
    ///     Non-negative integer counts (uint64 or any other integer dtype), one row per channel,
    ///     all rows with the same sum, as returned by ``counts()``.
    ///
    /// Returns
    /// -------
    /// HistogramAccumulator
    ///     With ``images == 0``: the image count is not part of the saved state.
    ///
    /// Raises
    /// ------
    /// TypeError
    ///     If ``counts`` is not an integer array.
    /// ValueError
    ///     On a wrong shape, negative values or rows with different sums.
    #[staticmethod]
    fn from_counts(counts: &Bound<'_, PyAny>) -> PyResult<Self> {
        let counts = convert::counts_u64(counts, "counts", HISTOGRAMS)?;
        Ok(Self {
            inner: Mutex::new(HistogramAccumulator::from_counts(counts).into_py_result()?),
        })
    }

    /// Adds every pixel of an image to the pooled counts.
    ///
    /// Parameters
    /// ----------
    /// image : ndarray of uint8, shape (H, W) or (H, W, C) with 1 <= C <= 4
    ///     Any strides; the first image fixes the channel count.
    ///
    /// Raises
    /// ------
    /// TypeError
    ///     If ``image`` is not a uint8 array.
    /// ValueError
    ///     If it is empty, has a wrong shape, or its channel count differs from the
    ///     accumulator's.
    fn add(&self, py: Python<'_>, image: &Bound<'_, PyAny>) -> PyResult<()> {
        let array = convert::readonly_u8(image, "image", IMAGE)?;
        let view = convert::image_view(&array, "image")?;
        let mut one = HistogramAccumulator::new();
        py.detach(|| one.add(view)).into_py_result()?;
        self.state().merge(&one).into_py_result()
    }

    /// Adds one image given by its counts (``histogram_counts(image)``): the same as
    /// ``add(image)``.
    ///
    /// Parameters
    /// ----------
    /// counts : ndarray of shape (C, 256), 1 <= C <= 4
    ///     One image's non-negative integer counts: all rows with the same, positive sum.
    ///
    /// Raises
    /// ------
    /// TypeError
    ///     If ``counts`` is not an integer array.
    /// ValueError
    ///     On a wrong shape, negative values, unequal or zero row sums, or a channel count
    ///     that differs from the accumulator's; nothing is added then.
    fn add_counts(&self, counts: &Bound<'_, PyAny>) -> PyResult<()> {
        let counts = convert::counts_u64(counts, "counts", HISTOGRAMS)?;
        self.state().add_counts(counts).into_py_result()
    }

    /// The pooled counts, uint64 of shape (C, 256).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     If no image has been added (the channel count is still unknown).
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u64>>> {
        let counts = self.state().counts().map(|c| c.to_owned()).ok_or_else(|| {
            PyValueError::new_err("the accumulator has no counts yet; add an image first")
        })?;
        Ok(counts.into_pyarray(py))
    }

    /// The pooled distribution, float64 of shape (C, 256): each row sums to 1.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     If the accumulator holds no pixels.
    fn distribution<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let distribution = self.state().distribution().into_py_result()?;
        Ok(distribution.into_pyarray(py))
    }

    /// The channel count, or None before the first image.
    #[getter]
    fn channels(&self) -> Option<usize> {
        self.state().channels()
    }

    /// The number of images added to this object (0 after ``from_counts``).
    #[getter]
    fn images(&self) -> u64 {
        self.state().images()
    }

    fn __repr__(&self) -> String {
        let state = self.state();
        let channels = state
            .channels()
            .map_or_else(|| "None".to_owned(), |c| c.to_string());
        format!(
            "HistogramAccumulator(channels={channels}, images={}, pixels={})",
            state.images(),
            state.pixels()
        )
    }
}

/// Adds this module's functions and classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(histograms_py, m)?)?;
    m.add_function(wrap_pyfunction!(kl_divergence_py, m)?)?;
    m.add_function(wrap_pyfunction!(kld_score_py, m)?)?;
    m.add_function(wrap_pyfunction!(histogram_counts_py, m)?)?;
    m.add_function(wrap_pyfunction!(kld_score_counts_py, m)?)?;
    m.add_function(wrap_pyfunction!(jih_score_py, m)?)?;
    m.add_class::<PyHistogramAccumulator>()?;
    Ok(())
}
