//! Sparse TF-IDF bag-of-words vectors and DBoW2's L1 score.

use crate::error::PlaceError;

/// Largest deviation of a vector's weight sum from 1 that [`BowVector::new`] accepts.
const SUM_TOLERANCE: f64 = 1e-9;

/// A sparse, L1-normalised TF-IDF bag-of-words vector: word ids in increasing order, each with a
/// positive weight, the weights summing to 1 (or no words at all).
///
/// The weight of word `w` is `n_w · idf_w / Σ_u n_u · idf_u`, where `n_w` counts the
/// descriptors that fell into `w` (DBoW2's TF-IDF with L1 normalisation).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BowVector {
    words: Vec<u32>,
    weights: Vec<f64>,
}

impl BowVector {
    /// A vector from word ids and weights, checking every invariant.
    ///
    /// # Examples
    /// ```
    /// use gtslam_place::BowVector;
    ///
    /// let a = BowVector::new(vec![1, 4], vec![0.25, 0.75])?;
    /// let b = BowVector::new(vec![4, 7], vec![0.5, 0.5])?;
    /// assert!((a.score(&b) - 0.5).abs() < 1e-12);
    /// assert!(BowVector::new(vec![4, 1], vec![0.5, 0.5]).is_err());
    /// # Ok::<(), gtslam_place::PlaceError>(())
    /// ```
    pub fn new(words: Vec<u32>, weights: Vec<f64>) -> Result<Self, PlaceError> {
        let invalid = |message: String| Err(PlaceError::InvalidBowVector(message));
        if words.len() != weights.len() {
            return invalid(format!(
                "words and weights must have the same length, got {} and {}",
                words.len(),
                weights.len()
            ));
        }
        if let Some(i) = words.windows(2).position(|w| w[0] >= w[1]) {
            return invalid(format!(
                "word ids must be strictly increasing, got {} then {} at index {}",
                words[i],
                words[i + 1],
                i + 1
            ));
        }
        if let Some((i, w)) = weights
            .iter()
            .enumerate()
            .find(|(_, w)| !(w.is_finite() && **w > 0.0))
        {
            return invalid(format!(
                "weights must be finite and positive, got {w} at index {i}"
            ));
        }
        let sum: f64 = weights.iter().sum();
        if !weights.is_empty() && (sum - 1.0).abs() > SUM_TOLERANCE {
            return invalid(format!(
                "weights must sum to 1 (L1-normalised), got a sum of {sum}"
            ));
        }
        Ok(Self { words, weights })
    }

    /// The L1-normalised vector of `(word, weight)` contributions, one per descriptor; the
    /// contributions of a word are summed. Zero weights (stop words) must already be dropped.
    pub(crate) fn from_contributions(mut contributions: Vec<(u32, f64)>) -> Self {
        contributions.sort_unstable_by_key(|&(word, _)| word);
        let mut words: Vec<u32> = Vec::with_capacity(contributions.len());
        let mut weights: Vec<f64> = Vec::with_capacity(contributions.len());
        for (word, weight) in contributions {
            match (words.last(), weights.last_mut()) {
                (Some(&last), Some(total)) if last == word => *total += weight,
                _ => {
                    words.push(word);
                    weights.push(weight);
                }
            }
        }
        let sum: f64 = weights.iter().sum();
        if sum > 0.0 {
            for weight in &mut weights {
                *weight /= sum;
            }
        }
        Self { words, weights }
    }

    /// Word ids, strictly increasing.
    pub fn words(&self) -> &[u32] {
        &self.words
    }

    /// Weights, one per word, positive and summing to 1.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Number of distinct words.
    pub fn len(&self) -> usize {
        self.words.len()
    }

    /// Whether the vector has no words (no descriptors, or only stop words).
    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// `(word, weight)` pairs in increasing word order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, f64)> + '_ {
        self.words.iter().copied().zip(self.weights.iter().copied())
    }

    /// DBoW2's L1 score `1 − ½‖v − w‖₁` in `[0, 1]` (1 for identical vectors, 0 when no word is
    /// shared).
    ///
    /// For L1-normalised vectors `‖v − w‖₁ = 2 − Σ_common (|vᵢ| + |wᵢ| − |vᵢ − wᵢ|)` (Nistér
    /// and Stewénius 2006), and for positive weights each term is `2·min(vᵢ, wᵢ)`, so the score
    /// is `Σ_common min(vᵢ, wᵢ)`: only shared words cost anything. The weights are summed as
    /// integers in units of 2⁻³¹ ([`fixed_weight`]): the sum is exact in any order, so the
    /// database, which accumulates word by word, gives bit-identical scores. Each weight is off
    /// by less than 2⁻³¹, a score by less than `n · 2⁻³¹` for `n` shared words.
    pub fn score(&self, other: &Self) -> f64 {
        let (mut i, mut j, mut sum) = (0, 0, 0u64);
        while i < self.words.len() && j < other.words.len() {
            match self.words[i].cmp(&other.words[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    let (a, b) = (
                        fixed_weight(self.weights[i]),
                        fixed_weight(other.weights[j]),
                    );
                    sum += u64::from(a.min(b));
                    i += 1;
                    j += 1;
                }
            }
        }
        fixed_score(sum)
    }
}

