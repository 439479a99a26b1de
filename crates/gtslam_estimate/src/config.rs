//! Estimator configuration: the loss, the noise scale, the start and the stopping rules.

use crate::loss::check_constant;
use crate::{EstimateError, Loss};

/// How the IRLS iteration is started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Init {
    /// Seeded two-point RANSAC, refined by Kabsch over its inliers ([`RansacConfig`]).
    Ransac,
    /// Closed-form unweighted Kabsch over all points.
    Kabsch,
    /// The identity pose, as the authors' Levenberg–Marquardt starts.
    Identity,
}

impl Init {
    /// Names accepted by [`Init::from_name`].
    pub const NAMES: &'static str = "\"ransac\", \"kabsch\", \"identity\"";

    /// Parses the Python name of a start.
    pub fn from_name(name: &str) -> Result<Self, EstimateError> {
        match name {
            "ransac" => Ok(Self::Ransac),
            "kabsch" => Ok(Self::Kabsch),
            "identity" => Ok(Self::Identity),
            _ => Err(EstimateError::UnknownName {
                kind: "init",
                name: name.to_owned(),
                expected: Self::NAMES,
            }),
        }
    }
}

/// Two-point RANSAC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacConfig {
    /// Inlier threshold on `‖p_a − R p_b − t‖`, metres. Also defines
    /// [`RobustEstimate::inliers`](crate::RobustEstimate::inliers) whatever the start.
    pub threshold: f64,
    /// Probability, in (0, 1), that at least one all-inlier sample is drawn.
    pub confidence: f64,
    /// Cap on the number of drawn samples (>= 1).
    pub max_iterations: usize,
    /// Seed of the sampler; the same seed gives the same result.
    pub seed: u64,
    /// In [0, 1]. When > 0, sampling goes on until a hypothesis with this fraction of the
    /// winner's support would have been drawn with `confidence` (up to `max_iterations`), so
    /// that a runner-up that strong is found
    /// ([`RobustEstimate::runner_up_inliers`](crate::RobustEstimate::runner_up_inliers)).
    /// 0 (the default) samples for the winner alone.
    pub runner_up_ratio: f64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            threshold: 0.005,
            confidence: 0.999,
            max_iterations: 1000,
            seed: 0,
            runner_up_ratio: 0.0,
        }
    }
}

/// Configuration of [`estimate_rigid_transform`](crate::estimate_rigid_transform).
///
/// `Default` gives the paper's kernel (Geman–McClure, `c = 0.354`, `σ = 1 m`) with a RANSAC
/// start; set `init` to [`Init::Identity`] for the authors' exact behaviour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateConfig {
    /// Robust kernel on the whitened residual norm.
    pub loss: Loss,
    /// Isotropic point noise σ, metres (> 0).
    pub sigma: f64,
    /// Start of the IRLS iteration.
    pub init: Init,
    /// RANSAC settings (the threshold is also the inlier count's).
    pub ransac: RansacConfig,
    /// Cap on IRLS steps (>= 1).
    pub max_iterations: usize,
    /// IRLS stops when the pose change `‖(Δx, Δy, Δθ)‖` falls below this (> 0).
    pub tolerance: f64,
}

impl Default for EstimateConfig {
    fn default() -> Self {
        Self {
            loss: Loss::GemanMcClure { c: 0.354 },
            sigma: 1.0,
            init: Init::Ransac,
            ransac: RansacConfig::default(),
            max_iterations: 100,
            tolerance: 1e-10,
        }
    }
}

/// An error for parameter `name` unless `ok`.
fn require(
    ok: bool,
    name: &'static str,
    value: f64,
    expected: &'static str,
) -> Result<(), EstimateError> {
    if ok {
        Ok(())
    } else {
        Err(EstimateError::InvalidParameter {
            name,
            value: value.to_string(),
            expected,
        })
    }
}

