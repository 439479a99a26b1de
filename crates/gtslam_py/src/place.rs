//! Bindings of `gtslam_place`: the frozen `Vocabulary` and `PlaceDatabase` classes.
//!
//! A vocabulary is immutable and shared (`Arc`) by the databases built on it; a database keeps
//! its mutable index behind an `RwLock`, so the classes are frozen and the module needs no GIL.
//! Training, adding and querying run with the GIL released.

use std::sync::{Arc, PoisonError, RwLock};

use gtslam_place::{
    guided_ratio_matches, ratio_matches, BowVector, Descriptor, PlaceDatabase, PlaceError, Point,
    QueryConfig, RatioMatch, TrainConfig, Vocabulary, DESCRIPTOR_BYTES,
};
use numpy::ndarray::{Array2, Ix2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::errors::{GtslamError, IntoPyResult};
use crate::{convert, signals};

create_exception!(
    _core,
    FormatError,
    GtslamError,
    "Bytes or a file are not a valid vocabulary or database: truncated, corrupt, of a newer \
     format version, or a DBoW2 configuration gtslam does not support."
);

impl<T> IntoPyResult<T> for Result<T, PlaceError> {
    fn into_py_result(self) -> PyResult<T> {
        self.map_err(|e| match e {
            PlaceError::Corrupt(_) | PlaceError::Unsupported(_) => {
                FormatError::new_err(e.to_string())
            }
            PlaceError::InvalidParameter { .. }
            | PlaceError::InvalidBowVector(_)
            | PlaceError::NoTrainingData(_) => PyValueError::new_err(e.to_string()),
        })
    }
}

/// Reads an `(N, 32)` uint8 array of ORB descriptors (N may be 0).
fn descriptors(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Descriptor>> {
    let array = convert::readonly_u8(obj, name, "(N, 32)")?;
    let view = array
        .as_array()
        .into_dimensionality::<Ix2>()
        .ok()
        .filter(|v| v.ncols() == DESCRIPTOR_BYTES)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "{name} must have shape (N, 32) (one 32-byte ORB descriptor per row), got {:?}",
                array.shape()
            ))
        })?;
    let pack = |row: &[u8]| {
        let mut bytes = [0u8; DESCRIPTOR_BYTES];
        bytes.copy_from_slice(row);
        Descriptor::from_bytes(&bytes)
    };
    Ok(match view.as_slice() {
        Some(flat) => flat.chunks_exact(DESCRIPTOR_BYTES).map(pack).collect(),
        None => view
            .rows()
            .into_iter()
            .map(|row| pack(&row.to_vec()))
            .collect(),
    })
}

/// Reads a sparse bag-of-words vector from its word ids and weights.
fn bow_vector(
    words: &Bound<'_, PyAny>,
    weights: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<BowVector> {
    let words = words.extract::<PyReadonlyArray1<'_, u32>>().map_err(|_| {
        PyTypeError::new_err(format!("{name}.words must be a 1-D numpy uint32 array"))
    })?;
    let weights = weights
        .extract::<PyReadonlyArray1<'_, f64>>()
        .map_err(|_| {
            PyTypeError::new_err(format!("{name}.weights must be a 1-D numpy float64 array"))
        })?;
    BowVector::new(words.as_array().to_vec(), weights.as_array().to_vec())
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// A Python int that must be non-negative, as `usize`.
fn count(value: i64, name: &str) -> PyResult<usize> {
    usize::try_from(value)
        .map_err(|_| PyValueError::new_err(format!("{name} must be >= 0, got {value}")))
}

fn query_config(top_k: Option<i64>, min_score: f64, exclude_last: i64) -> PyResult<QueryConfig> {
    Ok(QueryConfig {
        top_k: top_k.map(|k| count(k, "top_k")).transpose()?,
        min_score,
        exclude_last: count(exclude_last, "exclude_last")?,
    })
}

/// A bag-of-words vector as `(word ids, weights)` arrays.
type BowArrays<'py> = (Bound<'py, PyArray1<u32>>, Bound<'py, PyArray1<f64>>);

/// The `(words, weights)` arrays of a vector.
fn bow_arrays<'py>(py: Python<'py>, vector: &BowVector) -> BowArrays<'py> {
    (
        vector.words().to_vec().into_pyarray(py),
        vector.weights().to_vec().into_pyarray(py),
    )
}

/// The arrays of `Vocabulary.tree()`: node ids, parent ids, weights, descriptors, word ids and
/// word node ids.
type TreeArrays<'py> = (
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<u8>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<u32>>,
);

