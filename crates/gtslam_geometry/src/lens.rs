//! Lens distortion: OpenCV's pinhole model (radial k1–k6, tangential p1, p2) and its fisheye
//! model (equidistant, k1–k4), both on the normalised image plane (`K⁻¹` applied).
//!
//! [`Distortion::distort`] is the closed-form forward model (ideal → observed);
//! [`Distortion::undistort`] inverts it by damped Newton iterations and refuses a solution where
//! the model folds over (a non-positive Jacobian) or that lies beyond the radius where its radial
//! part first folds ([`Distortion::fold_radius`]), so a branch beyond a fold is not returned.

use std::str::FromStr;

use nalgebra::{Matrix2, Point2, Vector2};

use crate::error::GeometryError;
use crate::ground::Intrinsics;

/// Residual on the normalised image plane at which [`Distortion::undistort`] stops (about 1e-9
/// pixels for a focal length of 1 000 pixels).
pub const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// Newton iterations after which [`Distortion::undistort`] gives up.
const MAX_ITERATIONS: usize = 50;

/// Largest normalised radius [`Distortion::fold_radius`] searches (about 84° off axis).
const MAX_RADIUS: f64 = 10.0;

/// Step of [`Distortion::fold_radius`]'s scan before bisection.
const RADIUS_STEP: f64 = 0.01;

/// The distortion model families, named as in OpenCV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LensModel {
    /// `cv::undistortPoints`' model: coefficients `k1 k2 p1 p2 [k3 [k4 k5 k6]]`.
    Pinhole,
    /// `cv::fisheye`'s equidistant model: coefficients `k1 k2 k3 k4`.
    Fisheye,
}

impl FromStr for LensModel {
    type Err = GeometryError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "pinhole" => Ok(Self::Pinhole),
            "fisheye" => Ok(Self::Fisheye),
            other => Err(GeometryError::InvalidDistortion {
                reason: format!("unknown model {other:?}; expected \"pinhole\" or \"fisheye\""),
            }),
        }
    }
}

/// A lens distortion model with its coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// Radial `k = [k1, …, k6]` (rational: `(1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ +
    /// k6 r⁶)`) and tangential `p = [p1, p2]`.
    Pinhole {
        /// `k1 … k6`.
        k: [f64; 6],
        /// `p1, p2`.
        p: [f64; 2],
    },
    /// Equidistant: `θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`, `θ` the ray's angle from the
    /// optical axis.
    Fisheye {
        /// `k1 … k4`.
        k: [f64; 4],
    },
}

impl Distortion {
    /// The model `model` with `coefficients` in OpenCV's order: 4, 5 or 8 for
    /// [`LensModel::Pinhole`] (`k1 k2 p1 p2 [k3 [k4 k5 k6]]`), 4 for [`LensModel::Fisheye`];
    /// all finite.
    pub fn new(model: LensModel, coefficients: &[f64]) -> Result<Self, GeometryError> {
        let bad = |reason: String| GeometryError::InvalidDistortion { reason };
        if let Some(i) = coefficients.iter().position(|c| !c.is_finite()) {
            return Err(bad(format!("coefficient {i} is not finite")));
        }
        let n = coefficients.len();
        match model {
            LensModel::Pinhole if matches!(n, 4 | 5 | 8) => {
                let mut all = [0.0; 8];
                all[..n].copy_from_slice(coefficients);
                let [k1, k2, p1, p2, k3, k4, k5, k6] = all;
                Ok(Self::Pinhole {
                    k: [k1, k2, k3, k4, k5, k6],
                    p: [p1, p2],
                })
            }
            LensModel::Pinhole => Err(bad(format!(
                "the pinhole model takes 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]]), \
                 got {n}"
            ))),
            LensModel::Fisheye => {
                let k: [f64; 4] = coefficients.try_into().map_err(|_| {
                    bad(format!(
                        "the fisheye model takes 4 coefficients (k1 k2 k3 k4), got {n}"
                    ))
                })?;
                Ok(Self::Fisheye { k })
            }
        }
    }

