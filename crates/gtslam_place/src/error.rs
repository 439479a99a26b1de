//! The error type of this crate.

use thiserror::Error;

/// Why a place-recognition operation failed.
///
/// [`PlaceError::InvalidParameter`], [`PlaceError::InvalidBowVector`] and
/// [`PlaceError::NoTrainingData`] are caller mistakes in the arguments; [`PlaceError::Corrupt`]
/// and [`PlaceError::Unsupported`] describe bytes or files that cannot be read.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlaceError {
    /// A parameter is out of range.
    #[error("{name} must be {expected}, got {value}")]
    InvalidParameter {
        /// Parameter name, as in the Python API.
        name: &'static str,
        /// The rejected value, formatted.
        value: String,
        /// The accepted range, in words.
        expected: &'static str,
    },
    /// Training was given too little data.
    #[error("cannot train a vocabulary: {0}")]
    NoTrainingData(String),
    /// A sparse bag-of-words vector breaks an invariant.
    #[error("invalid bag-of-words vector: {0}")]
    InvalidBowVector(String),
    /// Bytes or a file are truncated, corrupt or inconsistent.
    #[error("corrupt data: {0}")]
    Corrupt(String),
    /// A well-formed input that this crate does not support (a DBoW2 scoring or weighting type
    /// other than L1 / TF-IDF, a newer format version).
    #[error("unsupported: {0}")]
    Unsupported(String),
}

/// Shorthand for a [`PlaceError::Corrupt`] with a formatted message.
macro_rules! corrupt {
    ($($arg:tt)*) => {
        $crate::error::PlaceError::Corrupt(format!($($arg)*))
    };
}
pub(crate) use corrupt;