/// A binary bag-of-words vocabulary (DBoW2 layout, TF-IDF weighting, L1 scoring).
#[pyclass(frozen, eq, name = "Vocabulary", module = "gtslam._core")]
#[derive(PartialEq)]
pub struct PyVocabulary {
    inner: Arc<Vocabulary>,
}

#[pymethods]
impl PyVocabulary {
    /// Trains a vocabulary by hierarchical k-majority clustering of the descriptors of
    /// training images (one (N_i, 32) uint8 array per image).
    #[staticmethod]
    #[pyo3(signature = (descriptor_arrays, k = 9, levels = 5, seed = 0))]
    fn train(
        py: Python<'_>,
        descriptor_arrays: &Bound<'_, PyAny>,
        k: i64,
        levels: i64,
        seed: i64,
    ) -> PyResult<Self> {
        let config = TrainConfig {
            k: count(k, "k")?,
            levels: count(levels, "levels")?,
            seed: u64::try_from(seed)
                .map_err(|_| PyValueError::new_err(format!("seed must be >= 0, got {seed}")))?,
        };
        let items = descriptor_arrays.try_iter().map_err(|_| {
            PyTypeError::new_err(
                "descriptor_arrays must be a sequence of (N, 32) uint8 arrays, one per image",
            )
        })?;
        let images = items
            .enumerate()
            .map(|(i, item)| descriptors(&item?, &format!("descriptor_arrays[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        let vocabulary = py
            .detach(|| Vocabulary::train(&images, &config))
            .into_py_result()?;
        Ok(Self {
            inner: Arc::new(vocabulary),
        })
    }

    /// Reads gtslam's binary vocabulary format.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        let vocabulary = py
            .detach(|| Vocabulary::from_bytes(data))
            .into_py_result()?;
        Ok(Self {
            inner: Arc::new(vocabulary),
        })
    }

    /// Parses a DBoW2 vocabulary from its OpenCV YAML text.
    #[staticmethod]
    fn from_dbow2_yaml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let vocabulary = py
            .detach(|| Vocabulary::from_dbow2_yaml(text))
            .into_py_result()?;
        Ok(Self {
            inner: Arc::new(vocabulary),
        })
    }

    /// gtslam's binary vocabulary format.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes = py.detach(|| self.inner.to_bytes());
        PyBytes::new(py, &bytes)
    }

    #[getter]
    fn k(&self) -> usize {
        self.inner.k()
    }

    #[getter]
    fn levels(&self) -> usize {
        self.inner.levels()
    }

    #[getter]
    fn words(&self) -> usize {
        self.inner.words()
    }

    /// The TF-IDF vector of a descriptor set as (word ids uint32, weights float64).
    fn transform<'py>(
        &self,
        py: Python<'py>,
        descriptors: &Bound<'py, PyAny>,
    ) -> PyResult<BowArrays<'py>> {
        let descriptors = self::descriptors(descriptors, "descriptors")?;
        let vector = py.detach(|| self.inner.transform(&descriptors));
        Ok(bow_arrays(py, &vector))
    }

    /// The L1 score of two vectors given as (words, weights) arrays.
    #[staticmethod]
    fn score(
        words_a: &Bound<'_, PyAny>,
        weights_a: &Bound<'_, PyAny>,
        words_b: &Bound<'_, PyAny>,
        weights_b: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let a = bow_vector(words_a, weights_a, "a")?;
        let b = bow_vector(words_b, weights_b, "b")?;
        Ok(a.score(&b))
    }

    /// The tree in DBoW2's layout, nodes breadth first.
    fn tree<'py>(&self, py: Python<'py>) -> TreeArrays<'py> {
        let (nodes, words) = self.inner.tree();
        let descriptors = Array2::from_shape_fn((nodes.len(), DESCRIPTOR_BYTES), |(i, j)| {
            nodes[i].descriptor.to_bytes()[j]
        });
        (
            nodes
                .iter()
                .map(|n| n.id)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            nodes
                .iter()
                .map(|n| n.parent)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            nodes
                .iter()
                .map(|n| n.weight)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            descriptors.into_pyarray(py),
            words
                .iter()
                .map(|w| w.word)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            words
                .iter()
                .map(|w| w.node)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Vocabulary(k={}, levels={}, words={})",
            self.inner.k(),
            self.inner.levels(),
            self.inner.words()
        )
    }
}