    /// The observed (distorted) normalised point of the ideal normalised point `x`, with the
    /// Jacobian `∂distort/∂x`; `None` where the rational model's denominator is not positive.
    fn forward(&self, x: &Vector2<f64>) -> Option<(Vector2<f64>, Matrix2<f64>)> {
        match *self {
            Self::Pinhole { k, p } => pinhole(&k, &p, x),
            Self::Fisheye { k } => Some(fisheye(&k, x)),
        }
    }

    /// The observed normalised point of the ideal normalised point `x`; non-finite where the
    /// model is undefined.
    pub fn distort(&self, x: &Vector2<f64>) -> Vector2<f64> {
        self.forward(x)
            .map_or(Vector2::repeat(f64::NAN), |(value, _)| value)
    }

    /// The ideal normalised point whose distortion is `observed`, or `None` when Newton's
    /// method does not reach [`UNDISTORT_TOLERANCE`], ends where the model folds over (the
    /// Jacobian's determinant is not positive: the lens does not map that region one to one)
    /// or beyond [`fold_radius`](Self::fold_radius) (a branch past a fold).
    pub fn undistort(&self, observed: &Vector2<f64>) -> Option<Vector2<f64>> {
        self.undistort_within(observed, self.fold_radius())
    }

    /// [`undistort`](Self::undistort) with the fold radius given (computed once per batch).
    pub fn undistort_within(
        &self,
        observed: &Vector2<f64>,
        max_radius: f64,
    ) -> Option<Vector2<f64>> {
        let mut x = *observed;
        let (mut value, mut jacobian) = self.forward(&x)?;
        let mut residual = (value - observed).norm();
        for _ in 0..MAX_ITERATIONS {
            if residual <= UNDISTORT_TOLERANCE * (1.0 + observed.norm()) {
                let one_to_one = jacobian.determinant() > 0.0 && x.norm() < max_radius;
                return one_to_one.then_some(x);
            }
            let step = jacobian.lu().solve(&(value - observed))?;
            // Halve the step until the residual falls (damping keeps the iteration on the
            // branch it started on).
            let mut scale = 1.0;
            loop {
                let candidate = x - step * scale;
                if let Some((v, j)) = self.forward(&candidate) {
                    let r = (v - observed).norm();
                    if r < residual {
                        (x, value, jacobian, residual) = (candidate, v, j, r);
                        break;
                    }
                }
                scale *= 0.5;
                if scale < 1e-6 {
                    return None;
                }
            }
        }
        None
    }
}

impl Distortion {
    /// The normalised radius where the radial part of the model first stops increasing (the
    /// derivative of the distorted radius by the ideal one reaches 0), searched up to
    /// 10 (about 84° off axis; `f64::INFINITY` when it never does there). Tangential terms are
    /// left out: the determinant checked at each solution covers them.
    pub fn fold_radius(&self) -> f64 {
        let increasing = |r: f64| self.radial_slope(r) > 0.0;
        let steps = (MAX_RADIUS / RADIUS_STEP) as u32;
        let Some(first) = (1..=steps).find(|&i| !increasing(f64::from(i) * RADIUS_STEP)) else {
            return f64::INFINITY;
        };
        let (mut low, mut high) = (
            f64::from(first - 1) * RADIUS_STEP,
            f64::from(first) * RADIUS_STEP,
        );
        for _ in 0..40 {
            let middle = 0.5 * (low + high);
            if increasing(middle) {
                low = middle;
            } else {
                high = middle;
            }
        }
        low
    }

    /// The derivative of the distorted radius by the ideal radius `r` of the radial part.
    fn radial_slope(&self, r: f64) -> f64 {
        match *self {
            Self::Pinhole { k, .. } => {
                let r2 = r * r;
                radial_factor(&k, r2).map_or(-1.0, |(radial, slope)| radial + 2.0 * r2 * slope)
            }
            Self::Fisheye { k } => equidistant(&k, r.atan()).1 / (1.0 + r * r),
        }
    }
}

