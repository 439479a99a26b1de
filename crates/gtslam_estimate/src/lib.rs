//! Robust SE(2) transform estimation from 2-D point correspondences.
//!
//! [`estimate_rigid_transform`] fits the pose `T` of frame b in frame a (`p_a ≈ T p_b`) to
//! matched floor points, as the authors' `TransformEstimator` does with GTSAM (docs/method.md §4):
//! the robust cost `Σ ρ(‖T⁻¹ p_aᵢ − p_bᵢ‖ / σ)` with a Huber, Cauchy or Geman–McClure kernel,
//! minimised by IRLS with closed-form weighted Kabsch steps from a RANSAC, Kabsch or identity
//! start, and the covariance GTSAM's `Marginals` would give at the solution.
//!
//! # Examples
//! ```
//! use gtslam_estimate::{estimate_rigid_transform, EstimateConfig};
//! use nalgebra::{Isometry2, Point2, Vector2};
//!
//! let truth = Isometry2::new(Vector2::new(0.2, -0.1), 0.5);
//! let points_b: Vec<_> = (0..30)
//!     .map(|i| Point2::new(f64::from(i % 6) * 0.05, f64::from(i / 6) * 0.04))
//!     .collect();
//! let points_a: Vec<_> = points_b.iter().map(|p| truth * p).collect();
//! let estimate = estimate_rigid_transform(&points_a, &points_b, &EstimateConfig::default())?;
//! let [x, y, theta] = estimate.pose_vector();
//! assert!((x - 0.2).abs() < 1e-9 && (y + 0.1).abs() < 1e-9 && (theta - 0.5).abs() < 1e-9);
//! # Ok::<(), gtslam_estimate::EstimateError>(())
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod config;
mod covariance;
mod error;
mod irls;
mod kabsch;
mod lanes;
mod loss;
mod ransac;

use nalgebra::{Isometry2, Matrix3, Point2};

pub use config::{EstimateConfig, Init, RansacConfig};
pub use error::EstimateError;
pub use loss::Loss;
pub use ransac::{SplitMix64, DISTINCT_THRESHOLDS};

use irls::refine_irls;
use kabsch::Matches;

/// A robust SE(2) estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustEstimate {
    /// Pose of frame b in frame a: `p_a ≈ pose · p_b`.
    pub pose: Isometry2<f64>,
    /// 3×3 covariance in GTSAM Pose2 tangent order (x, y, θ), body frame of `pose`.
    pub cov: Matrix3<f64>,
    /// Final IRLS weight of each correspondence, in `[0, 1]`.
    pub weights: Vec<f64>,
    /// Correspondences with `‖p_a − pose · p_b‖ <` the RANSAC threshold at the solution.
    pub inliers: usize,
    /// Support of the best RANSAC hypothesis distinct from the winner (the start of IRLS):
    /// among the drawn hypotheses that move the winner's inliers by more than
    /// [`DISTINCT_THRESHOLDS`] thresholds (RMS), the most inliers, at the RANSAC threshold,
    /// among the winner's RANSAC outliers. 0 when none was distinct, or the start is not
    /// [`Init::Ransac`].
    pub runner_up_inliers: usize,
    /// IRLS steps taken.
    pub iterations: usize,
    /// Whether the last IRLS step was shorter than the tolerance.
    pub converged: bool,
}

impl RobustEstimate {
    /// `[x, y, θ]` of [`RobustEstimate::pose`], metres and radians, θ in (−π, π].
    pub fn pose_vector(&self) -> [f64; 3] {
        let t = self.pose.translation.vector;
        [t.x, t.y, wrap_angle(self.pose.rotation.angle())]
    }
}

/// `angle` wrapped to (−π, π].
fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = angle.rem_euclid(TAU);
    if wrapped > PI {
        wrapped - TAU
    } else {
        wrapped
    }
}

/// The first non-finite coordinate of either point set, as an error.
fn find_non_finite(points_a: &[Point2<f64>], points_b: &[Point2<f64>]) -> EstimateError {
    for (name, points) in [("points_a", points_a), ("points_b", points_b)] {
        for (row, p) in points.iter().enumerate() {
            if let Some(&value) = p.coords.iter().find(|v| !v.is_finite()) {
                return EstimateError::NonFinite { name, row, value };
            }
        }
    }
    EstimateError::Degenerate("coordinates too large for float64 arithmetic".to_owned())
}

