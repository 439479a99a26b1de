//! Texture kernels of gtslam: per-channel intensity histograms and their pooled accumulation,
//! the paper's Kullback-Leibler divergence score (Method 1, KLD) and its joint-intensity-histogram
//! symmetry score (Method 3, JIH).
//!
//! Images are `ndarray` views of `u8` with any strides: `(H, W, C)` with `1 <= C <= 4` for
//! histograms (a gray image is `(H, W, 1)`), `(H, W)` for the joint histogram. Counting is exact
//! and uses the rayon thread pool for large images; results do not depend on the thread count.

#![forbid(unsafe_code)]
#![warn(missing_docs)]
// ndarray views are cheap handles, passed by value like slices.
#![allow(clippy::needless_pass_by_value)]

mod error;
mod histogram;
mod jih;
mod kld;
mod parallel;

pub use error::TextureError;
pub use histogram::{histogram_counts, histograms, HistogramAccumulator, BINS};
pub use jih::{jih_score, joint_histogram};
pub use kld::{kl_divergence, kld_score, kld_score_counts, DEFAULT_EPS};