/// One in the fixed-point units scores are summed in (2³¹: a weight in `(0, 1]` fits a `u32`).
const FIXED_ONE: f64 = 2_147_483_648.0;

/// A weight in `(0, 1]` in units of 2⁻³¹, rounded to nearest, at least 1 (a word that is there
/// always counts).
pub(crate) fn fixed_weight(weight: f64) -> u32 {
    // In range by the vectors' invariant; the float-to-int cast saturates anyway.
    ((weight * FIXED_ONE).round() as u32).max(1)
}

/// The weight a [`fixed_weight`] stands for.
pub(crate) fn weight_of_fixed(fixed: u32) -> f64 {
    f64::from(fixed) / FIXED_ONE
}

/// The score of a fixed-point sum, clamped to `[0, 1]` (rounding can put `Σ min` a few units
/// above one).
pub(crate) fn fixed_score(sum: u64) -> f64 {
    (sum as f64 / FIXED_ONE).clamp(0.0, 1.0)
}

#[cfg(test)]
// Exact equality is what these tests check: the scores are bit-identical by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The textbook form `1 − ½ Σ |vᵢ − wᵢ|` over all words.
    fn dense_score(a: &BowVector, b: &BowVector) -> f64 {
        let mut dense = std::collections::BTreeMap::new();
        for (w, x) in a.iter() {
            dense.entry(w).or_insert((0.0, 0.0)).0 = x;
        }
        for (w, y) in b.iter() {
            dense.entry(w).or_insert((0.0, 0.0)).1 = y;
        }
        1.0 - 0.5 * dense.values().map(|(x, y)| (x - y).abs()).sum::<f64>()
    }

    fn contributions() -> impl Strategy<Value = Vec<(u32, f64)>> {
        prop::collection::vec((0u32..40, 0.01f64..3.0), 0..60)
    }

    #[test]
    fn contributions_are_summed_and_normalised() {
        let v = BowVector::from_contributions(vec![(5, 1.0), (2, 2.0), (5, 1.0)]);
        assert_eq!(v.words(), &[2, 5]);
        assert_eq!(v.weights(), &[0.5, 0.5]);
        assert!(BowVector::from_contributions(Vec::new()).is_empty());
    }

    #[test]
    fn new_rejects_broken_invariants() {
        assert!(BowVector::new(vec![1], vec![0.5, 0.5]).is_err());
        assert!(BowVector::new(vec![1, 1], vec![0.5, 0.5]).is_err());
        assert!(BowVector::new(vec![1, 2], vec![1.0, 0.0]).is_err());
        assert!(BowVector::new(vec![1, 2], vec![f64::NAN, 0.5]).is_err());
        assert!(BowVector::new(vec![1, 2], vec![0.5, 0.6]).is_err());
        assert!(BowVector::new(Vec::new(), Vec::new()).is_ok());
    }

    #[test]
    fn disjoint_and_empty_vectors_score_zero() {
        let a = BowVector::from_contributions(vec![(1, 1.0)]);
        let b = BowVector::from_contributions(vec![(2, 1.0)]);
        assert_eq!(a.score(&b), 0.0);
        assert_eq!(a.score(&BowVector::default()), 0.0);
    }

    proptest! {
        #[test]
        fn score_matches_the_dense_l1_form(a in contributions(), b in contributions()) {
            let (a, b) = (BowVector::from_contributions(a), BowVector::from_contributions(b));
            let s = a.score(&b);
            prop_assert!((0.0..=1.0).contains(&s));
            prop_assert_eq!(s, b.score(&a));
            // Each weight is off by less than one unit of 2⁻³¹ (fixed_weight).
            let unit = 2f64.powi(-31);
            if !a.is_empty() && !b.is_empty() {
                prop_assert!((s - dense_score(&a, &b)).abs() <= a.len().min(b.len()) as f64 * unit);
            }
            if !a.is_empty() {
                prop_assert!((a.score(&a) - 1.0).abs() <= a.len() as f64 * unit);
                let rebuilt = BowVector::new(a.words().to_vec(), a.weights().to_vec());
                prop_assert_eq!(rebuilt, Ok(a));
            }
        }
    }
}