/// An inverted-index database of bag-of-words vectors over one vocabulary.
#[pyclass(frozen, name = "PlaceDatabase", module = "gtslam._core")]
pub struct PyPlaceDatabase {
    vocabulary: Arc<Vocabulary>,
    inner: RwLock<PlaceDatabase>,
}

impl PyPlaceDatabase {
    fn from_database(database: PlaceDatabase) -> Self {
        Self {
            vocabulary: Arc::clone(database.vocabulary()),
            inner: RwLock::new(database),
        }
    }

    fn add_vector(&self, vector: &BowVector) -> PyResult<u32> {
        self.inner
            .write()
            .unwrap_or_else(PoisonError::into_inner)
            .add_bow(vector)
            .into_py_result()
    }

    fn query_vector(&self, vector: &BowVector, config: &QueryConfig) -> PyResult<Vec<(u32, f64)>> {
        let hits = self
            .inner
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .query_bow(vector, config)
            .into_py_result()?;
        Ok(hits.into_iter().map(|m| (m.id, m.score)).collect())
    }
}

#[pymethods]
impl PyPlaceDatabase {
    #[new]
    fn new(vocabulary: &PyVocabulary) -> Self {
        Self::from_database(PlaceDatabase::new(Arc::clone(&vocabulary.inner)))
    }

    /// Adds a frame's (N, 32) uint8 descriptors; returns the entry id (0, 1, 2, ...).
    fn add(&self, py: Python<'_>, descriptors: &Bound<'_, PyAny>) -> PyResult<u32> {
        let descriptors = self::descriptors(descriptors, "descriptors")?;
        py.detach(|| self.add_vector(&self.vocabulary.transform(&descriptors)))
    }

    /// Adds a vector given as (words, weights) arrays; returns the entry id.
    fn add_bow(
        &self,
        py: Python<'_>,
        words: &Bound<'_, PyAny>,
        weights: &Bound<'_, PyAny>,
    ) -> PyResult<u32> {
        let vector = bow_vector(words, weights, "vector")?;
        py.detach(|| self.add_vector(&vector))
    }

    /// The best entries for a frame's descriptors as (id, score) pairs, best first.
    #[pyo3(
        signature = (descriptors, top_k = Some(10), min_score = 0.0, exclude_last = 0),
        text_signature = "($self, descriptors, top_k=10, min_score=0.0, exclude_last=0)"
    )]
    fn query(
        &self,
        py: Python<'_>,
        descriptors: &Bound<'_, PyAny>,
        top_k: Option<i64>,
        min_score: f64,
        exclude_last: i64,
    ) -> PyResult<Vec<(u32, f64)>> {
        let config = query_config(top_k, min_score, exclude_last)?;
        let descriptors = self::descriptors(descriptors, "descriptors")?;
        py.detach(|| self.query_vector(&self.vocabulary.transform(&descriptors), &config))
    }

    /// The best entries for a vector given as (words, weights) arrays.
    #[pyo3(
        signature = (words, weights, top_k = Some(10), min_score = 0.0, exclude_last = 0),
        text_signature = "($self, words, weights, top_k=10, min_score=0.0, exclude_last=0)"
    )]
    fn query_bow(
        &self,
        py: Python<'_>,
        words: &Bound<'_, PyAny>,
        weights: &Bound<'_, PyAny>,
        top_k: Option<i64>,
        min_score: f64,
        exclude_last: i64,
    ) -> PyResult<Vec<(u32, f64)>> {
        let config = query_config(top_k, min_score, exclude_last)?;
        let vector = bow_vector(words, weights, "vector")?;
        py.detach(|| self.query_vector(&vector, &config))
    }

    /// gtslam's binary database format, vocabulary included.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes = py.detach(|| {
            self.inner
                .read()
                .unwrap_or_else(PoisonError::into_inner)
                .to_bytes()
        });
        PyBytes::new(py, &bytes)
    }

    /// Reads gtslam's binary database format.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        let database = py
            .detach(|| PlaceDatabase::from_bytes(data))
            .into_py_result()?;
        Ok(Self::from_database(database))
    }

    /// The vocabulary the entries are transformed with.
    #[getter]
    fn vocabulary(&self) -> PyVocabulary {
        PyVocabulary {
            inner: Arc::clone(&self.vocabulary),
        }
    }

    fn __len__(&self) -> usize {
        self.inner
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .len()
    }
}