/// The rational radial factor `(1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)` at
/// `r2` = r² and its derivative by r²; `None` where the denominator is not positive.
fn radial_factor(k: &[f64; 6], r2: f64) -> Option<(f64, f64)> {
    let num = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]));
    let den = 1.0 + r2 * (k[3] + r2 * (k[4] + r2 * k[5]));
    if den <= 0.0 {
        return None;
    }
    let num_d = k[0] + r2 * (2.0 * k[1] + 3.0 * r2 * k[2]);
    let den_d = k[3] + r2 * (2.0 * k[4] + 3.0 * r2 * k[5]);
    Some((num / den, (num_d * den - num * den_d) / (den * den)))
}

/// The equidistant polynomial `1 + k1 θ² + … + k4 θ⁸` at `theta` and the derivative of
/// `θd = θ · poly` by θ.
fn equidistant(k: &[f64; 4], theta: f64) -> (f64, f64) {
    let t2 = theta * theta;
    let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
    let poly_d = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
    (poly, poly_d)
}

/// OpenCV's pinhole distortion of `x` and its Jacobian.
fn pinhole(k: &[f64; 6], p: &[f64; 2], x: &Vector2<f64>) -> Option<(Vector2<f64>, Matrix2<f64>)> {
    let (u, v) = (x.x, x.y);
    let r2 = u * u + v * v;
    let (radial, slope) = radial_factor(k, r2)?;
    // d radial / d r², times 2 (d r² / du = 2u).
    let radial_d = 2.0 * slope;
    let [p1, p2] = *p;
    let value = Vector2::new(
        u * radial + 2.0 * p1 * u * v + p2 * (r2 + 2.0 * u * u),
        v * radial + p1 * (r2 + 2.0 * v * v) + 2.0 * p2 * u * v,
    );
    let cross = u * v * radial_d + 2.0 * p1 * u + 2.0 * p2 * v;
    let jacobian = Matrix2::new(
        radial + u * u * radial_d + 2.0 * p1 * v + 6.0 * p2 * u,
        cross,
        cross,
        radial + v * v * radial_d + 6.0 * p1 * v + 2.0 * p2 * u,
    );
    Some((value, jacobian))
}

/// OpenCV's fisheye (equidistant) distortion of `x` and its Jacobian.
fn fisheye(k: &[f64; 4], x: &Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
    let r = x.norm();
    let theta = r.atan();
    let (poly, poly_d) = equidistant(k, theta);
    if r < 1e-12 {
        // θd / r → 1 and its derivative → 0 at the axis.
        return (*x, Matrix2::identity());
    }
    let theta_d = theta * poly;
    let scale = theta_d / r;
    // d(θd)/dr = poly_d · dθ/dr = poly_d / (1 + r²); d(scale)/dr = (θd' − scale) / r.
    let scale_d = (poly_d / (1.0 + r * r) - scale) / r;
    let unit = x / r;
    let jacobian = Matrix2::identity() * scale + unit * unit.transpose() * (scale_d * r);
    (x * scale, jacobian)
}

/// A camera's intrinsics with its distortion: pixels of the observed image to and from pixels of
/// the ideal (undistorted) pinhole image with the same `K`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    intrinsics: Intrinsics,
    distortion: Distortion,
}

impl Lens {
    /// The lens of a camera with intrinsics `intrinsics`, which must have no skew (OpenCV's
    /// distortion models have none: `K[0, 1]` would shift undistorted pixels).
    pub fn new(intrinsics: Intrinsics, distortion: Distortion) -> Result<Self, GeometryError> {
        if intrinsics.skew() != 0.0 {
            return Err(GeometryError::InvalidIntrinsics {
                reason: "a camera with lens distortion must have no skew (K[0, 1] = 0), as \
                         OpenCV's distortion models"
                    .to_owned(),
            });
        }
        Ok(Self {
            intrinsics,
            distortion,
        })
    }

    /// The ideal pixel of every observed pixel, or the error naming the first pixel that is not
    /// finite or where the distortion cannot be inverted.
    pub fn undistort_pixels(
        &self,
        pixels: &[Point2<f64>],
    ) -> Result<Vec<Point2<f64>>, GeometryError> {
        let fold_radius = self.distortion.fold_radius(); // once for the batch
        self.map_pixels(pixels, |n| self.distortion.undistort_within(n, fold_radius))
    }

