//! Robust kernels (M-estimators) with GTSAM's definitions.
//!
//! Each kernel acts on the whitened residual norm `e = ‖r‖ / σ` and is used through its IRLS
//! weight `w(e) = ρ'(e) / e`, exactly as GTSAM's `noiseModel::mEstimator` classes define it.

use crate::EstimateError;

/// A robust loss with its constant `c` (GTSAM's `k` for Huber).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// `w = 1` if `e <= c`, else `c / e`.
    Huber {
        /// Threshold between the quadratic and the linear part.
        c: f64,
    },
    /// `w = c² / (c² + e²)`; `ρ = (c²/2) ln(1 + e²/c²)`.
    Cauchy {
        /// Scale of the kernel.
        c: f64,
    },
    /// `w = c⁴ / (c² + e²)²`; `ρ = c² e² / (2 (c² + e²))`.
    GemanMcClure {
        /// Scale of the kernel.
        c: f64,
    },
    /// No robust kernel: `w = 1` (plain least squares; Python `"none"`).
    Quadratic,
}

/// Checks a kernel constant: finite and positive.
pub(crate) fn check_constant(c: f64) -> Result<(), EstimateError> {
    if c.is_finite() && c > 0.0 {
        Ok(())
    } else {
        Err(EstimateError::InvalidParameter {
            name: "c",
            value: c.to_string(),
            expected: "finite and > 0",
        })
    }
}

impl Loss {
    /// Names accepted by [`Loss::from_name`].
    pub const NAMES: &'static str = "\"huber\", \"cauchy\", \"geman_mcclure\", \"none\"";

    /// Builds a loss from its Python name and constant; `c` must be finite and positive (it is
    /// checked for `"none"` too, so that a bad value never passes silently).
    ///
    /// # Examples
    /// ```
    /// use gtslam_estimate::Loss;
    /// let loss = Loss::from_name("cauchy", 1.0)?;
    /// assert_eq!(loss.weight(1.0), 0.5);
    /// # Ok::<(), gtslam_estimate::EstimateError>(())
    /// ```
    pub fn from_name(name: &str, c: f64) -> Result<Self, EstimateError> {
        check_constant(c)?;
        match name {
            "huber" => Ok(Self::Huber { c }),
            "cauchy" => Ok(Self::Cauchy { c }),
            "geman_mcclure" => Ok(Self::GemanMcClure { c }),
            "none" => Ok(Self::Quadratic),
            _ => Err(EstimateError::UnknownName {
                kind: "loss",
                name: name.to_owned(),
                expected: Self::NAMES,
            }),
        }
    }

    /// IRLS weight `w(e)` in `[0, 1]` at the whitened residual norm `e >= 0`.
    #[inline]
    pub fn weight(self, e: f64) -> f64 {
        self.weight_sq(e * e)
    }

    /// IRLS weight from the squared whitened residual `e² >= 0` (no square root except for
    /// Huber). Branch-free, so that the IRLS sums vectorise.
    #[inline]
    pub(crate) fn weight_sq(self, e2: f64) -> f64 {
        match self {
            // min(1, c / e) is 1 exactly when e <= c (and for e = 0, where c / e = inf).
            Self::Huber { c } => (c / e2.sqrt()).min(1.0),
            Self::Cauchy { c } => {
                let c2 = c * c;
                c2 / (c2 + e2)
            }
            Self::GemanMcClure { c } => {
                let c2 = c * c;
                let ratio = c2 / (c2 + e2);
                ratio * ratio
            }
            Self::Quadratic => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ERRORS: [f64; 4] = [0.5, 1.0, 3.0, 10.0];

    /// Checks `loss`'s weights at [`ERRORS`] against GTSAM 4.3's `mEstimator` values.
    fn assert_weights(loss: Loss, expected: [f64; 4], tol: f64) {
        for (e, want) in ERRORS.into_iter().zip(expected) {
            let got = loss.weight(e);
            assert!(
                (got - want).abs() <= tol,
                "{loss:?} at e = {e}: {got} != {want}"
            );
        }
    }

    #[test]
    fn huber_matches_gtsam() {
        assert_weights(
            Loss::Huber { c: 1.345 },
            [1.0, 1.0, 0.448, 0.135],
            5e-4 + 1e-12,
        );
        assert!((Loss::Huber { c: 1.345 }.weight(3.0) - 1.345 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn cauchy_matches_gtsam() {
        assert_weights(Loss::Cauchy { c: 1.0 }, [0.8, 0.5, 0.1, 0.0099], 5e-5);
    }

    #[test]
    fn geman_mcclure_matches_gtsam() {
        assert_weights(
            Loss::GemanMcClure { c: 1.0 },
            [0.64, 0.25, 0.01, 0.0001],
            5e-6,
        );
    }

    #[test]
    fn quadratic_is_unit_weight() {
        assert_weights(Loss::Quadratic, [1.0; 4], 0.0);
    }

    #[test]
    fn paper_kernel_values_from_method_md() {
        // docs/method.md §8.1 item 4: GM(0.354) at σ = 1 gives ≈ 0.86 at 0.1 m and 0.25 at c.
        let gm = Loss::GemanMcClure { c: 0.354 };
        assert!((gm.weight(0.1) - 0.86).abs() < 0.005);
        assert!((gm.weight(0.354) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn weights_stay_in_unit_interval_for_huge_errors() {
        for loss in [
            Loss::Huber { c: 1.0 },
            Loss::Cauchy { c: 1.0 },
            Loss::GemanMcClure { c: 1.0 },
        ] {
            for e in [0.0, 1e-300, 1e150, 1e300, f64::MAX] {
                let w = loss.weight(e);
                assert!((0.0..=1.0).contains(&w), "{loss:?} at {e}: {w}");
            }
        }
    }

    #[test]
    fn from_name_parses_and_validates() -> Result<(), EstimateError> {
        assert_eq!(Loss::from_name("huber", 2.0)?, Loss::Huber { c: 2.0 });
        assert_eq!(
            Loss::from_name("geman_mcclure", 0.354)?,
            Loss::GemanMcClure { c: 0.354 }
        );
        assert_eq!(Loss::from_name("none", 1.0)?, Loss::Quadratic);
        assert!(matches!(
            Loss::from_name("tukey", 1.0),
            Err(EstimateError::UnknownName { kind: "loss", .. })
        ));
        for c in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Loss::from_name("cauchy", c),
                Err(EstimateError::InvalidParameter { name: "c", .. })
            ));
        }
        Ok(())
    }
}
