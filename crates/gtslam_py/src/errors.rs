//! Python exception types and the conversion of core-crate errors into them.
//!
//! The orphan rule forbids `impl From<CoreError> for PyErr`, so each binding module implements
//! [`IntoPyResult`] for its crate's error type and calls `.into_py_result()` at the boundary.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::PyResult;

create_exception!(
    _core,
    GtslamError,
    PyException,
    "Base class of every error gtslam raises on purpose."
);
create_exception!(
    _core,
    EstimationError,
    GtslamError,
    "A transform could not be estimated: degenerate geometry or no convergence."
);

/// Converts a core-crate `Result` into a `PyResult` with the right Python exception.
pub trait IntoPyResult<T> {
    /// Maps the error side to a Python exception.
    fn into_py_result(self) -> PyResult<T>;
}
