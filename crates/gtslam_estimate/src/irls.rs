//! Iteratively reweighted least squares on the robust cost `Σ ρ(‖aᵢ − T bᵢ‖ / σ)`.
//!
//! Each step fixes the weights `wᵢ = w(eᵢ)` at the current pose and solves the weighted problem
//! in closed form (weighted Kabsch). A fixed point is a stationary point of the robust cost,
//! because `∇ Σ ρ(eᵢ) = ½ Σ wᵢ ∇ eᵢ²` and the weighted problem is minimised there; this is the
//! point GTSAM's robust Levenberg–Marquardt converges to from the same basin.

use nalgebra::Isometry2;

use crate::kabsch::{Matches, Rigid};
use crate::{EstimateError, Loss};

/// Where IRLS stopped.
#[derive(Debug, Clone)]
pub(crate) struct IrlsOutcome {
    /// Final pose, centred (see [`Matches::to_isometry`]).
    pub pose: Rigid,
    /// IRLS steps taken (>= 1).
    pub iterations: usize,
    /// Whether the last step moved the pose by less than the tolerance.
    pub converged: bool,
    /// The squared residual `‖aᵢ − T bᵢ‖²` of every pair at the final pose.
    pub residuals_sq: Vec<f64>,
    /// The weight of every pair at the final pose.
    pub weights: Vec<f64>,
}

/// Size `‖(Δx, Δy, Δθ)‖` of the step from `old` to `new` (metres and radians).
fn pose_change(old: &Isometry2<f64>, new: &Isometry2<f64>) -> f64 {
    let dt = (new.translation.vector - old.translation.vector).norm();
    let dtheta = old.rotation.angle_to(&new.rotation);
    dt.hypot(dtheta)
}

/// Runs IRLS from the centred pose `start` until a step is shorter than `tolerance` or for
/// `max_iterations` steps.
pub(crate) fn refine_irls(
    matches: &Matches,
    start: Rigid,
    loss: Loss,
    sigma: f64,
    max_iterations: usize,
    tolerance: f64,
) -> Result<IrlsOutcome, EstimateError> {
    let inv_sigma_sq = (sigma * sigma).recip();
    // One monomorphised loop per kernel, so that the sums carry no per-point branch.
    match loss {
        Loss::Huber { c } => iterate(matches, start, max_iterations, tolerance, move |r2| {
            Loss::Huber { c }.weight_sq(r2 * inv_sigma_sq)
        }),
        Loss::Cauchy { c } => iterate(matches, start, max_iterations, tolerance, move |r2| {
            Loss::Cauchy { c }.weight_sq(r2 * inv_sigma_sq)
        }),
        Loss::GemanMcClure { c } => iterate(matches, start, max_iterations, tolerance, move |r2| {
            Loss::GemanMcClure { c }.weight_sq(r2 * inv_sigma_sq)
        }),
        Loss::Quadratic => iterate(matches, start, max_iterations, tolerance, |_| 1.0),
    }
}

/// The IRLS loop with the weight `weight(r²)` of a pair of squared residual `r²`.
fn iterate(
    matches: &Matches,
    start: Rigid,
    max_iterations: usize,
    tolerance: f64,
    weight: impl Fn(f64) -> f64 + Copy,
) -> Result<IrlsOutcome, EstimateError> {
    let mut pose = start;
    let mut previous = matches.to_isometry(&pose);
    let mut weights = vec![0.0; matches.len()];
    let mut iterations = max_iterations;
    let mut converged = false;
    for iteration in 1..=max_iterations {
        matches.map_residuals_sq(&pose, weight, &mut weights);
        let next = matches.fit(&weights).ok_or_else(|| {
            EstimateError::Degenerate(
                "every robust weight vanished during IRLS; sigma is far too small for these \
                 residuals"
                    .to_owned(),
            )
        })?;
        let current = matches.to_isometry(&next);
        let step = pose_change(&previous, &current);
        pose = next;
        previous = current;
        if step < tolerance {
            (iterations, converged) = (iteration, true);
            break;
        }
    }
    let mut residuals_sq = weights;
    matches.map_residuals_sq(&pose, |r2| r2, &mut residuals_sq);
    let weights = residuals_sq.iter().map(|&r2| weight(r2)).collect();
    Ok(IrlsOutcome {
        pose,
        iterations,
        converged,
        residuals_sq,
        weights,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point2, Vector2};

    /// A grid of points, the true transform, and two gross outliers at the end.
    fn problem() -> (Vec<Point2<f64>>, Vec<Point2<f64>>, Isometry2<f64>) {
        let truth = Isometry2::new(Vector2::new(0.12, -0.05), 0.3);
        let b: Vec<_> = (0..20)
            .map(|i| Point2::new(f64::from(i % 5) * 0.1, f64::from(i / 5) * 0.08))
            .collect();
        let mut a: Vec<_> = b.iter().map(|p| truth * p).collect();
        a[18] = Point2::new(3.0, -2.0);
        a[19] = Point2::new(-1.0, 4.0);
        (a, b, truth)
    }

    /// IRLS from the identity.
    fn run(
        loss: Loss,
        sigma: f64,
        max_iterations: usize,
    ) -> Result<(IrlsOutcome, Isometry2<f64>, Isometry2<f64>), EstimateError> {
        let (a, b, truth) = problem();
        let m = Matches::new(&a, &b);
        let out = refine_irls(
            &m,
            m.to_centred(&Isometry2::identity()),
            loss,
            sigma,
            max_iterations,
            1e-12,
        )?;
        let pose = m.to_isometry(&out.pose);
        Ok((out, pose, truth))
    }

    #[test]
    fn quadratic_loss_converges_in_two_steps() -> Result<(), EstimateError> {
        let (out, _, _) = run(Loss::Quadratic, 1.0, 10)?;
        assert!(out.converged);
        assert_eq!(out.iterations, 2);
        Ok(())
    }

    #[test]
    fn robust_loss_rejects_gross_outliers() -> Result<(), EstimateError> {
        let (out, pose, truth) = run(Loss::GemanMcClure { c: 1.0 }, 0.01, 100)?;
        assert!(out.converged);
        assert!((pose.translation.vector - truth.translation.vector).norm() < 1e-6);
        assert!(pose.rotation.angle_to(&truth.rotation).abs() < 1e-6);
        Ok(())
    }

    #[test]
    fn iteration_cap_is_reported() -> Result<(), EstimateError> {
        let (out, _, _) = run(Loss::GemanMcClure { c: 0.354 }, 1.0, 1)?;
        assert!(!out.converged);
        assert_eq!(out.iterations, 1);
        Ok(())
    }
}