/// Refuses a Lowe ratio outside [0, 1].
fn check_ratio(ratio: f64) -> PyResult<()> {
    if (0.0..=1.0).contains(&ratio) {
        return Ok(());
    }
    Err(PyValueError::new_err(format!(
        "ratio must be in [0, 1], got {ratio}"
    )))
}

/// The arrays of `match_ratio`: query rows, train rows and Hamming distances.
type MatchArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
);

/// Exact Hamming 2-NN of each query descriptor among the train descriptors, kept when
/// `best < ratio * second` (Lowe); query order. Releases the GIL, and checks for Ctrl-C
/// between chunks of query rows.
#[pyfunction]
fn match_ratio<'py>(
    py: Python<'py>,
    query: &Bound<'py, PyAny>,
    train: &Bound<'py, PyAny>,
    ratio: f64,
) -> PyResult<MatchArrays<'py>> {
    check_ratio(ratio)?;
    let query = descriptors(query, "query")?;
    let train = descriptors(train, "train")?;
    if u32::try_from(query.len()).is_err() {
        return Err(PyValueError::new_err(format!(
            "query may hold at most {} descriptors, got {}",
            u32::MAX,
            query.len()
        )));
    }
    let chunk = signals::chunk_len(train.len(), 1 << 22);
    let kept = signals::in_chunks(py, query.len(), chunk, |range| {
        let first = u32::try_from(range.start).unwrap_or(u32::MAX); // checked above
        Ok(ratio_matches(&query[range], &train, ratio)
            .into_iter()
            .map(|m| RatioMatch {
                query: m.query + first,
                ..m
            })
            .collect())
    })?;
    Ok(match_arrays(py, &kept))
}

/// The columns of kept matches as `match_ratio` returns them.
fn match_arrays<'py>(py: Python<'py>, kept: &[RatioMatch]) -> MatchArrays<'py> {
    let column = |f: fn(&RatioMatch) -> i64| kept.iter().map(f).collect::<Vec<_>>();
    (
        column(|m| i64::from(m.query)).into_pyarray(py),
        column(|m| i64::from(m.train)).into_pyarray(py),
        kept.iter()
            .map(|m| f64::from(m.distance))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )
}

/// Guided ratio matches (`gtslam_place::guided_ratio_matches`): each query descriptor among
/// the train descriptors whose floor point (`train_points`, already predicted into the query
/// frame) lies within `radius` [m] of its own; kept when at most `max_distance` bits away and,
/// with two or more candidates, `best < ratio * second`. Query order; releases the GIL.
#[pyfunction]
#[allow(clippy::too_many_arguments)] // the kernel's arguments, one each
fn match_guided<'py>(
    py: Python<'py>,
    query: &Bound<'py, PyAny>,
    query_points: &Bound<'py, PyAny>,
    train: &Bound<'py, PyAny>,
    train_points: &Bound<'py, PyAny>,
    radius: f64,
    ratio: f64,
    max_distance: u32,
) -> PyResult<MatchArrays<'py>> {
    check_ratio(ratio)?;
    if !(radius.is_finite() && radius > 0.0) {
        return Err(PyValueError::new_err(format!(
            "radius must be positive and finite, got {radius}"
        )));
    }
    let query = descriptors(query, "query")?;
    let train = descriptors(train, "train")?;
    let as_points = |obj: &Bound<'py, PyAny>, name: &str, rows: usize| -> PyResult<Vec<Point>> {
        let points = convert::points(obj, name)?;
        if points.len() != rows {
            return Err(PyValueError::new_err(format!(
                "{name} must hold one point per descriptor: {} points, {rows} descriptors",
                points.len()
            )));
        }
        Ok(points.iter().map(|p| [p.x, p.y]).collect())
    };
    let query_points = as_points(query_points, "query_points", query.len())?;
    let train_points = as_points(train_points, "train_points", train.len())?;
    if u32::try_from(query.len().max(train.len())).is_err() {
        return Err(PyValueError::new_err(format!(
            "at most {} descriptors per set",
            u32::MAX
        )));
    }
    let kept = py.detach(|| {
        guided_ratio_matches(
            &query,
            &query_points,
            &train,
            &train_points,
            radius,
            ratio,
            max_distance,
        )
    });
    Ok(match_arrays(py, &kept))
}

/// Adds this module's functions and classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(match_ratio, m)?)?;
    m.add_function(wrap_pyfunction!(match_guided, m)?)?;
    m.add("FormatError", m.py().get_type::<FormatError>())?;
    m.add_class::<PyVocabulary>()?;
    m.add_class::<PyPlaceDatabase>()?;
    Ok(())
}
