//! Bindings of `gtslam_geometry`.

use pyo3::prelude::*;

/// Adds this module's functions and classes to `_core`.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
