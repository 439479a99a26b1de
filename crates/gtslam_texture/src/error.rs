//! The error type of the texture kernels.

use thiserror::Error;

/// A caller mistake detected by a texture kernel; each message names what was expected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TextureError {
    /// The image has no pixels.
    #[error("image is empty (height {height}, width {width}); expected at least one pixel")]
    EmptyImage {
        /// Image rows.
        height: usize,
        /// Image columns.
        width: usize,
    },
    /// The image or counts have a channel count outside `1..=4`.
    #[error("expected 1 to 4 channels, got {channels}")]
    ChannelCount {
        /// The offending channel count.
        channels: usize,
    },
    /// Two inputs disagree on the number of channels.
    #[error("channel count mismatch: expected {expected} channels, got {got}")]
    ChannelMismatch {
        /// Channels fixed by the accumulator or baseline.
        expected: usize,
        /// Channels of the new input.
        got: usize,
    },
    /// A histogram array does not have 256 bins per row.
    #[error("{name} must have shape (C, 256) with 1 <= C <= 4, got ({rows}, {cols})")]
    HistogramShape {
        /// Argument name.
        name: &'static str,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// Histogram counts whose channels do not count the same number of pixels.
    #[error(
        "counts rows must have equal sums (every channel counts the same pixels), got {sums:?}"
    )]
    UnequalCounts {
        /// Per-channel sums.
        sums: Vec<u64>,
    },
    /// One image's counts that count no pixel.
    #[error("counts hold no pixels; expected the counts of a non-empty image")]
    EmptyCounts,
    /// Accumulated counts would exceed `u64::MAX`.
    #[error("histogram counts overflow u64")]
    CountOverflow,
    /// The accumulator holds no pixels, so it has no distribution.
    #[error("the accumulator holds no pixels; add an image first")]
    EmptyAccumulator,
    /// Two distributions have different lengths.
    #[error("p and q must have equal lengths, got {p} and {q}")]
    LengthMismatch {
        /// Length of `p`.
        p: usize,
        /// Length of `q`.
        q: usize,
    },
    /// A distribution has no bins.
    #[error("p and q must have at least one bin, got length 0")]
    EmptyDistribution,
    /// A distribution entry is negative, NaN or infinite.
    #[error("{name}[{index}] = {value}; expected a finite, non-negative probability")]
    InvalidProbability {
        /// Argument name (`p` or `q`).
        name: &'static str,
        /// Index of the first offending entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A baseline entry is negative, NaN or infinite.
    #[error("baseline[{channel}, {bin}] = {value}; expected a finite, non-negative probability")]
    InvalidBaseline {
        /// Channel (row) of the first offending entry.
        channel: usize,
        /// Bin (column) of the first offending entry.
        bin: usize,
        /// The offending value.
        value: f64,
    },
    /// The epsilon is negative, NaN or infinite.
    #[error("eps must be finite and >= 0, got {0}")]
    InvalidEpsilon(f64),
    /// Two images that must be compared pixel by pixel differ in shape.
    #[error("images must have equal shapes, got {a:?} and {b:?}")]
    ShapeMismatch {
        /// Shape (H, W) of the first image.
        a: (usize, usize),
        /// Shape (H, W) of the second image.
        b: (usize, usize),
    },
    /// The joint-histogram bin count is neither a divisor of 256 nor 10.
    #[error("bins must be a divisor of 256 (1, 2, 4, ..., 256) or 10, got {0}")]
    InvalidBins(usize),
}
