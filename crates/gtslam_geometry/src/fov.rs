//! The camera's field of view on the floor: the image rectangle projected to the robot frame.

use nalgebra::Point2;

use crate::error::GeometryError;
use crate::ground::{FloorCamera, ProjectionMode};
use crate::polygon::signed_area;

/// The floor polygon (robot frame, metres) seen by a `width` x `height` image.
///
/// The image corners (0, 0), (W, 0), (W, H), (0, H) (pixel coordinates, as the authors' overlap
/// method uses them) are projected with [`FloorCamera::ground_point`]. The polygon starts at the
/// corner (0, 0) and runs counter-clockwise, so for the nominal down-looking camera, whose
/// projection mirrors the image, the order is (0, 0), (0, H), (W, H), (W, 0).
///
/// Fails with [`GeometryError::EmptyImage`] for a zero size and with
/// [`GeometryError::RayMissesFloor`] (index = corner, in the order above before reordering)
/// when a corner's ray misses the floor in [`ProjectionMode::Exact`].
///
/// # Examples
///
/// ```
/// use gtslam_geometry::{footprint, FloorCamera, ProjectionMode};
/// use nalgebra::{Matrix3, Matrix4};
///
/// let k = Matrix3::new(500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0);
/// let t_rc = Matrix4::new(
///     0.0, 0.0, 1.0, 0.0, //
///     0.0, 1.0, 0.0, 0.0, //
///     -1.0, 0.0, 0.0, 0.5, //
///     0.0, 0.0, 0.0, 1.0,
/// );
/// let camera = FloorCamera::new(&k, &t_rc)?;
/// let corners = footprint(&camera, 640, 480, ProjectionMode::Exact)?;
/// // 0.5 m high, 640 px at f = 500 px: 0.64 m across, 0.48 m along the robot.
/// assert!((corners[0].x - 0.24).abs() < 1e-12 && (corners[0].y - 0.32).abs() < 1e-12);
/// # Ok::<(), gtslam_geometry::GeometryError>(())
/// ```
pub fn footprint(
    camera: &FloorCamera,
    width: u32,
    height: u32,
    mode: ProjectionMode,
) -> Result<[Point2<f64>; 4], GeometryError> {
    if width == 0 || height == 0 {
        return Err(GeometryError::EmptyImage { width, height });
    }
    let (w, h) = (f64::from(width), f64::from(height));
    let corners = [
        Point2::new(0.0, 0.0),
        Point2::new(w, 0.0),
        Point2::new(w, h),
        Point2::new(0.0, h),
    ];
    let floor = camera.ground_points(&corners, mode)?;
    let [a, b, c, d] = [floor[0], floor[1], floor[2], floor[3]];
    Ok(if signed_area(&floor) < 0.0 {
        [a, d, c, b]
    } else {
        [a, b, c, d]
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Matrix4};

    use super::*;

    fn camera(t_rc: &Matrix4<f64>) -> Result<FloorCamera, GeometryError> {
        let k = Matrix3::new(800.0, 0.0, 633.0, 0.0, 800.0, 355.5, 0.0, 0.0, 1.0);
        FloorCamera::new(&k, t_rc)
    }

    fn nominal() -> Matrix4<f64> {
        Matrix4::new(
            0.0, 0.0, 1.0, 0.1, //
            0.0, 1.0, 0.0, -0.2, //
            -1.0, 0.0, 0.0, 0.72, //
            0.0, 0.0, 0.0, 1.0,
        )
    }

    #[test]
    fn nominal_footprint_is_ccw_rectangle() -> Result<(), GeometryError> {
        let corners = footprint(&camera(&nominal())?, 1266, 711, ProjectionMode::Exact)?;
        assert!(signed_area(&corners) > 0.0);
        let expected = 0.72 * 1266.0 / 800.0 * 0.72 * 711.0 / 800.0;
        assert!((signed_area(&corners) - expected).abs() < 1e-12);
        // Corner (0, 0) is front-left of the robot, corner (0, H) behind it.
        assert!(corners[0].x > 0.1 && corners[0].y > -0.2);
        assert!(corners[1].x < 0.1 && corners[1].y > -0.2);
        Ok(())
    }

    #[test]
    fn upward_paper_camera_needs_no_reordering() -> Result<(), GeometryError> {
        // Only the paper model maps a camera looking up; its projection is not mirrored.
        let up = Matrix4::new(
            0.0, 0.0, -1.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            1.0, 0.0, 0.0, 0.72, //
            0.0, 0.0, 0.0, 1.0,
        );
        let cam = camera(&up)?;
        let corners = footprint(&cam, 1266, 711, ProjectionMode::Paper)?;
        let floor = cam.ground_points(&[Point2::new(1266.0, 0.0)], ProjectionMode::Paper)?;
        assert!(signed_area(&corners) > 0.0);
        assert_eq!(corners[1], floor[0]);
        assert!(footprint(&cam, 1266, 711, ProjectionMode::Exact).is_err());
        Ok(())
    }

    #[test]
    fn empty_image_and_horizon_are_refused() -> Result<(), GeometryError> {
        let cam = camera(&nominal())?;
        assert_eq!(
            footprint(&cam, 0, 10, ProjectionMode::Exact),
            Err(GeometryError::EmptyImage {
                width: 0,
                height: 10
            })
        );
        // Pitched only 20° down: the top of the image looks above the horizon.
        let (s, c) = 0.35_f64.sin_cos();
        let shallow = Matrix4::new(
            c, 0.0, s, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            -s, 0.0, c, 0.72, //
            0.0, 0.0, 0.0, 1.0,
        );
        let err = footprint(&camera(&shallow)?, 1266, 711, ProjectionMode::Exact);
        assert!(matches!(
            err,
            Err(GeometryError::RayMissesFloor { index: 0, .. })
        ));
        Ok(())
    }
}
