//! Projection of image pixels onto the floor plane (docs/method.md §1.3 and §2).
//!
//! Frames: the robot frame R has its origin on the floor (z = 0) and z up; the camera body frame
//! C has x along the optical axis (the dataset's `camera_pose.txt` convention); the optical frame
//! O has x right, y down and z along the optical axis, and relates to C by [`R_CO`].

use std::str::FromStr;

use nalgebra::{Matrix3, Matrix4, Point2, Vector2, Vector3};

use crate::error::GeometryError;

/// Axes of the optical frame O expressed in the camera body frame C (columns: O's x, y, z).
pub const R_CO: Matrix3<f64> = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);

/// Tolerance on `RᵀR − I` and `det R − 1` when checking that `T_RC` is rigid.
///
/// Loose enough for rotations printed with six decimals, as the dataset files are (rounding
/// them perturbs `RᵀR` by up to about 1.7e-6), tight enough to refuse a scaled or sheared matrix.
pub const RIGID_TOLERANCE: f64 = 1e-5;

/// How a pixel is mapped to the floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProjectionMode {
    /// Exact intersection of the pixel's ray with the floor plane z = 0.
    #[default]
    Exact,
    /// The authors' approximation: depth along the optical axis equals the camera height.
    /// Exact only for a camera looking straight down (docs/method.md §2).
    Paper,
}

impl FromStr for ProjectionMode {
    type Err = GeometryError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "exact" => Ok(Self::Exact),
            "paper" => Ok(Self::Paper),
            other => Err(GeometryError::UnknownMode(other.to_owned())),
        }
    }
}

/// A pinhole camera's intrinsics `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    fx: f64,
    fy: f64,
    skew: f64,
    cx: f64,
    cy: f64,
}

impl Intrinsics {
    /// Checks `k`: finite, `fx, fy > 0`, `K[1, 0] = 0` and last row `(0, 0, 1)`.
    pub fn new(k: &Matrix3<f64>) -> Result<Self, GeometryError> {
        let bad_k = |reason: &str| GeometryError::InvalidIntrinsics {
            reason: reason.to_owned(),
        };
        if k.iter().any(|v| !v.is_finite()) {
            return Err(bad_k("it contains NaN or infinite values"));
        }
        if k.row(2) != Matrix3::identity().row(2) {
            return Err(bad_k("the last row must be (0, 0, 1)"));
        }
        if k[(1, 0)] != 0.0 {
            return Err(bad_k("K[1, 0] must be 0"));
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(bad_k(
                "the focal lengths fx = K[0, 0] and fy = K[1, 1] must be positive",
            ));
        }
        Ok(Self {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            skew: k[(0, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
        })
    }

    /// The skew `K[0, 1]`.
    pub fn skew(&self) -> f64 {
        self.skew
    }

    /// `K⁻¹ [u, v, 1]` without its last component: the pixel on the normalised image plane.
    pub fn normalized(&self, pixel: &Point2<f64>) -> Vector2<f64> {
        let y = (pixel.y - self.cy) / self.fy;
        let x = (pixel.x - self.cx - self.skew * y) / self.fx;
        Vector2::new(x, y)
    }

    /// The pixel of the normalised image point `n`: `K [n.x, n.y, 1]`.
    pub fn pixel(&self, n: &Vector2<f64>) -> Point2<f64> {
        Point2::new(
            self.fx * n.x + self.skew * n.y + self.cx,
            self.fy * n.y + self.cy,
        )
    }
}

/// A calibrated pinhole camera mounted on the robot, looking at the floor.
///
/// # Examples
///
/// The nominal down-looking camera of the dataset (docs/method.md §1.3), 0.25 m above the floor:
///
/// ```
/// use gtslam_geometry::{FloorCamera, ProjectionMode};
/// use nalgebra::{Matrix3, Matrix4, Point2};
///
/// let k = Matrix3::new(50.0, 0.0, 400.0, 0.0, 50.0, 300.0, 0.0, 0.0, 1.0);
/// let t_rc = Matrix4::new(
///     0.0, 0.0, 1.0, 0.0, //
///     0.0, 1.0, 0.0, 0.0, //
///     -1.0, 0.0, 0.0, 0.25, //
///     0.0, 0.0, 0.0, 1.0,
/// );
/// let camera = FloorCamera::new(&k, &t_rc)?;
/// let p = camera.ground_point(&Point2::new(400.8, 40.8), ProjectionMode::Paper).unwrap();
/// assert!((p.x - 1.296).abs() < 1e-12 && (p.y + 0.004).abs() < 1e-12);
/// # Ok::<(), gtslam_geometry::GeometryError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FloorCamera {
    intrinsics: Intrinsics,
    /// `R_RC · R_CO`: optical-frame directions to robot-frame directions.
    robot_from_optical: Matrix3<f64>,
    /// Camera centre in the robot frame, metres.
    position: Vector3<f64>,
}

impl FloorCamera {
    /// Checks `k` (intrinsics, pixels) and `t_rc` (camera body frame to robot frame, metres).
    ///
    /// `k` must be finite with `fx, fy > 0` and last row `(0, 0, 1)`; `t_rc` must be finite and
    /// rigid within [`RIGID_TOLERANCE`], with last row `(0, 0, 0, 1)` and the camera above the
    /// floor (`t_rc[(2, 3)] > 0`).
    pub fn new(k: &Matrix3<f64>, t_rc: &Matrix4<f64>) -> Result<Self, GeometryError> {
        let intrinsics = Intrinsics::new(k)?;
        let bad_pose = |reason: String| GeometryError::InvalidPose { reason };
        if t_rc.iter().any(|v| !v.is_finite()) {
            return Err(bad_pose("it contains NaN or infinite values".to_owned()));
        }
        if t_rc.row(3) != Matrix4::identity().row(3) {
            return Err(bad_pose(format!("the last row is {}", t_rc.row(3))));
        }
        let r_rc: Matrix3<f64> = t_rc.fixed_view::<3, 3>(0, 0).into_owned();
        let orthogonality = (r_rc.transpose() * r_rc - Matrix3::identity()).amax();
        if orthogonality > RIGID_TOLERANCE {
            return Err(bad_pose(format!(
                "the rotation is not orthonormal (max |RᵀR − I| = {orthogonality:.3e})"
            )));
        }
        let det = r_rc.determinant();
        if (det - 1.0).abs() > RIGID_TOLERANCE {
            return Err(bad_pose(format!(
                "the rotation has determinant {det}, expected +1"
            )));
        }
        let position: Vector3<f64> = t_rc.fixed_view::<3, 1>(0, 3).into_owned();
        if position.z <= 0.0 {
            return Err(GeometryError::CameraBelowFloor { height: position.z });
        }
        Ok(Self {
            intrinsics,
            robot_from_optical: r_rc * R_CO,
            position,
        })
    }

