//! Covariance of the robust estimate: the inverse weighted Gauss–Newton information.
//!
//! With `qᵢ = T⁻¹ aᵢ` and the GTSAM Pose2 Jacobian of `T.transformTo(aᵢ)` in the body frame,
//! `Jᵢ = [[−1, 0, q_iy], [0, −1, −q_ix]]`, the information is `A = Σ wᵢ JᵢᵀJᵢ / σ²` and
//! `Σ = A⁻¹` in the tangent order (x, y, θ). This is what `gtsam.Marginals` returns for the
//! robust problem, since GTSAM's robust noise model linearises with the IRLS weights.
//!
//! `A` is the 3×3 normal-equation matrix of the problem; it is inverted in closed form rather
//! than by a general solver (faer would only add overhead at this size, and even a Cholesky
//! factorisation of `A` loses digits when the points lie far from frame b's origin). With
//! `W = Σ w`, the weighted centroid `m` of the `qᵢ`, the weighted spread `S = Σ w ‖q − m‖²`
//! and `u = (−m_y, m_x)`:
//!
//! ```text
//! σ⁻² A = [[W I, W u], [W uᵀ, W ‖u‖² + S]],    det(σ⁻² A) = W² S,
//! Σ = σ² [[I / W + u uᵀ / S, −u / S], [−uᵀ / S, 1 / S]]   (Schur complement of W I).
//! ```
//!
//! So `A` is singular exactly when the weights vanish or leave no spread, and its conditioning
//! is judged by the weighted spread per unit weight against the unweighted spread.

use nalgebra::{Matrix2, Matrix3, Vector2};

use crate::kabsch::{Matches, Rigid};
use crate::EstimateError;

/// The information counts as singular when `(S / W) <= MIN_RELATIVE_SPREAD · V`, `V` being the
/// unweighted mean squared distance of the `qᵢ` from their centroid: the weights then leave
/// fewer than two effectively distinct points (e.g. every weight ≈ 0 but one).
pub(crate) const MIN_RELATIVE_SPREAD: f64 = 1e-12;

/// `Σ` of the (centred) pose from the final IRLS `weights`, one per correspondence.
pub(crate) fn pose_covariance(
    matches: &Matches,
    pose: &Rigid,
    weights: &[f64],
    sigma: f64,
) -> Result<Matrix3<f64>, EstimateError> {
    debug_assert_eq!(matches.len(), weights.len());
    // The qᵢ come relative to the centroid of frame b's points, for precision; `m` below
    // restores the origin of frame b, which the Jacobians refer to.
    let [total, sum_x, sum_y] = matches.weighted_moments_in_b(pose, weights);
    if !(total.is_finite() && total > 0.0) {
        return Err(EstimateError::Degenerate(format!(
            "the robust weights sum to {total}, so no point constrains the pose"
        )));
    }
    let mean = Vector2::new(sum_x, sum_y) / total;
    let spread = matches.weighted_spread_in_b(pose, weights, mean);
    let spread_unweighted = matches.spread_a();
    if spread.is_nan() || spread / total <= MIN_RELATIVE_SPREAD * spread_unweighted {
        return Err(EstimateError::Degenerate(format!(
            "the information matrix is singular: the weighted points are effectively fewer \
             than two distinct points (weighted spread {:.3e} m² against {spread_unweighted:.3e} \
             m² unweighted)",
            spread / total
        )));
    }
    let m = matches.origin_b() + mean;
    let u = Vector2::new(-m.y, m.x);
    let s2 = sigma * sigma;
    let xy = (Matrix2::identity() / total + u * u.transpose() / spread) * s2;
    let cross = -u * (s2 / spread);
    let mut cov = Matrix3::zeros();
    cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&xy);
    cov.fixed_view_mut::<2, 1>(0, 2).copy_from(&cross);
    cov.fixed_view_mut::<1, 2>(2, 0)
        .copy_from(&cross.transpose());
    cov[(2, 2)] = s2 / spread;
    Ok(cov)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry2, Matrix2x3, Point2};

    /// `σ² (Σ w JᵀJ)⁻¹` assembled and inverted the textbook way.
    fn direct(
        pose: &Isometry2<f64>,
        a: &[Point2<f64>],
        w: &[f64],
        sigma: f64,
    ) -> Option<Matrix3<f64>> {
        let mut info = Matrix3::zeros();
        for (p, wi) in a.iter().zip(w) {
            let q = pose.inverse_transform_point(p);
            let j = Matrix2x3::new(-1.0, 0.0, q.y, 0.0, -1.0, -q.x);
            info += *wi * j.transpose() * j;
        }
        (info / (sigma * sigma)).try_inverse()
    }

    /// The covariance at `pose` of points `a` (frame b's points only set the numerical origin).
    fn covariance(
        pose: &Isometry2<f64>,
        a: &[Point2<f64>],
        w: &[f64],
        sigma: f64,
    ) -> Result<Matrix3<f64>, EstimateError> {
        let b: Vec<_> = a.iter().map(|p| Point2::new(p.y + 3.0, -p.x)).collect();
        let matches = Matches::new(a, &b);
        pose_covariance(&matches, &matches.to_centred(pose), w, sigma)
    }

    fn points() -> Vec<Point2<f64>> {
        (0..7)
            .map(|i| {
                let t = f64::from(i);
                Point2::new(1.5 + 0.3 * t.cos() + 0.01 * t, -0.7 + 0.2 * (1.3 * t).sin())
            })
            .collect()
    }

    #[test]
    fn closed_form_equals_the_inverse_normal_matrix() -> Result<(), EstimateError> {
        let pose = Isometry2::new(Vector2::new(0.4, -1.2), 2.2);
        let a = points();
        let w = [1.0, 0.9, 0.05, 0.7, 1.0, 0.3, 0.8];
        let cov = covariance(&pose, &a, &w, 0.02)?;
        let want = direct(&pose, &a, &w, 0.02).ok_or(EstimateError::Degenerate("direct".into()))?;
        assert!((cov - want).norm() <= 1e-9 * want.norm(), "{cov} vs {want}");
        assert!(
            cov.cholesky().is_some(),
            "covariance must be positive definite"
        );
        Ok(())
    }

    #[test]
    fn collinear_points_have_finite_covariance() -> Result<(), EstimateError> {
        let a: Vec<_> = (0..5)
            .map(|i| Point2::new(f64::from(i) * 0.1, 0.0))
            .collect();
        let cov = covariance(&Isometry2::identity(), &a, &[1.0; 5], 1.0)?;
        // σ_θ² = 1 / Σ ‖q − q̄‖² = 1 / 0.1; σ_x² = 1 / N + m_y² / S = 1 / 5 (the line is y = 0).
        assert!((cov[(2, 2)] - 10.0).abs() < 1e-9);
        assert!((cov[(0, 0)] - 0.2).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn one_dominant_weight_is_degenerate() {
        let mut w = [1e-20; 7];
        w[3] = 1.0;
        assert!(matches!(
            covariance(&Isometry2::identity(), &points(), &w, 1.0),
            Err(EstimateError::Degenerate(_))
        ));
    }

    #[test]
    fn zero_weights_are_degenerate() {
        assert!(matches!(
            covariance(&Isometry2::identity(), &points(), &[0.0; 7], 1.0),
            Err(EstimateError::Degenerate(_))
        ));
    }
}
