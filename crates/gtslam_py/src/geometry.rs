//! Bindings of `gtslam_geometry`: `ground_points`, `footprint`, `lens_pixels` (undistort or
//! distort), `overlap_area`, `overlap_areas`, `simple_overlap_area`, `RemapTable`.

use gtslam_geometry::{
    footprint, overlap_area, overlap_areas, simple_overlap_area, Distortion, FloorCamera,
    GeometryError, Intrinsics, Lens, LensModel, PolygonName, ProjectionMode, RemapTable,
};
use nalgebra::Point2;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::IntoPyResult;
use crate::{convert, signals};

impl<T> IntoPyResult<T> for Result<T, GeometryError> {
    fn into_py_result(self) -> PyResult<T> {
        // Every geometry error is a caller mistake in an argument's value.
        self.map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// Checks `K` and `T_RC` and builds the camera.
fn floor_camera(k: &Bound<'_, PyAny>, t_rc: &Bound<'_, PyAny>) -> PyResult<FloorCamera> {
    let k = convert::matrix3(k, "K")?;
    let t_rc = convert::matrix4(t_rc, "T_RC")?;
    FloorCamera::new(&k, &t_rc).into_py_result()
}

/// An `(N, 2)` float64 array of points.
fn points_array<'py>(py: Python<'py>, points: &[Point2<f64>]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((points.len(), 2), |(i, j)| points[i][j]).into_pyarray(py)
}

/// An image size in pixels: a positive int.
fn image_size(value: i64, name: &str) -> PyResult<u32> {
    u32::try_from(value).ok().filter(|v| *v > 0).ok_or_else(|| {
        PyValueError::new_err(format!(
            "{name} must be a positive number of pixels (at most {}), got {value}",
            u32::MAX
        ))
    })
}

#[allow(non_snake_case)]
#[pyfunction(name = "ground_points", signature = (pixels, K, T_RC, mode = "exact"))]
fn ground_points_py<'py>(
    py: Python<'py>,
    pixels: &Bound<'py, PyAny>,
    K: &Bound<'py, PyAny>,
    T_RC: &Bound<'py, PyAny>,
    mode: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pixels = convert::points(pixels, "pixels")?;
    let camera = floor_camera(K, T_RC)?;
    let mode = mode.parse::<ProjectionMode>().into_py_result()?;
    let floor = py
        .detach(|| camera.ground_points(&pixels, mode))
        .into_py_result()?;
    Ok(points_array(py, &floor))
}

#[allow(non_snake_case)]
#[pyfunction(name = "footprint", signature = (K, T_RC, width, height, mode = "exact"))]
fn footprint_py<'py>(
    py: Python<'py>,
    K: &Bound<'py, PyAny>,
    T_RC: &Bound<'py, PyAny>,
    width: i64,
    height: i64,
    mode: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let camera = floor_camera(K, T_RC)?;
    let (width, height) = (image_size(width, "width")?, image_size(height, "height")?);
    let mode = mode.parse::<ProjectionMode>().into_py_result()?;
    let corners = footprint(&camera, width, height, mode).into_py_result()?;
    Ok(points_array(py, &corners))
}

/// Checks `K`, the model name and its coefficients and builds the lens.
fn lens(k: &Bound<'_, PyAny>, model: &str, coefficients: &Bound<'_, PyAny>) -> PyResult<Lens> {
    let intrinsics = Intrinsics::new(&convert::matrix3(k, "K")?).into_py_result()?;
    let model = model.parse::<LensModel>().into_py_result()?;
    let coefficients = convert::vector_f64(coefficients, "coefficients")?;
    let distortion = Distortion::new(model, &coefficients).into_py_result()?;
    Lens::new(intrinsics, distortion).into_py_result()
}

#[allow(non_snake_case)]
#[pyfunction(name = "lens_pixels", signature = (pixels, K, model, coefficients, undistort))]
fn lens_pixels_py<'py>(
    py: Python<'py>,
    pixels: &Bound<'py, PyAny>,
    K: &Bound<'py, PyAny>,
    model: &str,
    coefficients: &Bound<'py, PyAny>,
    undistort: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pixels = convert::points(pixels, "pixels")?;
    let lens = lens(K, model, coefficients)?;
    let mapped = py
        .detach(|| {
            if undistort {
                lens.undistort_pixels(&pixels)
            } else {
                lens.distort_pixels(&pixels)
            }
        })
        .into_py_result()?;
    Ok(points_array(py, &mapped))
}

#[pyfunction(name = "simple_overlap_area")]
fn simple_overlap_area_py(
    py: Python<'_>,
    poly_a: &Bound<'_, PyAny>,
    poly_b: &Bound<'_, PyAny>,
) -> PyResult<f64> {
    let a = convert::points(poly_a, "poly_a")?;
    let b = convert::points(poly_b, "poly_b")?;
    py.detach(|| simple_overlap_area(&a, &b)).into_py_result()
}

