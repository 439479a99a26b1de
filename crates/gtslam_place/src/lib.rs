//! Binary bag-of-words place recognition, as DBoW2 does it for ORB descriptors (docs/method.md §5).
//!
//! - [`Vocabulary`]: a tree of binary words trained by hierarchical k-majority clustering
//!   ([`Vocabulary::train`]), imported from DBoW2 ([`Vocabulary::from_dbow2_yaml`]) or read from
//!   gtslam's versioned binary format ([`Vocabulary::from_bytes`]). [`Vocabulary::transform`]
//!   turns a frame's descriptors into an L1-normalised TF-IDF [`BowVector`];
//!   [`BowVector::score`] is DBoW2's L1 score `1 − ½‖v − w‖₁` in `[0, 1]`.
//! - [`PlaceDatabase`]: an inverted index over added frames whose queries cost time in
//!   proportion to the postings of the query's words, returning the top-k [`PlaceMatch`]es.
//! - [`two_nearest`] / [`ratio_matches`]: exact Hamming kNN with Lowe's ratio test, the
//!   feature matcher of odometry and loop verification.
//!
//! Everything is deterministic: training is seeded and independent of the thread count, and
//! query results are ordered by score, then id.
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use gtslam_place::{Descriptor, PlaceDatabase, QueryConfig, TrainConfig, Vocabulary};
//!
//! // Three "images" of 50 descriptors each; image 2 revisits image 0.
//! let image = |seed: u8| -> Vec<Descriptor> {
//!     (0..50u8)
//!         .map(|i| {
//!             let mut bytes = [0u8; 32];
//!             bytes[usize::from(i % 32)] = seed ^ i;
//!             bytes[usize::from(seed % 32)] |= i;
//!             Descriptor::from_bytes(&bytes)
//!         })
//!         .collect()
//! };
//! let images = vec![image(1), image(77), image(1)];
//! let vocabulary = Vocabulary::train(&images, &TrainConfig { k: 4, levels: 3, seed: 0 })?;
//! let mut db = PlaceDatabase::new(Arc::new(vocabulary));
//! db.add(&images[0])?;
//! db.add(&images[1])?;
//! let hits = db.query(&images[2], &QueryConfig::default())?;
//! assert_eq!(hits[0].id, 0);
//! assert!((hits[0].score - 1.0).abs() < 1e-6);
//! # Ok::<(), gtslam_place::PlaceError>(())
//! ```
#![deny(unsafe_code)]
#![warn(missing_docs)]

mod bow;
mod codec;
mod database;
mod dbow2;
mod descriptor;
mod error;
mod guided;
mod knn;
mod popcount;
mod train;
mod vocabulary;

pub use bow::BowVector;
pub use database::{PlaceDatabase, PlaceMatch, QueryConfig, DATABASE_MAGIC};
pub use dbow2::Dbow2Vocabulary;
pub use descriptor::{Descriptor, DESCRIPTOR_BYTES};
pub use error::PlaceError;
pub use guided::{guided_ratio_matches, Point};
pub use knn::{ratio_matches, two_nearest, Neighbours, RatioMatch};
pub use train::TrainConfig;
pub use vocabulary::{TreeNode, TreeWord, Vocabulary, MAX_K, MAX_LEVELS, VOCABULARY_MAGIC};
