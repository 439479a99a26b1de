//! The error type of this crate.

use thiserror::Error;

/// Why a transform could not be estimated.
///
/// [`EstimateError::Degenerate`] is a property of the data (too few or coincident points, or
/// weights that leave fewer than two effectively distinct points); every other variant is a
/// caller mistake in the arguments.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EstimateError {
    /// The two point sets have different lengths.
    #[error("points_a and points_b must have the same length, got {a} and {b} points")]
    LengthMismatch {
        /// Number of points in `points_a`.
        a: usize,
        /// Number of points in `points_b`.
        b: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{name} must be finite, found {value} at row {row}")]
    NonFinite {
        /// Which point set.
        name: &'static str,
        /// Index of the offending point.
        row: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A configuration value is out of range.
    #[error("{name} must be {expected}, got {value}")]
    InvalidParameter {
        /// Parameter name, as in the Python API.
        name: &'static str,
        /// The rejected value, formatted.
        value: String,
        /// The accepted range, in words.
        expected: &'static str,
    },
    /// A loss or init name that is not known.
    #[error("unknown {kind} {name:?}: expected one of {expected}")]
    UnknownName {
        /// `"loss"` or `"init"`.
        kind: &'static str,
        /// The rejected name.
        name: String,
        /// The accepted names.
        expected: &'static str,
    },
    /// The geometry does not determine an SE(2) transform.
    #[error("degenerate geometry: {0}")]
    Degenerate(String),
}
