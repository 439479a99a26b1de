//! Bindings of `gtslam_estimate`: `estimate_transform` and the frozen `RobustEstimate`.

use gtslam_estimate::{
    estimate_rigid_transform, EstimateConfig, EstimateError, Init, Loss, RansacConfig,
    RobustEstimate, DISTINCT_THRESHOLDS,
};
use numpy::ndarray::{Array2, Dimension};
use numpy::{
    Element, IntoPyArray, PyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyIterator, PyTuple};

use crate::convert;
use crate::errors::{EstimationError, IntoPyResult};

impl<T> IntoPyResult<T> for Result<T, EstimateError> {
    fn into_py_result(self) -> PyResult<T> {
        self.map_err(|e| match e {
            EstimateError::Degenerate(_) => EstimationError::new_err(e.to_string()),
            _ => PyValueError::new_err(e.to_string()),
        })
    }
}

/// A robust SE(2) estimate of the pose of frame b in frame a (read-only).
///
/// ``pose`` is (x, y, theta) in metres and radians, theta in (-pi, pi]; ``cov`` the 3x3
/// covariance in GTSAM Pose2 tangent order (x, y, theta); ``weights`` the final IRLS weight of
/// each correspondence; ``inliers`` the number of correspondences within the RANSAC threshold
/// at the solution; ``runner_up_inliers`` that number for the best RANSAC hypothesis distinct
/// from the winner. ``pose, cov = estimate`` unpacks the first two.
#[pyclass(frozen, get_all, name = "RobustEstimate", module = "gtslam._core")]
pub struct PyRobustEstimate {
    pose: (f64, f64, f64),
    cov: Py<PyArray2<f64>>,
    weights: Py<PyArray1<f64>>,
    iterations: usize,
    converged: bool,
    inliers: usize,
    runner_up_inliers: usize,
}

/// Marks a freshly created array read-only, so the frozen result cannot be mutated through it.
fn read_only<T: Element, D: Dimension>(array: &Bound<'_, PyArray<T, D>>) -> PyResult<()> {
    array
        .try_readwrite()
        .map_err(|e| PyValueError::new_err(e.to_string()))?
        .make_nonwriteable();
    Ok(())
}

impl PyRobustEstimate {
    fn new(py: Python<'_>, estimate: RobustEstimate) -> PyResult<Self> {
        let [x, y, theta] = estimate.pose_vector();
        let cov = Array2::from_shape_fn((3, 3), |(i, j)| estimate.cov[(i, j)]).into_pyarray(py);
        let weights = estimate.weights.into_pyarray(py);
        read_only(&cov)?;
        read_only(&weights)?;
        Ok(Self {
            pose: (x, y, theta),
            cov: cov.unbind(),
            weights: weights.unbind(),
            iterations: estimate.iterations,
            converged: estimate.converged,
            inliers: estimate.inliers,
            runner_up_inliers: estimate.runner_up_inliers,
        })
    }
}

#[pymethods]
impl PyRobustEstimate {
    /// Yields ``pose`` then ``cov``, so that ``pose, cov = estimate`` works.
    fn __iter__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyIterator>> {
        let py = slf.py();
        let this = slf.get();
        let items = PyTuple::new(
            py,
            [
                this.pose.into_pyobject(py)?.into_any(),
                this.cov.bind(py).clone().into_any(),
            ],
        )?;
        items.try_iter()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let (x, y, theta) = self.pose;
        format!(
            "RobustEstimate(pose=(x={x:.6}, y={y:.6}, theta={theta:.6}), inliers={}/{}, \
             runner_up_inliers={}, iterations={}, converged={})",
            self.inliers,
            self.weights.bind(py).len(),
            self.runner_up_inliers,
            self.iterations,
            if self.converged { "True" } else { "False" },
        )
    }
}

/// A non-negative integer argument (the core then checks the lower bound of counts).
fn non_negative(value: i64, name: &str) -> PyResult<u64> {
    u64::try_from(value).map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a non-negative integer, got {value}"
        ))
    })
}

/// A count argument.
fn count(value: i64, name: &str) -> PyResult<usize> {
    // usize is 64 bits wide on every platform the wheels target, so this never saturates.
    non_negative(value, name).map(|v| usize::try_from(v).unwrap_or(usize::MAX))
}

/// See `gtslam.estimate.estimate_transform` for the documentation.
#[pyfunction(
    name = "estimate_transform",
    signature = (
        points_a,
        points_b,
        loss = "geman_mcclure",
        c = 0.354,
        sigma = 1.0,
        init = "ransac",
        ransac_threshold = 0.005,
        ransac_confidence = 0.999,
        ransac_max_iterations = 1000,
        seed = 0,
        max_iterations = 100,
        tolerance = 1e-10,
        ransac_runner_up_ratio = 0.0,
    )
)]
fn estimate_transform_py(
    py: Python<'_>,
    points_a: &Bound<'_, PyAny>,
    points_b: &Bound<'_, PyAny>,
    loss: &str,
    c: f64,
    sigma: f64,
    init: &str,
    ransac_threshold: f64,
    ransac_confidence: f64,
    ransac_max_iterations: i64,
    seed: i64,
    max_iterations: i64,
    tolerance: f64,
    ransac_runner_up_ratio: f64,
) -> PyResult<PyRobustEstimate> {
    let a = convert::points(points_a, "points_a")?;
    let b = convert::points(points_b, "points_b")?;
    let config = EstimateConfig {
        loss: Loss::from_name(loss, c).into_py_result()?,
        sigma,
        init: Init::from_name(init).into_py_result()?,
        ransac: RansacConfig {
            threshold: ransac_threshold,
            confidence: ransac_confidence,
            max_iterations: count(ransac_max_iterations, "ransac_max_iterations")?,
            seed: non_negative(seed, "seed")?,
            runner_up_ratio: ransac_runner_up_ratio,
        },
        max_iterations: count(max_iterations, "max_iterations")?,
        tolerance,
    };
    let estimate = py
        .detach(|| estimate_rigid_transform(&a, &b, &config))
        .into_py_result()?;
    PyRobustEstimate::new(py, estimate)
}

/// Adds this module's functions and classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobustEstimate>()?;
    m.add_function(wrap_pyfunction!(estimate_transform_py, m)?)?;
    m.add("RUNNER_UP_DISTINCT_THRESHOLDS", DISTINCT_THRESHOLDS)?;
    Ok(())
}