impl EstimateConfig {
    /// Checks every range; the names in the errors are the Python argument names.
    pub fn validate(&self) -> Result<(), EstimateError> {
        if let Loss::Huber { c } | Loss::Cauchy { c } | Loss::GemanMcClure { c } = self.loss {
            check_constant(c)?;
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        require(positive(self.sigma), "sigma", self.sigma, "finite and > 0")?;
        let r = &self.ransac;
        require(
            positive(r.threshold),
            "ransac_threshold",
            r.threshold,
            "finite and > 0",
        )?;
        require(
            r.confidence > 0.0 && r.confidence < 1.0,
            "ransac_confidence",
            r.confidence,
            "in the open interval (0, 1)",
        )?;
        require(
            r.max_iterations >= 1,
            "ransac_max_iterations",
            r.max_iterations as f64,
            ">= 1",
        )?;
        require(
            (0.0..=1.0).contains(&r.runner_up_ratio),
            "ransac_runner_up_ratio",
            r.runner_up_ratio,
            "in [0, 1]",
        )?;
        require(
            self.max_iterations >= 1,
            "max_iterations",
            self.max_iterations as f64,
            ">= 1",
        )?;
        require(
            positive(self.tolerance),
            "tolerance",
            self.tolerance,
            "finite and > 0",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_has_paper_kernel() -> Result<(), EstimateError> {
        let config = EstimateConfig::default();
        config.validate()?;
        assert_eq!(config.loss, Loss::GemanMcClure { c: 0.354 });
        assert!((config.sigma - 1.0).abs() < f64::EPSILON);
        Ok(())
    }

    #[test]
    fn each_range_is_checked() {
        let base = EstimateConfig::default();
        let cases: [(EstimateConfig, &str); 10] = [
            (
                EstimateConfig {
                    loss: Loss::Cauchy { c: -1.0 },
                    ..base
                },
                "c",
            ),
            (EstimateConfig { sigma: 0.0, ..base }, "sigma"),
            (
                EstimateConfig {
                    sigma: f64::NAN,
                    ..base
                },
                "sigma",
            ),
            (
                EstimateConfig {
                    tolerance: 0.0,
                    ..base
                },
                "tolerance",
            ),
            (
                EstimateConfig {
                    max_iterations: 0,
                    ..base
                },
                "max_iterations",
            ),
            (
                EstimateConfig {
                    ransac: RansacConfig {
                        threshold: -1.0,
                        ..base.ransac
                    },
                    ..base
                },
                "ransac_threshold",
            ),
            (
                EstimateConfig {
                    ransac: RansacConfig {
                        confidence: 1.0,
                        ..base.ransac
                    },
                    ..base
                },
                "ransac_confidence",
            ),
            (
                EstimateConfig {
                    ransac: RansacConfig {
                        confidence: 0.0,
                        ..base.ransac
                    },
                    ..base
                },
                "ransac_confidence",
            ),
            (
                EstimateConfig {
                    ransac: RansacConfig {
                        max_iterations: 0,
                        ..base.ransac
                    },
                    ..base
                },
                "ransac_max_iterations",
            ),
            (
                EstimateConfig {
                    ransac: RansacConfig {
                        runner_up_ratio: f64::NAN,
                        ..base.ransac
                    },
                    ..base
                },
                "ransac_runner_up_ratio",
            ),
        ];
        for (config, want) in cases {
            match config.validate() {
                Err(EstimateError::InvalidParameter { name, .. }) => assert_eq!(name, want),
                other => panic!("{want}: expected InvalidParameter, got {other:?}"),
            }
        }
    }

    #[test]
    fn init_names() -> Result<(), EstimateError> {
        assert_eq!(Init::from_name("ransac")?, Init::Ransac);
        assert_eq!(Init::from_name("kabsch")?, Init::Kabsch);
        assert_eq!(Init::from_name("identity")?, Init::Identity);
        assert!(Init::from_name("lm").is_err());
        Ok(())
    }
}
