//! `gtslam._core`: the PyO3 binding of the gtslam numeric kernels.
//!
//! This crate only converts and checks arguments, releases the GIL around heavy work and maps
//! core errors to Python exceptions; the numerics live in the `gtslam_*` crates.

mod convert;
mod errors;
mod estimate;
mod geometry;
mod place;
mod signals;
mod texture;

use pyo3::prelude::*;

#[pymodule(gil_used = false)]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GtslamError", py.get_type::<errors::GtslamError>())?;
    m.add("EstimationError", py.get_type::<errors::EstimationError>())?;
    texture::register(m)?;
    geometry::register(m)?;
    estimate::register(m)?;
    place::register(m)?;
    Ok(())
}
