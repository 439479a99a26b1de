//! Shared input generators for the criterion benchmarks: the estimate crate's seeded
//! [`SplitMix64`], so every benchmark run sees identical inputs.

pub use gtslam_estimate::SplitMix64;
