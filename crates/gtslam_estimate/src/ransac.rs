//! Seeded, deterministic two-point RANSAC for a rigid 2-D transform.
//!
//! Two correspondences determine an SE(2) hypothesis: the rotation that turns `b_j − b_i` onto
//! `a_j − a_i`, and the translation that maps the pair's midpoints. The best hypothesis (most
//! inliers, then the smallest inlier residual sum) is refined by Kabsch over its inliers. The
//! number of samples adapts to the best inlier ratio so far, as in OpenCV, up to a cap.
//!
//! Every drawn hypothesis is remembered with its inlier count, so that afterwards the support
//! of the best hypothesis *distinct* from the winner (the runner-up) is known: on a floor that
//! repeats, a wrong winner usually has the true motion close behind it, and a true winner on a
//! clean floor has nothing. Distinct means moving the winner's inliers (points of frame b) by
//! more than [`DISTINCT_THRESHOLDS`] RANSAC thresholds, root mean square; its support counts
//! the matches it explains that the winner does not (its inliers among the winner's
//! outliers), so a hypothesis of the winner's own motion turned by sample noise, which still
//! explains the winner's matches around its sample, gets little. The runner-up is
//! the best among the hypotheses drawn, and the adaptive sample count only aims at the
//! winner; [`RansacConfig::runner_up_ratio`] makes it aim at a runner-up of that fraction of
//! the winner's support as well.

use nalgebra::UnitComplex;

use crate::kabsch::{Matches, Rigid};
use crate::RansacConfig;

/// A hypothesis is distinct from the RANSAC winner when it moves the winner's inliers by more
/// than this many RANSAC thresholds, root mean square (1.5 cm at the default 5 mm).
///
/// A point that is an inlier of both hypotheses is moved by less than two thresholds (each
/// residual is below one), so beyond three a distinct hypothesis can explain only a minority of
/// the winner's inliers: its support is other evidence. Hypotheses drawn from inlier pairs of
/// the winner's own motion, whose sample noise turns them a little, stay within it.
pub const DISTINCT_THRESHOLDS: f64 = 3.0;

/// What RANSAC found: the refined winner (centred) and the runner-up's support.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RansacFit {
    /// The best hypothesis refined by Kabsch over its inliers.
    pub pose: Rigid,
    /// The runner-up's inliers among the winner's outliers (0 when none was distinct).
    pub runner_up_inliers: usize,
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, fast, well-mixed generator, enough for
/// drawing sample indices reproducibly without a `rand` dependency (the criterion benches
/// draw their inputs from it too).
///
/// # Examples
///
/// ```
/// use gtslam_estimate::SplitMix64;
///
/// let mut rng = SplitMix64::new(7);
/// let x = rng.uniform();
/// assert!((0.0..1.0).contains(&x));
/// assert!(rng.below(10) < 10);
/// assert_eq!(SplitMix64::new(7).uniform(), x);
/// ```
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator whose sequence is fixed by `seed`.
    #[must_use]
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A double uniform in [0, 1), from the top 53 bits of one draw.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform index in `0..n` (`n >= 1`), by Lemire's multiply-shift.
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// The hypothesis of correspondences `i` and `j`; `None` when either pair of points coincides.
fn hypothesis(matches: &Matches, i: usize, j: usize) -> Option<Rigid> {
    let (ai, bi) = matches.pair(i);
    let (aj, bj) = matches.pair(j);
    let (da, db) = (aj - ai, bj - bi);
    if da.norm_squared() <= 0.0 || db.norm_squared() <= 0.0 {
        return None;
    }
    let rotation = UnitComplex::new(db.perp(&da).atan2(db.dot(&da)));
    Some(Matches::rigid(rotation, (ai + aj) * 0.5, (bi + bj) * 0.5))
}

/// Samples needed to draw one all-inlier pair with probability `confidence`, given `inliers`
/// of `n` points (pairs are drawn without replacement), capped at `cap`.
fn required_samples(inliers: usize, n: usize, confidence: f64, cap: usize) -> usize {
    let p_pair = (inliers as f64 / n as f64) * (inliers.saturating_sub(1) as f64 / (n - 1) as f64);
    let denominator = (-p_pair).ln_1p(); // ln(1 − p_pair) <= 0
    if denominator >= 0.0 {
        return cap;
    }
    let k = ((1.0 - confidence).ln() / denominator).ceil();
    if k < cap as f64 {
        (k as usize).max(1)
    } else {
        cap
    }
}

/// The refined best RANSAC hypothesis (centred) and the runner-up's support, or `None` when no
/// sample yielded a hypothesis (every drawn pair had coincident points). Needs at least two
/// matches.
pub(crate) fn ransac_rigid(matches: &Matches, config: &RansacConfig) -> Option<RansacFit> {
    let n = matches.len();
    debug_assert!(n >= 2);
    let threshold_sq = config.threshold * config.threshold;
    let mut rng = SplitMix64::new(config.seed);
    let mut best: Option<(Rigid, usize, f64)> = None;
    let mut hypotheses: Vec<(Rigid, usize)> = Vec::with_capacity(config.max_iterations.min(256));
    let mut needed = config.max_iterations;
    let mut drawn = 0;
    while drawn < needed {
        drawn += 1;
        let i = rng.below(n);
        let j = rng.below(n - 1);
        let j = if j >= i { j + 1 } else { j };
        let Some(pose) = hypothesis(matches, i, j) else {
            continue;
        };
        let (count, sum) = matches.score(&pose, threshold_sq);
        hypotheses.push((pose, count));
        let better = best.as_ref().is_none_or(|&(_, best_count, best_sum)| {
            count > best_count || (count == best_count && sum < best_sum)
        });
        if better {
            best = Some((pose, count, sum));
            // Sample for the winner, or for a runner-up with a fraction of its support.
            let support = if config.runner_up_ratio > 0.0 {
                ((config.runner_up_ratio * count as f64).ceil() as usize).max(2)
            } else {
                count
            };
            needed = required_samples(support, n, config.confidence, config.max_iterations);
        }
    }
    let (pose, count, _) = best?;
    let mut weights = vec![0.0; n];
    let moments = matches.inliers_and_moments_b(&pose, threshold_sq, &mut weights);
    let runner_up_inliers = runner_up(
        matches,
        &pose,
        (&weights, moments),
        &hypotheses,
        config.threshold,
    );
    // Kabsch over the inliers of the best hypothesis.
    let refined = if count < 2 {
        Some(pose)
    } else {
        matches.fit(&weights)
    };
    refined.map(|pose| RansacFit {
        pose,
        runner_up_inliers,
    })
}