    /// Camera height above the floor, metres.
    pub fn height(&self) -> f64 {
        self.position.z
    }

    /// Robot-frame direction `R_RC · R_CO · K⁻¹ [u, v, 1]` of the ray through `pixel`
    /// (not normalised: its component along the optical axis is 1).
    pub fn ray(&self, pixel: &Point2<f64>) -> Vector3<f64> {
        let n = self.intrinsics.normalized(pixel);
        self.robot_from_optical * Vector3::new(n.x, n.y, 1.0)
    }

    /// The floor point, robot frame (metres), seen at `pixel` = (u, v).
    ///
    /// [`ProjectionMode::Exact`]: `p = t + λ d` with `d` the [`ray`](Self::ray) and
    /// `λ = −t_z / d_z`; `None` unless `λ > 0` (the ray meets the floor in front of the camera).
    /// [`ProjectionMode::Paper`]: `p = t + t_z d`, the authors' model, which maps every pixel.
    /// `None` as well for a non-finite pixel or result.
    pub fn ground_point(&self, pixel: &Point2<f64>, mode: ProjectionMode) -> Option<Point2<f64>> {
        let ray = self.ray(pixel);
        let scale = match mode {
            ProjectionMode::Exact if ray.z < 0.0 => -self.position.z / ray.z,
            ProjectionMode::Exact => return None,
            ProjectionMode::Paper => self.position.z,
        };
        let p = self.position + ray * scale;
        (p.x.is_finite() && p.y.is_finite()).then(|| Point2::new(p.x, p.y))
    }

