//! Checked conversions from Python objects to core-crate inputs.
//!
//! Every check names the argument and the expected dtype and shape, so a caller mistake becomes a
//! `TypeError` (wrong type or dtype) or `ValueError` (wrong shape, empty, non-finite) that says
//! what was expected. Images stay zero-copy views with their original strides.

use nalgebra::{Matrix3, Matrix4, Point2};
use numpy::ndarray::{ArrayView2, ArrayView3, Axis, Ix2, Ix3};
use numpy::{
    PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Describes the dtype and shape of `obj` for error messages.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<PyUntypedArray>() {
        Ok(array) => {
            let dtype = array
                .dtype()
                .str()
                .map_or_else(|_| "?".to_owned(), |s| s.to_string());
            format!("an array of dtype {dtype} and shape {:?}", array.shape())
        }
        Err(_) => {
            let name = obj
                .get_type()
                .name()
                .map_or_else(|_| "?".to_owned(), |s| s.to_string());
            format!("an object of type {name}")
        }
    }
}

/// Extracts a read-only uint8 array of any dimensionality.
pub fn readonly_u8<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, u8>> {
    obj.extract::<PyReadonlyArrayDyn<'py, u8>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name} must be a numpy uint8 array of shape {expected}, got {}",
            describe(obj)
        ))
    })
}

/// Views a `(H, W)` or `(H, W, C)` uint8 array with `1 <= C <= 4` as `(H, W, C)`, zero-copy.
pub fn image_view<'a>(
    array: &'a PyReadonlyArrayDyn<'_, u8>,
    name: &str,
) -> PyResult<ArrayView3<'a, u8>> {
    const EXPECTED: &str = "(H, W) or (H, W, C) with 1 <= C <= 4";
    let view = array.as_array();
    let view3 = match view.ndim() {
        2 => view
            .into_dimensionality::<Ix2>()
            .map(|v| v.insert_axis(Axis(2))),
        3 => view.into_dimensionality::<Ix3>(),
        n => {
            return Err(PyValueError::new_err(format!(
                "{name} must have shape {EXPECTED}, got {n} dimensions {:?}",
                array.shape()
            )))
        }
    }
    .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let (h, w, c) = view3.dim();
    if !(1..=4).contains(&c) {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {EXPECTED}, got {c} channels in shape {:?}",
            array.shape()
        )));
    }
    if h == 0 || w == 0 {
        return Err(PyValueError::new_err(format!(
            "{name} is empty (shape {:?}); expected at least one pixel",
            array.shape()
        )));
    }
    Ok(view3)
}

/// Views a non-empty `(H, W)` uint8 array (a gray image), zero-copy.
pub fn gray_view<'a>(
    array: &'a PyReadonlyArrayDyn<'_, u8>,
    name: &str,
) -> PyResult<ArrayView2<'a, u8>> {
    let view = array.as_array();
    let gray = view.into_dimensionality::<Ix2>().map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a gray image of shape (H, W), got shape {:?}",
            array.shape()
        ))
    })?;
    if gray.is_empty() {
        return Err(PyValueError::new_err(format!(
            "{name} is empty (shape {:?}); expected at least one pixel",
            array.shape()
        )));
    }
    Ok(gray)
}

/// Extracts a read-only float64 2-D array.
pub fn readonly_f64_2d<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<PyReadonlyArray2<'py, f64>> {
    obj.extract::<PyReadonlyArray2<'py, f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name} must be a numpy float64 array of shape {expected}, got {}",
            describe(obj)
        ))
    })
}

/// Rejects NaN and infinities, naming the first offending row.
fn check_finite(values: impl Iterator<Item = f64>, name: &str, width: usize) -> PyResult<()> {
    for (i, v) in values.enumerate() {
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!(
                "{name} must be finite, found {v} at row {}",
                i / width
            )));
        }
    }
    Ok(())
}

/// Reads an `(N, 2)` float64 array of finite points (N may be 0).
pub fn points(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Point2<f64>>> {
    let array = readonly_f64_2d(obj, name, "(N, 2)")?;
    let view = array.as_array();
    if view.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, 2), got {:?}",
            view.shape()
        )));
    }
    check_finite(view.iter().copied(), name, 2)?;
    Ok(view
        .rows()
        .into_iter()
        .map(|r| Point2::new(r[0], r[1]))
        .collect())
}

/// Reads a finite `(R, C)` float64 array into row-major values, checking the shape.
fn fixed_matrix(obj: &Bound<'_, PyAny>, name: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let expected = format!("({rows}, {cols})");
    let array = readonly_f64_2d(obj, name, &expected)?;
    let view = array.as_array();
    if view.dim() != (rows, cols) {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {expected}, got {:?}",
            view.shape()
        )));
    }
    check_finite(view.iter().copied(), name, cols)?;
    Ok(view.iter().copied().collect())
}

/// Reads a finite 3x3 float64 matrix.
pub fn matrix3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    Ok(Matrix3::from_row_slice(&fixed_matrix(obj, name, 3, 3)?))
}

/// Reads a finite 4x4 float64 matrix.
pub fn matrix4(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix4<f64>> {
    Ok(Matrix4::from_row_slice(&fixed_matrix(obj, name, 4, 4)?))
}
