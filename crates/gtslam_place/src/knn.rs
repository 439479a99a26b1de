//! Exact two-nearest-neighbour search by Hamming distance and Lowe's ratio test (docs/method.md §3).
//!
//! Brute force over every train descriptor, as OpenCV's `BFMatcher(NORM_HAMMING).knnMatch`
//! with `k = 2`, with its tie rule: a later train descriptor displaces a neighbour only when it
//! is strictly closer, so of equally close descriptors the lowest index comes first. Query rows
//! are split over rayon's threads when there are more than [`PARALLEL_PAIRS`] pairs to compare
//! (fewer run on the calling thread: waking threads that share their cores with the next
//! frame's ORB costs more than they save); the result does not depend on the thread count.

use rayon::prelude::*;

use crate::popcount::popcnt_kernel;
use crate::Descriptor;

/// Query rows per parallel work item.
const CHUNK: usize = 64;
/// Query × train pairs above which the rows are split over threads.
const PARALLEL_PAIRS: usize = 1 << 18;

/// The two nearest train descriptors of one query descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Neighbours {
    /// Index of the nearest train descriptor.
    pub best: u32,
    /// Its Hamming distance.
    pub best_distance: u32,
    /// Index of the second nearest (`u32::MAX` with fewer than two train descriptors).
    pub second: u32,
    /// Its Hamming distance (`u32::MAX` with fewer than two train descriptors).
    pub second_distance: u32,
}

impl Neighbours {
    pub(crate) const NONE: Self = Self {
        best: u32::MAX,
        best_distance: u32::MAX,
        second: u32::MAX,
        second_distance: u32::MAX,
    };

    /// The match of query row `query` to the nearest neighbour.
    pub(crate) fn matched(&self, query: usize) -> RatioMatch {
        RatioMatch {
            query: query as u32,
            train: self.best,
            distance: self.best_distance,
        }
    }
}

/// One match kept by the ratio test: query row, train row and their Hamming distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RatioMatch {
    /// Row in the query set.
    pub query: u32,
    /// Row of the nearest train descriptor.
    pub train: u32,
    /// Hamming distance between them.
    pub distance: u32,
}

#[allow(clippy::inline_always)] // compiled inside the popcnt kernel
#[inline(always)]
fn nearest_two(query: &Descriptor, train: &[Descriptor]) -> Neighbours {
    let mut out = Neighbours::NONE;
    for (j, candidate) in train.iter().enumerate() {
        let d = query.distance(candidate);
        if d < out.second_distance {
            if d < out.best_distance {
                out.second = out.best;
                out.second_distance = out.best_distance;
                out.best = j as u32;
                out.best_distance = d;
            } else {
                out.second = j as u32;
                out.second_distance = d;
            }
        }
    }
    out
}

/// The two nearest train descriptors of every query descriptor, in query order.
///
/// # Examples
/// ```
/// use gtslam_place::{two_nearest, Descriptor};
///
/// let d = |b: u8| Descriptor::from_bytes(&[b; 32]);
/// let found = two_nearest(&[d(0b0001)], &[d(0b0111), d(0b0011), d(0b0001)]);
/// assert_eq!((found[0].best, found[0].best_distance), (2, 0));
/// assert_eq!((found[0].second, found[0].second_distance), (1, 32));
/// ```
pub fn two_nearest(query: &[Descriptor], train: &[Descriptor]) -> Vec<Neighbours> {
    let mut out = vec![Neighbours::NONE; query.len()];
    if query.len().saturating_mul(train.len()) <= PARALLEL_PAIRS {
        nearest_rows(query, train, &mut out);
        return out;
    }
    out.par_chunks_mut(CHUNK)
        .zip(query.par_chunks(CHUNK))
        .for_each(|(found, rows)| nearest_rows(rows, train, found));
    out
}

popcnt_kernel! {
    /// [`nearest_two`] of each of `rows`, into `found`.
    fn nearest_rows(rows: &[Descriptor], train: &[Descriptor], found: &mut [Neighbours]) -> () {
        for (slot, row) in found.iter_mut().zip(rows) {
            *slot = nearest_two(row, train);
        }
    }
}

/// Lowe's ratio test over [`two_nearest`]: query row `i` is matched to its nearest train row
/// when `best_distance < ratio * second_distance`; in query order. With fewer than two train
/// descriptors the test is undefined and nothing is matched.
///
/// # Examples
/// ```
/// use gtslam_place::{ratio_matches, Descriptor};
///
/// let d = |b: u8| Descriptor::from_bytes(&[b; 32]);
/// // Row 1 is 64 bits from both train rows: ambiguous, so the ratio test drops it.
/// let kept = ratio_matches(&[d(0b0001), d(0b0111)], &[d(0b0001), d(0b1110)], 0.5);
/// assert_eq!(kept.len(), 1);
/// assert_eq!((kept[0].query, kept[0].train, kept[0].distance), (0, 0, 0));
/// ```
pub fn ratio_matches(query: &[Descriptor], train: &[Descriptor], ratio: f64) -> Vec<RatioMatch> {
    if train.len() < 2 {
        return Vec::new();
    }
    two_nearest(query, train)
        .into_iter()
        .enumerate()
        .filter(|(_, n)| f64::from(n.best_distance) < ratio * f64::from(n.second_distance))
        .map(|(i, n)| n.matched(i))
        .collect()
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::descriptor::descriptors;

    /// Sorting by (distance, index) is the specification of the tie rule.
    fn reference(query: &Descriptor, train: &[Descriptor]) -> Vec<(u32, u32)> {
        let mut all: Vec<(u32, u32)> = train
            .iter()
            .enumerate()
            .map(|(j, t)| (query.distance(t), j as u32))
            .collect();
        all.sort_unstable();
        all.truncate(2);
        all
    }

    proptest! {
        #[test]
        fn matches_sorted_reference(
            // Few distinct byte values make equal distances (ties) common.
            q in proptest::collection::vec(0u8..4, 32 * 70),
            t in proptest::collection::vec(0u8..4, 32..32 * 9),
        ) {
            let query = descriptors(&q);
            let train = descriptors(&t[..t.len() / 32 * 32]);
            for (row, found) in query.iter().zip(two_nearest(&query, &train)) {
                let expected = reference(row, &train);
                prop_assert_eq!((found.best_distance, found.best), expected[0]);
                if let Some(&(d, j)) = expected.get(1) {
                    prop_assert_eq!((found.second_distance, found.second), (d, j));
                } else {
                    prop_assert_eq!(found.second, u32::MAX);
                }
            }
        }
    }

    #[test]
    fn threads_give_the_serial_result() {
        // 600 x 600 pairs are above PARALLEL_PAIRS: split over threads.
        let bytes: Vec<u8> = (0..32 * 1200u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8 & 3)
            .collect();
        let all = descriptors(&bytes);
        let (query, train) = all.split_at(600);
        assert!(query.len() * train.len() > PARALLEL_PAIRS);
        let serial: Vec<Neighbours> = query.iter().map(|q| nearest_two(q, train)).collect();
        assert_eq!(two_nearest(query, train), serial);
    }

    #[test]
    fn empty_inputs() {
        let one = descriptors(&[7u8; 32]);
        assert!(two_nearest(&[], &one).is_empty());
        assert_eq!(two_nearest(&one, &[]), vec![Neighbours::NONE]);
        assert!(ratio_matches(&one, &one, 1.0).is_empty());
    }
}