/// Checks lengths, finiteness and that the geometry can determine a rigid transform, and
/// returns the centred correspondences.
fn check_points(
    points_a: &[Point2<f64>],
    points_b: &[Point2<f64>],
) -> Result<Matches, EstimateError> {
    if points_a.len() != points_b.len() {
        return Err(EstimateError::LengthMismatch {
            a: points_a.len(),
            b: points_b.len(),
        });
    }
    let too_few = || {
        EstimateError::Degenerate(format!(
            "{} correspondences cannot determine an SE(2) transform; at least 2 are needed",
            points_a.len()
        ))
    };
    if points_a.is_empty() {
        return Err(too_few());
    }
    let matches = Matches::new(points_a, points_b);
    // The centroids are finite exactly when every coordinate is (barring overflow).
    if !matches.is_finite() {
        return Err(find_non_finite(points_a, points_b));
    }
    if points_a.len() < 2 {
        return Err(too_few());
    }
    for (name, points) in [("points_a", points_a), ("points_b", points_b)] {
        if points.iter().all(|p| *p == points[0]) {
            return Err(EstimateError::Degenerate(format!(
                "all points of {name} coincide, so the rotation is undetermined"
            )));
        }
    }
    Ok(matches)
}

/// Estimates the pose of frame b in frame a from correspondences `points_a[i] ↔ points_b[i]`.
///
/// Validates `config`, starts from `config.init`, runs IRLS over all points with
/// `config.loss` on the residuals whitened by `config.sigma`, and returns the pose, the
/// covariance `σ² (Σ wᵢ JᵢᵀJᵢ)⁻¹` with the final weights, the weights and the inlier count.
///
/// Collinear (not coincident) points are well posed: two distinct correspondences fix a 2-D
/// rigid transform, and the information determinant is `W² Σ w ‖q − q̄‖² > 0`.
///
/// # Errors
/// [`EstimateError::LengthMismatch`], [`EstimateError::NonFinite`],
/// [`EstimateError::InvalidParameter`] for caller mistakes; [`EstimateError::Degenerate`] for
/// fewer than two points, a point set whose points all coincide, or final weights that leave
/// fewer than two effectively distinct points (a singular information matrix).
pub fn estimate_rigid_transform(
    points_a: &[Point2<f64>],
    points_b: &[Point2<f64>],
    config: &EstimateConfig,
) -> Result<RobustEstimate, EstimateError> {
    config.validate()?;
    let matches = check_points(points_a, points_b)?;
    let fit_all = || {
        matches
            .fit_all()
            .ok_or_else(|| EstimateError::Degenerate("no correspondences to fit".to_owned()))
    };
    let (start, runner_up_inliers) = match config.init {
        Init::Ransac => match ransac::ransac_rigid(&matches, &config.ransac) {
            Some(fit) => (fit.pose, fit.runner_up_inliers),
            None => (fit_all()?, 0),
        },
        Init::Kabsch => (fit_all()?, 0),
        Init::Identity => (matches.to_centred(&Isometry2::identity()), 0),
    };
    let outcome = refine_irls(
        &matches,
        start,
        config.loss,
        config.sigma,
        config.max_iterations,
        config.tolerance,
    )?;
    let threshold_sq = config.ransac.threshold * config.ransac.threshold;
    let inliers = outcome
        .residuals_sq
        .iter()
        .filter(|&&r2| r2 < threshold_sq)
        .count();
    let cov = covariance::pose_covariance(&matches, &outcome.pose, &outcome.weights, config.sigma)?;
    let pose = matches.to_isometry(&outcome.pose);
    if !(pose.translation.vector.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite()))
    {
        return Err(EstimateError::Degenerate(
            "the estimate is not finite (coordinates too large for float64 arithmetic)".to_owned(),
        ));
    }
    Ok(RobustEstimate {
        pose,
        cov,
        weights: outcome.weights,
        inliers,
        runner_up_inliers,
        iterations: outcome.iterations,
        converged: outcome.converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    /// A footprint-sized cloud (0.6 m × 0.35 m) of `n` points, deterministic in `seed`.
    fn cloud(n: usize, seed: u64) -> Vec<Point2<f64>> {
        let mut rng = ransac::SplitMix64::new(seed);
        let mut unit = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (0..n)
            .map(|_| Point2::new(0.6 * unit() - 0.3, 0.35 * unit() - 0.175))
            .collect()
    }

    fn tight(loss: Loss) -> EstimateConfig {
        EstimateConfig {
            loss,
            sigma: 0.005,
            ..EstimateConfig::default()
        }
    }

    fn pose_error(estimate: &RobustEstimate, truth: &Isometry2<f64>) -> (f64, f64) {
        let dt = (estimate.pose.translation.vector - truth.translation.vector).norm();
        let dtheta = estimate.pose.rotation.angle_to(&truth.rotation).abs();
        (dt, dtheta)
    }

    #[test]
    fn exact_recovery_from_every_start_near_pi() -> Result<(), EstimateError> {
        let b = cloud(40, 1);
        for theta in [
            std::f64::consts::PI - 1e-9,
            -std::f64::consts::PI + 1e-9,
            3.0,
            -2.5,
        ] {
            let truth = Isometry2::new(Vector2::new(0.3, -0.2), theta);
            let a: Vec<_> = b.iter().map(|p| truth * p).collect();
            for init in [Init::Ransac, Init::Kabsch] {
                let estimate = estimate_rigid_transform(
                    &a,
                    &b,
                    &EstimateConfig {
                        init,
                        ..tight(Loss::Cauchy { c: 1.0 })
                    },
                )?;
                let (dt, dtheta) = pose_error(&estimate, &truth);
                assert!(
                    dt < 1e-9 && dtheta < 1e-9,
                    "{init:?} θ = {theta}: {dt} m, {dtheta} rad"
                );
                assert!(estimate.converged);
                let [_, _, th] = estimate.pose_vector();
                assert!(th > -std::f64::consts::PI && th <= std::f64::consts::PI);
                assert_eq!(estimate.inliers, 40);
            }
        }
        Ok(())
    }

    #[test]
    fn ransac_start_survives_sixty_percent_outliers() -> Result<(), EstimateError> {
        let truth = Isometry2::new(Vector2::new(0.25, 0.05), 0.4);
        let b = cloud(200, 2);
        let junk = cloud(120, 3);
        let a: Vec<_> = b
            .iter()
            .enumerate()
            .map(|(i, p)| if i < 120 { junk[i] } else { truth * p })
            .collect();
        let estimate = estimate_rigid_transform(&a, &b, &tight(Loss::GemanMcClure { c: 0.354 }))?;
        let (dt, dtheta) = pose_error(&estimate, &truth);
        assert!(dt < 1e-6 && dtheta < 1e-6, "{dt} m, {dtheta} rad");
        assert!(estimate.inliers >= 80);
        assert!(estimate.weights[120..].iter().all(|&w| w > 0.99));
        Ok(())
    }

    #[test]
    fn two_distinct_points_give_the_exact_pose() -> Result<(), EstimateError> {
        let truth = Isometry2::new(Vector2::new(-0.1, 0.7), -1.2);
        let b = [Point2::new(0.0, 0.1), Point2::new(0.2, -0.3)];
        let a = [truth * b[0], truth * b[1]];
        for init in [Init::Ransac, Init::Kabsch, Init::Identity] {
            let estimate = estimate_rigid_transform(
                &a,
                &b,
                &EstimateConfig {
                    init,
                    ..EstimateConfig::default()
                },
            )?;
            let (dt, dtheta) = pose_error(&estimate, &truth);
            assert!(dt < 1e-12 && dtheta < 1e-12, "{init:?}");
        }
        Ok(())
    }

    #[test]
    fn collinear_points_are_well_posed() -> Result<(), EstimateError> {
        let truth = Isometry2::new(Vector2::new(0.05, 0.02), 0.9);
        let b: Vec<_> = (0..10)
            .map(|i| Point2::new(0.03 * f64::from(i), 0.01 * f64::from(i)))
            .collect();
        let a: Vec<_> = b.iter().map(|p| truth * p).collect();
        let estimate = estimate_rigid_transform(&a, &b, &EstimateConfig::default())?;
        let (dt, dtheta) = pose_error(&estimate, &truth);
        assert!(dt < 1e-12 && dtheta < 1e-12);
        assert!(estimate.cov.cholesky().is_some());
        Ok(())
    }

    #[test]
    fn degenerate_inputs_are_reported() {
        let p = Point2::new(0.1, 0.2);
        let q = Point2::new(0.3, 0.2);
        let config = EstimateConfig::default();
        let degenerate = |a: &[Point2<f64>], b: &[Point2<f64>]| {
            matches!(
                estimate_rigid_transform(a, b, &config),
                Err(EstimateError::Degenerate(_))
            )
        };
        assert!(degenerate(&[], &[]));
        assert!(degenerate(&[p], &[q]));
        assert!(degenerate(&[p, p, p], &[p, q, p]));
        assert!(degenerate(&[p, q, p], &[q, q, q]));
        assert_eq!(
            estimate_rigid_transform(&[p, q], &[p], &config),
            Err(EstimateError::LengthMismatch { a: 2, b: 1 })
        );
        assert!(matches!(
            estimate_rigid_transform(&[p, Point2::new(f64::NAN, 0.0)], &[p, q], &config),
            Err(EstimateError::NonFinite {
                name: "points_a",
                row: 1,
                ..
            })
        ));
        let bad = EstimateConfig {
            sigma: -1.0,
            ..config
        };
        assert!(matches!(
            estimate_rigid_transform(&[p, q], &[q, p], &bad),
            Err(EstimateError::InvalidParameter { name: "sigma", .. })
        ));
    }

    #[test]
    fn same_seed_same_result() -> Result<(), EstimateError> {
        let b = cloud(100, 4);
        let junk = cloud(100, 5);
        let truth = Isometry2::new(Vector2::new(0.1, 0.1), 0.1);
        let a: Vec<_> = b
            .iter()
            .zip(&junk)
            .enumerate()
            .map(|(i, (p, j))| if i % 2 == 0 { *j } else { truth * p })
            .collect();
        let config = tight(Loss::Cauchy { c: 1.0 });
        assert_eq!(
            estimate_rigid_transform(&a, &b, &config)?,
            estimate_rigid_transform(&a, &b, &config)?
        );
        Ok(())
    }

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!(wrap_angle(0.0).abs() < 1e-15);
    }

    /// `n_first` correspondences moved by `first` and `n_second < n_first` by `second` (the odd
    /// ones among the first `2 n_second`), then `junk` ones whose points of frame a lie
    /// anywhere on the footprint.
    fn two_motions(
        first: &Isometry2<f64>,
        second: &Isometry2<f64>,
        (n_first, n_second, junk): (usize, usize, usize),
        seed: u64,
    ) -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
        let b = cloud(n_first + n_second + junk, seed);
        let random = cloud(junk, seed ^ 0x5A5A);
        let a = b
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let k = n_first + n_second;
                if i >= k {
                    random[i - k]
                } else if i % 2 == 1 && i / 2 < n_second {
                    second * p
                } else {
                    first * p
                }
            })
            .collect();
        (a, b)
    }

    fn runner_up_config(seed: u64) -> EstimateConfig {
        EstimateConfig {
            ransac: RansacConfig {
                confidence: 0.999_999,
                max_iterations: 5000,
                runner_up_ratio: 0.2,
                seed,
                ..RansacConfig::default()
            },
            ..tight(Loss::Cauchy { c: 1.0 })
        }
    }

    #[test]
    fn runner_up_is_the_support_of_the_second_motion() -> Result<(), EstimateError> {
        // A tile's print turned by a quarter about the cloud's middle explains 45 matches, the
        // true motion 90: the winner is the true motion and the runner-up has the 45.
        let truth = Isometry2::new(Vector2::new(0.3, -0.01), 0.02);
        let turned = truth * Isometry2::new(Vector2::zeros(), std::f64::consts::FRAC_PI_2);
        let (a, b) = two_motions(&truth, &turned, (90, 45, 30), 11);
        let first: Vec<usize> = (0..135).filter(|i| i % 2 == 0 || i / 2 >= 45).collect();
        assert_eq!(first.len(), 90);
        let estimate = estimate_rigid_transform(&a, &b, &runner_up_config(3))?;
        // The Cauchy kernel still gives the other motion's matches a weight of a few per cent.
        let (dt, dtheta) = pose_error(&estimate, &truth);
        assert!(dt < 1e-3 && dtheta < 1e-3, "{dt} m, {dtheta} rad");
        assert!(
            (90..=92).contains(&estimate.inliers),
            "{}",
            estimate.inliers
        );
        assert!(
            (45..=47).contains(&estimate.runner_up_inliers),
            "{estimate:?}"
        );
        // Without the runner-up ratio the sampling stops earlier but still meets it here, and
        // the winner is the same.
        let plain = estimate_rigid_transform(&a, &b, &tight(Loss::Cauchy { c: 1.0 }))?;
        assert_eq!(plain.pose, estimate.pose);
        assert!(plain.runner_up_inliers <= estimate.runner_up_inliers);
        // The other starts draw no hypotheses.
        for init in [Init::Kabsch, Init::Identity] {
            let config = EstimateConfig {
                init,
                ..runner_up_config(3)
            };
            assert_eq!(
                estimate_rigid_transform(&a, &b, &config)?.runner_up_inliers,
                0
            );
        }
        Ok(())
    }

    #[test]
    fn a_clean_motion_has_a_small_runner_up() -> Result<(), EstimateError> {
        // One motion with up to 0.5 mm noise per coordinate (a tenth of the threshold) and 20 %
        // junk: the distinct hypotheses are junk pairs' and close pairs of true matches turned
        // by their noise, which explain hardly any match the winner does not.
        let truth = Isometry2::new(Vector2::new(0.25, 0.05), -0.3);
        let b = cloud(200, 21);
        let jitter = cloud(200, 22);
        let junk = cloud(40, 23);
        let a: Vec<_> = b
            .iter()
            .zip(&jitter)
            .enumerate()
            .map(|(i, (p, j))| {
                if i < 40 {
                    junk[i]
                } else {
                    truth * p + Vector2::new(j.x / 0.6, j.y / 0.35) * 1e-3
                }
            })
            .collect();
        for seed in 0..8 {
            let estimate = estimate_rigid_transform(&a, &b, &runner_up_config(seed))?;
            assert!(estimate.inliers >= 150, "{estimate:?}");
            assert!(estimate.runner_up_inliers <= 3, "seed {seed}: {estimate:?}");
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn known_pose_recovered_under_thirty_percent_outliers(
            x in -1.0..1.0f64,
            y in -1.0..1.0f64,
            theta in -std::f64::consts::PI..std::f64::consts::PI,
            n in 20usize..200,
            seed in any::<u64>(),
        ) {
            let truth = Isometry2::new(Vector2::new(x, y), theta);
            let b = cloud(n, seed);
            let junk = cloud(n, seed ^ 0xA5A5);
            let outliers = (3 * n) / 10;
            let a: Vec<_> = b
                .iter()
                .enumerate()
                .map(|(i, p)| if i < outliers { truth * junk[i] } else { truth * p })
                .collect();
            // A very high confidence makes missing every all-inlier sample (the only way RANSAC
            // can fail here) a one-in-a-million event per case.
            let config = EstimateConfig {
                ransac: RansacConfig { confidence: 0.999_999, seed, ..RansacConfig::default() },
                ..tight(Loss::GemanMcClure { c: 0.354 })
            };
            let estimate = estimate_rigid_transform(&a, &b, &config)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let (dt, dtheta) = pose_error(&estimate, &truth);
            prop_assert!(dt < 1e-3 && dtheta < 0.05f64.to_radians(), "{} m, {} rad", dt, dtheta);
            prop_assert!(estimate.weights.iter().all(|w| (0.0..=1.0).contains(w)));
        }

        #[test]
        fn runner_up_support_is_the_smaller_motions(
            x in -1.0..1.0f64,
            y in -1.0..1.0f64,
            theta in -std::f64::consts::PI..std::f64::consts::PI,
            shift in 0.05..0.5f64,
            direction in -std::f64::consts::PI..std::f64::consts::PI,
            n_first in 40usize..150,
            share in 0.25..0.9f64,
            junk in 0usize..40,
            seed in any::<u64>(),
        ) {
            // The second motion shifts frame b's points by at least 5 cm (an alias one pattern
            // period away), so no correspondence fits both.
            let first = Isometry2::new(Vector2::new(x, y), theta);
            let offset = Vector2::new(direction.cos(), direction.sin()) * shift;
            let second = first * Isometry2::new(offset, 0.0);
            let n_second = ((share * n_first as f64) as usize).max(10);
            let (a, b) = two_motions(&first, &second, (n_first, n_second, junk), seed);
            let estimate = estimate_rigid_transform(&a, &b, &runner_up_config(seed))
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let (dt, dtheta) = pose_error(&estimate, &first);
            if n_second < n_first {
                // Cauchy still pulls a little towards the other motion: each of its matches
                // a shift away pulls with an influence of about c^2 / shift (c = 5 mm here),
                // against the first motion's matches at full weight. Twice that pull bounds
                // the translation, with 0.2 mm for the junk's own pull; over the cloud's
                // ~10 cm lever arm, the rotation.
                let c = 0.005;
                let pull = 2.0 * (n_second as f64 / n_first as f64) * c * c / shift + 2e-4;
                prop_assert!(dt < pull && dtheta < pull / 0.1, "{} m, {} rad", dt, dtheta);
            }
            let (big, small) = (n_first.max(n_second), n_first.min(n_second));
            // Junk lands within 5 mm of a prediction by chance about once in a thousand.
            prop_assert!((big..=big + 2).contains(&estimate.inliers), "{:?}", estimate);
            prop_assert!(
                (small..=small + 2).contains(&estimate.runner_up_inliers),
                "{} and {}: {:?}", big, small, estimate
            );
        }
    }
}