#[pyfunction(name = "overlap_area")]
fn overlap_area_py(poly_a: &Bound<'_, PyAny>, poly_b: &Bound<'_, PyAny>) -> PyResult<f64> {
    let a = convert::points(poly_a, "poly_a")?;
    let b = convert::points(poly_b, "poly_b")?;
    overlap_area(&a, &b).into_py_result()
}

#[pyfunction(name = "overlap_areas")]
fn overlap_areas_py<'py>(
    py: Python<'py>,
    poly: &Bound<'py, PyAny>,
    polys: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let poly = convert::points(poly, "poly")?;
    let (vertices, count, m) = convert::polygons(polys, "polys")?;
    let polys: Vec<&[Point2<f64>]> = (0..count).map(|k| &vertices[k * m..(k + 1) * m]).collect();
    let chunk = signals::chunk_len(m * poly.len(), 1 << 18);
    let areas = signals::in_chunks(py, count, chunk, |range| {
        let first = range.start;
        overlap_areas(&poly, &polys[range])
            .map_err(|error| in_batch(error, first))
            .into_py_result()
    })?;
    Ok(areas.into_pyarray(py))
}

/// `error` of a chunk of polygons that starts at `first`, naming the polygon's batch index.
fn in_batch(error: GeometryError, first: usize) -> GeometryError {
    match error {
        GeometryError::InvalidPolygon {
            polygon: PolygonName::Batch(k),
            problem,
        } => GeometryError::InvalidPolygon {
            polygon: PolygonName::Batch(first + k),
            problem,
        },
        other => other,
    }
}

/// A fixed bilinear resampling of gray images (a lens's rectification).
#[pyclass(frozen, name = "RemapTable", module = "gtslam._core")]
pub struct PyRemapTable {
    inner: RemapTable,
}

#[pymethods]
impl PyRemapTable {
    #[new]
    fn new(
        py: Python<'_>,
        map: &Bound<'_, PyAny>,
        source_width: i64,
        source_height: i64,
    ) -> PyResult<Self> {
        const EXPECTED: &str = "(H, W, 2) (the source column and row of every output pixel)";
        let map = convert::readonly_f32_3d(map, "map", EXPECTED)?;
        let view = map.as_array();
        let (height, width, two) = view.dim();
        if two != 2 {
            return Err(PyValueError::new_err(format!(
                "map must have shape {EXPECTED}, got {:?}",
                view.dim()
            )));
        }
        let (map_u, map_v): (Vec<f32>, Vec<f32>) = view
            .outer_iter()
            .flat_map(|row| row.outer_iter().map(|p| (p[0], p[1])).collect::<Vec<_>>())
            .unzip();
        let (source_width, source_height) = (
            image_size(source_width, "source_width")? as usize,
            image_size(source_height, "source_height")? as usize,
        );
        let inner = py
            .detach(|| RemapTable::new(&map_u, &map_v, width, height, source_width, source_height))
            .into_py_result()?;
        Ok(Self { inner })
    }

    /// `gray` (uint8, `(source_height, source_width)`) resampled to `(H, W)`.
    fn remap<'py>(
        &self,
        py: Python<'py>,
        gray: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let (width, height) = self.inner.source_size();
        let expected = format!("({height}, {width})");
        let array = convert::readonly_u8(gray, "gray", &expected)?;
        let view = convert::gray_view(&array, "gray")?;
        if view.dim() != (height, width) {
            return Err(PyValueError::new_err(format!(
                "gray must have the table's source shape {expected}, got {:?}",
                view.dim()
            )));
        }
        let (out_width, out_height) = self.inner.size();
        let contiguous: Vec<u8>;
        let source = if let Some(slice) = view.as_slice() {
            slice
        } else {
            contiguous = view.iter().copied().collect();
            &contiguous
        };
        let mut output = vec![0; out_width * out_height];
        py.detach(|| self.inner.remap(source, &mut output))
            .into_py_result()?;
        let output = Array2::from_shape_vec((out_height, out_width), output)
            .map_err(|e| PyValueError::new_err(format!("internal: {e}")))?;
        Ok(output.into_pyarray(py))
    }

    /// Whether this CPU runs the vector kernel (x86-64 with AVX2); without it `remap` is about
    /// 25 times slower.
    #[staticmethod]
    fn accelerated() -> bool {
        RemapTable::accelerated()
    }

    /// The share of output pixels resampled in windows rather than one at a time.
    #[getter]
    fn block_share(&self) -> f64 {
        self.inner.block_share()
    }
}

/// Adds this module's functions and classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ground_points_py, m)?)?;
    m.add_function(wrap_pyfunction!(footprint_py, m)?)?;
    m.add_function(wrap_pyfunction!(overlap_area_py, m)?)?;
    m.add_function(wrap_pyfunction!(overlap_areas_py, m)?)?;
    m.add_function(wrap_pyfunction!(simple_overlap_area_py, m)?)?;
    m.add_function(wrap_pyfunction!(lens_pixels_py, m)?)?;
    m.add_class::<PyRemapTable>()?;
    Ok(())
}