    /// [`ground_point`](Self::ground_point) of every pixel, or the error naming the first pixel
    /// that is not finite or does not see the floor.
    pub fn ground_points(
        &self,
        pixels: &[Point2<f64>],
        mode: ProjectionMode,
    ) -> Result<Vec<Point2<f64>>, GeometryError> {
        pixels
            .iter()
            .enumerate()
            .map(|(index, pixel)| {
                let (u, v) = (pixel.x, pixel.y);
                if !(u.is_finite() && v.is_finite()) {
                    return Err(GeometryError::NonFinitePixel { index, u, v });
                }
                self.ground_point(pixel, mode)
                    .ok_or(GeometryError::RayMissesFloor { index, u, v })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k_test() -> Matrix3<f64> {
        Matrix3::new(50.0, 0.0, 400.0, 0.0, 50.0, 300.0, 0.0, 0.0, 1.0)
    }

    /// `T_RC` with rotation `Ry(pitch)` at height `h`.
    fn t_pitch(pitch: f64, h: f64) -> Matrix4<f64> {
        let (s, c) = pitch.sin_cos();
        Matrix4::new(
            c, 0.0, s, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            -s, 0.0, c, h, //
            0.0, 0.0, 0.0, 1.0,
        )
    }

    fn nominal() -> Result<FloorCamera, GeometryError> {
        FloorCamera::new(&k_test(), &t_pitch(std::f64::consts::FRAC_PI_2, 0.25))
    }

    #[test]
    fn gts_unit_test_point() -> Result<(), GeometryError> {
        let camera = nominal()?;
        for mode in [ProjectionMode::Paper, ProjectionMode::Exact] {
            let p = camera.ground_point(&Point2::new(400.8, 40.8), mode);
            let p = p.ok_or(GeometryError::UnknownMode("no point".into()))?;
            assert!((p.x - 1.296).abs() < 1e-12, "{mode:?}: {p}");
            assert!((p.y + 0.004).abs() < 1e-12, "{mode:?}: {p}");
        }
        Ok(())
    }

    #[test]
    fn nominal_camera_signs() -> Result<(), GeometryError> {
        let camera = nominal()?;
        let centre = camera.ground_points(&[Point2::new(400.0, 300.0)], ProjectionMode::Exact)?;
        assert!(centre[0].coords.norm() < 1e-15);
        let up = camera.ground_points(&[Point2::new(400.0, 200.0)], ProjectionMode::Exact)?;
        assert!(up[0].x > 0.0 && up[0].y.abs() < 1e-15);
        let right = camera.ground_points(&[Point2::new(500.0, 300.0)], ProjectionMode::Exact)?;
        assert!(right[0].y < 0.0 && right[0].x.abs() < 1e-15);
        Ok(())
    }

    #[test]
    fn tilted_camera_modes_differ_and_exact_lies_on_ray() -> Result<(), GeometryError> {
        let camera = FloorCamera::new(&k_test(), &t_pitch(1.2, 0.7))?;
        let pixel = Point2::new(350.0, 260.0);
        let exact = camera.ground_point(&pixel, ProjectionMode::Exact);
        let paper = camera.ground_point(&pixel, ProjectionMode::Paper);
        let (exact, paper) = exact
            .zip(paper)
            .ok_or(GeometryError::UnknownMode("none".into()))?;
        assert!((exact - paper).norm() > 1e-3);
        // The floor point, camera centre and ray are collinear.
        let to_point = Vector3::new(exact.x, exact.y, 0.0) - camera.position;
        assert!(to_point.cross(&camera.ray(&pixel)).norm() < 1e-12);
        Ok(())
    }

    #[test]
    fn ray_above_horizon_is_refused() -> Result<(), GeometryError> {
        // Pitch 30°: pixels far above the centre look above the horizon.
        let camera = FloorCamera::new(&k_test(), &t_pitch(0.5, 0.7))?;
        let pixels = [Point2::new(400.0, 300.0), Point2::new(400.0, 0.0)];
        let err = camera.ground_points(&pixels, ProjectionMode::Exact);
        assert_eq!(
            err,
            Err(GeometryError::RayMissesFloor {
                index: 1,
                u: 400.0,
                v: 0.0
            })
        );
        assert!(camera.ground_points(&pixels, ProjectionMode::Paper).is_ok());
        Ok(())
    }

    #[test]
    fn non_finite_pixel_is_named() -> Result<(), GeometryError> {
        let pixels = [Point2::new(1.0, 2.0), Point2::new(f64::NAN, 2.0)];
        let err = nominal()?.ground_points(&pixels, ProjectionMode::Exact);
        assert!(matches!(
            err,
            Err(GeometryError::NonFinitePixel { index: 1, .. })
        ));
        Ok(())
    }

    #[test]
    fn invalid_cameras_are_refused() {
        let t = t_pitch(1.5, 0.3);
        let mut k = k_test();
        k[(1, 1)] = 0.0;
        assert!(matches!(
            FloorCamera::new(&k, &t),
            Err(GeometryError::InvalidIntrinsics { .. })
        ));
        let mut k = k_test();
        k[(2, 0)] = 1e-3;
        assert!(FloorCamera::new(&k, &t).is_err());
        assert!(FloorCamera::new(&k_test(), &(t * 1.01)).is_err());
        let mut mirrored = t;
        mirrored.set_column(1, &(-t.column(1)));
        assert!(matches!(
            FloorCamera::new(&k_test(), &mirrored),
            Err(GeometryError::InvalidPose { .. })
        ));
        let mut sheared = t;
        sheared[(0, 1)] = 1e-3;
        assert!(FloorCamera::new(&k_test(), &sheared).is_err());
        assert_eq!(
            FloorCamera::new(&k_test(), &t_pitch(1.5, -0.1)),
            Err(GeometryError::CameraBelowFloor { height: -0.1 })
        );
        let mut nan = t;
        nan[(0, 3)] = f64::NAN;
        assert!(FloorCamera::new(&k_test(), &nan).is_err());
    }

    #[test]
    fn modes_parse() {
        assert_eq!("exact".parse(), Ok(ProjectionMode::Exact));
        assert_eq!("paper".parse(), Ok(ProjectionMode::Paper));
        assert!("Exact".parse::<ProjectionMode>().is_err());
    }
}
