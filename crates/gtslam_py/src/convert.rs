//! Checked conversions from Python objects to core-crate inputs.
//!
//! Every check names the argument and the expected dtype and shape, so a caller mistake becomes a
//! `TypeError` (wrong type or dtype) or `ValueError` (wrong shape, empty, non-finite) that says
//! what was expected. Images stay zero-copy views with their original strides.

use nalgebra::{Matrix3, Matrix4, Point2};
use numpy::ndarray::{Array2, ArrayD, ArrayView2, ArrayView3, Axis, Dimension, Ix1, Ix2, Ix3};
use numpy::{
    Element, PyReadonlyArray, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Describes the dtype and shape of `obj` for error messages.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        let dtype = array
            .dtype()
            .str()
            .map_or_else(|_| "?".to_owned(), |s| s.to_string());
        return format!("an array of dtype {dtype} and shape {:?}", array.shape());
    }
    let name = obj
        .get_type()
        .name()
        .map_or_else(|_| "?".to_owned(), |s| s.to_string());
    format!("an object of type {name}")
}

/// Extracts a read-only array of element type `T` and dimensionality `D`.
///
/// A wrong type or dtype is a `TypeError`; the right dtype with the wrong number of dimensions
/// is a `ValueError` (a shape mistake), as NumPy reports them.
fn readonly<'py, T: Element, D: Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    dtype: &str,
    expected: &str,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    if let Ok(array) = obj.extract::<PyReadonlyArray<'py, T, D>>() {
        return Ok(array);
    }
    if let Ok(array) = obj.extract::<PyReadonlyArrayDyn<'py, T>>() {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {expected}, got {:?}",
            array.shape()
        )));
    }
    Err(PyTypeError::new_err(format!(
        "{name} must be a numpy {dtype} array of shape {expected}, got {}",
        describe(obj)
    )))
}

/// Extracts a read-only uint8 array of any dimensionality.
pub fn readonly_u8<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, u8>> {
    readonly(obj, name, "uint8", expected)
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
    readonly(obj, name, "float64", expected)
}

/// Extracts a read-only float32 3-D array.
pub fn readonly_f32_3d<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<numpy::PyReadonlyArray3<'py, f32>> {
    readonly(obj, name, "float32", expected)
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
    // Fast path for C-contiguous input (the usual case): a flat pass, no ndarray iterators.
    if let Some(flat) = view.as_slice() {
        check_finite(flat.iter().copied(), name, 2)?;
        return Ok(flat
            .chunks_exact(2)
            .map(|p| Point2::new(p[0], p[1]))
            .collect());
    }
    check_finite(view.iter().copied(), name, 2)?;
    Ok(view
        .rows()
        .into_iter()
        .map(|r| Point2::new(r[0], r[1]))
        .collect())
}

/// Reads a finite `(R, C)` float64 array into row-major values, checking the shape.
fn fixed_matrix(
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<Vec<f64>> {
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

/// Reads a `(K, M, 2)` float64 array of K polygons of M vertices (K may be 0) into K·M points in
/// polygon order, with K and M. Finiteness is left to the caller, which can name the polygon.
pub fn polygons(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<Point2<f64>>, usize, usize)> {
    let array = readonly::<f64, Ix3>(obj, name, "float64", "(K, M, 2)")?;
    let view = array.as_array();
    let (k, m, dims) = view.dim();
    if dims != 2 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (K, M, 2), got {:?}",
            view.shape()
        )));
    }
    let vertices = match view.as_slice() {
        Some(flat) => flat
            .chunks_exact(2)
            .map(|p| Point2::new(p[0], p[1]))
            .collect(),
        None => view
            .lanes(Axis(2))
            .into_iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect(),
    };
    Ok((vertices, k, m))
}

/// Reads a 1-D float64 array (e.g. a distribution) into a `Vec`; values are left to the caller.
pub fn vector_f64(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let array = readonly::<f64, Ix1>(obj, name, "float64", "(N,)")?;
    let view = array.as_array();
    Ok(view.iter().copied().collect())
}

/// Reads an array of integer dtype `T` as `u64`, or `None` if `obj` is no such array.
fn integer_array<T>(obj: &Bound<'_, PyAny>, name: &str) -> Option<PyResult<ArrayD<u64>>>
where
    T: Element + Copy + TryInto<u64> + std::fmt::Display,
{
    let array = obj.extract::<PyReadonlyArrayDyn<'_, T>>().ok()?;
    let view = array.as_array();
    let values = view
        .iter()
        .map(|&v| {
            v.try_into().map_err(|_| {
                PyValueError::new_err(format!("{name} must be non-negative, found {v}"))
            })
        })
        .collect::<PyResult<Vec<u64>>>();
    Some(values.and_then(|values| {
        ArrayD::from_shape_vec(view.raw_dim(), values)
            .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
    }))
}

/// Reads a 2-D array of any integer dtype (e.g. saved counts) as `u64`, refusing negatives.
pub fn counts_u64(obj: &Bound<'_, PyAny>, name: &str, expected: &str) -> PyResult<Array2<u64>> {
    let counts = integer_array::<u64>(obj, name)
        .or_else(|| integer_array::<i64>(obj, name))
        .or_else(|| integer_array::<u32>(obj, name))
        .or_else(|| integer_array::<i32>(obj, name))
        .or_else(|| integer_array::<u16>(obj, name))
        .or_else(|| integer_array::<i16>(obj, name))
        .or_else(|| integer_array::<u8>(obj, name))
        .or_else(|| integer_array::<i8>(obj, name))
        .ok_or_else(|| {
            PyTypeError::new_err(format!(
                "{name} must be a numpy integer array (uint64) of shape {expected}, got {}",
                describe(obj)
            ))
        })??;
    let shape = counts.shape().to_vec();
    counts.into_dimensionality::<Ix2>().map_err(|_| {
        PyValueError::new_err(format!("{name} must have shape {expected}, got {shape:?}"))
    })
}
