//! Floor geometry for ground-texture SLAM: pixels projected onto the floor plane, the camera's
//! field-of-view footprint, the overlap area of convex polygons, and the resampling of a lens's
//! image to its ideal pinhole image.
//!
//! Points are [`nalgebra::Point2`] in metres in the robot frame (origin on the floor, x forward,
//! y left, z up); cameras follow the dataset convention of docs/method.md §1.3 ([`FloorCamera`]).
//!
//! ```
//! use gtslam_geometry::{footprint, overlap_area, FloorCamera, ProjectionMode};
//! use nalgebra::{Matrix3, Matrix4};
//!
//! let k = Matrix3::new(800.0, 0.0, 633.0, 0.0, 800.0, 355.5, 0.0, 0.0, 1.0);
//! let t_rc = Matrix4::new(
//!     0.0, 0.0, 1.0, 0.0, //
//!     0.0, 1.0, 0.0, 0.0, //
//!     -1.0, 0.0, 0.0, 0.72, //
//!     0.0, 0.0, 0.0, 1.0,
//! );
//! let camera = FloorCamera::new(&k, &t_rc)?;
//! let fov = footprint(&camera, 1266, 711, ProjectionMode::Exact)?;
//! let area = overlap_area(&fov, &fov)?;
//! assert!((area - 0.72 * 1266.0 / 800.0 * 0.72 * 711.0 / 800.0).abs() < 1e-12);
//! # Ok::<(), gtslam_geometry::GeometryError>(())
//! ```
// `deny`, not `forbid`: the one `unsafe` is calling the AVX2 resampling once the CPU was checked
// to have AVX2 (remap.rs); the kernel itself is safe code.
#![deny(unsafe_code)]
#![warn(missing_docs)]

mod error;
mod fov;
mod ground;
mod lens;
mod polygon;
mod remap;

pub use error::{GeometryError, PolygonName, PolygonProblem};
pub use fov::footprint;
pub use ground::{FloorCamera, Intrinsics, ProjectionMode, RIGID_TOLERANCE, R_CO};
pub use lens::{Distortion, Lens, LensModel, UNDISTORT_TOLERANCE};
pub use polygon::{
    intersect_convex_polygons, overlap_area, overlap_areas, simple_overlap_area, LENGTH_TOLERANCE,
    MAX_POLYGON_VERTICES,
};
pub use remap::{RemapTable, REMAP_FRACTION_STEPS};