/// The runner-up's support: among the `hypotheses` distinct from `winner` (see
/// [`DISTINCT_THRESHOLDS`]; judged on the winner's inliers, given as 0/1 weights with their
/// [`Matches::inliers_and_moments_b`] moments, or on all points when it has fewer than two),
/// the most inliers among the winner's outliers. Hypotheses with no inlier beyond their own
/// sample pair are no evidence and are skipped; 0 when no other is distinct.
fn runner_up(
    matches: &Matches,
    winner: &Rigid,
    (inlier_weights, moments): (&[f64], [f64; 4]),
    hypotheses: &[(Rigid, usize)],
    threshold: f64,
) -> usize {
    let moments = if moments[0] < 2.0 {
        matches.weighted_moments_b(&vec![1.0; matches.len()])
    } else {
        moments
    };
    let limit_sq = (DISTINCT_THRESHOLDS * threshold).powi(2);
    let mut distinct: Vec<&(Rigid, usize)> = hypotheses
        .iter()
        .filter(|(pose, count)| {
            *count > 2 && pose.mean_displacement_sq(winner, &moments) > limit_sq
        })
        .collect();
    // A hypothesis' support among the winner's outliers (its inliers less those it shares with
    // the winner) is at most its inlier count: visit them from the most inliers down and stop
    // when no later one can do better.
    distinct.sort_unstable_by_key(|&&(_, count)| std::cmp::Reverse(count));
    let threshold_sq = threshold * threshold;
    let mut best = 0;
    for &(pose, count) in distinct {
        if count <= best {
            break;
        }
        let shared = matches.weighted_inliers(&pose, threshold_sq, inlier_weights);
        best = best.max(count.saturating_sub(shared));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry2, Point2, Vector2};

    #[test]
    fn splitmix_reference_values() {
        // First outputs for seed 0 from the reference implementation (Vigna's splitmix64.c).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn below_stays_in_range_and_covers_it() {
        let mut rng = SplitMix64::new(7);
        let mut seen = [false; 5];
        for _ in 0..1000 {
            let k = rng.below(5);
            assert!(k < 5);
            seen[k] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn required_samples_follows_the_formula() {
        // 50 % inliers of many points: ln(0.001) / ln(0.75) = 24.01 -> 25.
        assert_eq!(required_samples(50_000, 100_000, 0.999, 1000), 25);
        assert_eq!(required_samples(10, 10, 0.999, 1000), 1);
        assert_eq!(required_samples(1, 10, 0.999, 1000), 1000);
        assert_eq!(required_samples(0, 10, 0.999, 77), 77);
    }

    #[test]
    fn hypothesis_of_two_exact_matches_is_exact() -> Result<(), String> {
        let truth = Isometry2::new(Vector2::new(-1.0, 3.0), 3.1);
        let b = [Point2::new(0.2, 0.1), Point2::new(-0.4, 0.9)];
        let a = [truth * b[0], truth * b[1]];
        let matches = Matches::new(&a, &b);
        let pose = matches.to_isometry(&hypothesis(&matches, 0, 1).ok_or("no hypothesis")?);
        assert!((pose.translation.vector - truth.translation.vector).norm() < 1e-12);
        assert!((pose.rotation.angle() - 3.1).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn coincident_pairs_give_no_hypothesis() {
        let a = [Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)];
        let b = [Point2::new(0.0, 0.0), Point2::new(1.0, 0.0)];
        assert!(hypothesis(&Matches::new(&a, &b), 0, 1).is_none());
        assert!(ransac_rigid(&Matches::new(&a, &b), &RansacConfig::default()).is_none());
    }

    #[test]
    fn mean_displacement_matches_the_points() {
        let b = [
            Point2::new(0.1, 0.3),
            Point2::new(-0.2, 0.05),
            Point2::new(0.25, -0.1),
            Point2::new(0.0, 0.2),
        ];
        let matches = Matches::new(&b, &b);
        let first = Isometry2::new(Vector2::new(0.02, -0.01), 0.3);
        let second = Isometry2::new(Vector2::new(-0.05, 0.04), -1.1);
        let weights = [1.0, 0.0, 1.0, 1.0];
        let moments = matches.weighted_moments_b(&weights);
        let closed = matches
            .to_centred(&first)
            .mean_displacement_sq(&matches.to_centred(&second), &moments);
        let direct: f64 = b
            .iter()
            .zip(weights)
            .map(|(p, w)| w * (first * p - second * p).norm_squared())
            .sum::<f64>()
            / 3.0;
        assert!((closed - direct).abs() < 1e-14, "{closed} vs {direct}");
    }
}