    /// The observed pixel of every ideal pixel (the forward model), or the error naming the
    /// first pixel that is not finite or where the model is undefined.
    pub fn distort_pixels(
        &self,
        pixels: &[Point2<f64>],
    ) -> Result<Vec<Point2<f64>>, GeometryError> {
        self.map_pixels(pixels, |n| {
            let d = self.distortion.distort(n);
            (d.x.is_finite() && d.y.is_finite()).then_some(d)
        })
    }

    fn map_pixels(
        &self,
        pixels: &[Point2<f64>],
        map: impl Fn(&Vector2<f64>) -> Option<Vector2<f64>>,
    ) -> Result<Vec<Point2<f64>>, GeometryError> {
        pixels
            .iter()
            .enumerate()
            .map(|(index, pixel)| {
                let (u, v) = (pixel.x, pixel.y);
                if !(u.is_finite() && v.is_finite()) {
                    return Err(GeometryError::NonFinitePixel { index, u, v });
                }
                map(&self.intrinsics.normalized(pixel))
                    .map(|n| self.intrinsics.pixel(&n))
                    .ok_or(GeometryError::NotInvertible { index, u, v })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix3;

    use super::*;

    fn lenses() -> Vec<Distortion> {
        let pin = |c: &[f64]| Distortion::new(LensModel::Pinhole, c);
        vec![
            pin(&[-0.3, 0.1, 0.0005, -0.0003]),
            pin(&[-0.3, 0.1, 0.001, -0.002, 0.01]),
            pin(&[0.2, -0.05, 0.0, 0.0, 0.0, 0.1, 0.01, 0.0]),
            Distortion::new(LensModel::Fisheye, &[0.05, -0.01, 0.002, -0.0005]),
        ]
        .into_iter()
        .collect::<Result<_, _>>()
        .expect("valid coefficients")
    }

    #[test]
    fn undistort_inverts_distort() {
        for lens in lenses() {
            for i in -8..=8 {
                for j in -5..=5 {
                    let x = Vector2::new(f64::from(i) * 0.1, f64::from(j) * 0.1);
                    let d = lens.distort(&x);
                    let back = lens.undistort(&d).expect("invertible");
                    assert!((back - x).norm() < 1e-10, "{lens:?}: {x} -> {d} -> {back}");
                }
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let h = 1e-6;
        for lens in lenses() {
            let x = Vector2::new(0.37, -0.21);
            let (_, jacobian) = lens.forward(&x).expect("defined");
            for axis in 0..2 {
                let mut e = Vector2::zeros();
                e[axis] = h;
                let numeric = (lens.distort(&(x + e)) - lens.distort(&(x - e))) / (2.0 * h);
                assert!((numeric - jacobian.column(axis)).norm() < 1e-8, "{lens:?}");
            }
        }
    }

    #[test]
    fn fold_over_is_refused() -> Result<(), GeometryError> {
        // r_d = r (1 - 0.3 r²) peaks at r_d ≈ 0.703: beyond it nothing maps there, and just
        // below it the other branch (r > 1.054) must not be returned.
        let lens = Distortion::new(LensModel::Pinhole, &[-0.3, 0.0, 0.0, 0.0])?;
        assert!(lens.undistort(&Vector2::new(0.75, 0.0)).is_none());
        let inside = lens
            .undistort(&Vector2::new(0.6, 0.0))
            .expect("inside the fold");
        assert!(inside.x < 1.0 / 0.9_f64.sqrt());
        Ok(())
    }

    #[test]
    fn a_branch_beyond_a_fold_is_refused() -> Result<(), GeometryError> {
        // r (1 - 0.5 r² + 0.1 r⁴) rises to r = 1, falls until r = √2, then rises again: an
        // observed radius of 0.7 has a root beyond the fold (r ≈ 1.74) as well as none before.
        let lens = Distortion::new(LensModel::Pinhole, &[-0.5, 0.1, 0.0, 0.0])?;
        for radius in [0.62, 0.7, 1.2] {
            assert!(
                lens.undistort(&Vector2::new(radius, 0.0)).is_none(),
                "{radius}"
            );
        }
        assert!(lens.undistort(&Vector2::new(0.5, 0.0)).is_some());
        Ok(())
    }

    #[test]
    fn fold_radii() -> Result<(), GeometryError> {
        // r (1 - 0.3 r²) folds at r = 1/√0.9; with k2 = 0.1 it never does (1 - 0.9 r² + 0.5 r⁴
        // has no real root); the equidistant model without coefficients never folds.
        let pure = Distortion::new(LensModel::Pinhole, &[-0.3, 0.0, 0.0, 0.0])?;
        assert!((pure.fold_radius() - 1.0 / 0.9_f64.sqrt()).abs() < 1e-9);
        let wide = Distortion::new(LensModel::Pinhole, &[-0.3, 0.1, 0.0, 0.0])?;
        assert!(wide.fold_radius().is_infinite());
        let fisheye = Distortion::new(LensModel::Fisheye, &[0.0; 4])?;
        assert!(fisheye.fold_radius().is_infinite());
        Ok(())
    }

    #[test]
    fn skew_is_refused_with_a_lens() -> Result<(), GeometryError> {
        let k = Matrix3::new(900.0, 5.0, 600.0, 0.0, 900.0, 350.0, 0.0, 0.0, 1.0);
        assert!(Lens::new(Intrinsics::new(&k)?, lenses()[0]).is_err());
        Ok(())
    }

    #[test]
    fn coefficient_counts_and_models_are_checked() {
        assert!(Distortion::new(LensModel::Pinhole, &[0.0; 3]).is_err());
        assert!(Distortion::new(LensModel::Pinhole, &[0.0; 6]).is_err());
        assert!(Distortion::new(LensModel::Fisheye, &[0.0; 5]).is_err());
        assert!(Distortion::new(LensModel::Pinhole, &[0.0, f64::NAN, 0.0, 0.0]).is_err());
        assert!("radtan".parse::<LensModel>().is_err());
        assert_eq!("fisheye".parse(), Ok(LensModel::Fisheye));
    }

    #[test]
    fn pixels_round_trip_and_name_the_bad_one() -> Result<(), GeometryError> {
        let k = Matrix3::new(918.6, 0.0, 633.8, 0.0, 919.9, 353.1, 0.0, 0.0, 1.0);
        let lens = Lens::new(Intrinsics::new(&k)?, lenses()[0])?;
        let pixels = [Point2::new(0.0, 0.0), Point2::new(1265.0, 710.0)];
        let ideal = lens.undistort_pixels(&pixels)?;
        let back = lens.distort_pixels(&ideal)?;
        for (a, b) in pixels.iter().zip(&back) {
            assert!((a - b).norm() < 1e-8);
        }
        let bad = [Point2::new(1.0, 1.0), Point2::new(f64::INFINITY, 1.0)];
        assert!(matches!(
            lens.undistort_pixels(&bad),
            Err(GeometryError::NonFinitePixel { index: 1, .. })
        ));
        Ok(())
    }

    mod properties {
        use proptest::prelude::*;

        use super::*;

        proptest! {
            #[test]
            fn undistort_inverts_distort_in_the_one_to_one_region(
                k1 in -0.35..0.0f64,
                k2 in 0.1..0.2f64,
                p1 in -0.002..0.002f64,
                p2 in -0.002..0.002f64,
                x in -0.9..0.9f64,
                y in -0.9..0.9f64,
            ) {
                // k2 >= 0.1 >= k1² / 1.8 keeps r (1 + k1 r² + k2 r⁴) increasing.
                let lens = Distortion::new(LensModel::Pinhole, &[k1, k2, p1, p2]).unwrap();
                let ideal = Vector2::new(x, y);
                let back = lens.undistort(&lens.distort(&ideal));
                prop_assert!(back.is_some_and(|b| (b - ideal).norm() < 1e-9));
            }

            #[test]
            fn fisheye_round_trip(
                k in proptest::array::uniform4(-0.02..0.02f64),
                x in -1.2..1.2f64,
                y in -1.2..1.2f64,
            ) {
                let lens = Distortion::new(LensModel::Fisheye, &k).unwrap();
                let ideal = Vector2::new(x, y);
                let back = lens.undistort(&lens.distort(&ideal));
                prop_assert!(back.is_some_and(|b| (b - ideal).norm() < 1e-9));
            }
        }
    }
}
