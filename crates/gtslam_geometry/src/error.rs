//! The error type of this crate.

use std::fmt;

use thiserror::Error;

/// Everything that can go wrong in this crate; every variant is a caller mistake.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// `K` is not an upper-triangular pinhole intrinsic matrix.
    #[error(
        "K must be a finite intrinsic matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] \
         with fx, fy > 0: {reason}"
    )]
    InvalidIntrinsics {
        /// What is wrong.
        reason: String,
    },
    /// `T_RC` is not a rigid transform.
    #[error(
        "T_RC must be a finite 4x4 rigid transform (orthonormal rotation with determinant +1, \
         last row [0, 0, 0, 1]): {reason}"
    )]
    InvalidPose {
        /// What is wrong.
        reason: String,
    },
    /// The camera is not above the floor (`T_RC[2, 3] <= 0`).
    #[error("the camera must be above the floor: T_RC[2, 3] (camera height, m) must be positive, got {height}")]
    CameraBelowFloor {
        /// The camera height `T_RC[2, 3]`, metres.
        height: f64,
    },
    /// A pixel coordinate is NaN or infinite.
    #[error("pixel {index} must be finite, got (u, v) = ({u}, {v})")]
    NonFinitePixel {
        /// Row of the pixel in the input.
        index: usize,
        /// Column coordinate.
        u: f64,
        /// Row coordinate.
        v: f64,
    },
    /// The ray through a pixel does not meet the floor in front of the camera.
    #[error(
        "pixel {index} (u = {u}, v = {v}) does not see the floor: its ray is parallel to the \
         floor or points above the horizon"
    )]
    RayMissesFloor {
        /// Row of the pixel in the input (for a footprint: the corner, 0 to 3).
        index: usize,
        /// Column coordinate.
        u: f64,
        /// Row coordinate.
        v: f64,
    },
    /// An image size of zero.
    #[error("image width and height must be positive, got {width} x {height}")]
    EmptyImage {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// Distortion coefficients that do not form a model.
    #[error("invalid lens distortion: {reason}")]
    InvalidDistortion {
        /// What is wrong.
        reason: String,
    },
    /// The lens distortion cannot be inverted at a pixel (it lies where the model folds over
    /// or outside the image the model maps to).
    #[error(
        "pixel {index} (u = {u}, v = {v}) cannot be undistorted: the distortion model does not \
         map a unique ray there (it folds over); check the coefficients and the image size"
    )]
    NotInvertible {
        /// Row of the pixel in the input.
        index: usize,
        /// Column coordinate.
        u: f64,
        /// Row coordinate.
        v: f64,
    },
    /// A resampling map or image buffer whose size does not match.
    #[error("invalid remap table or buffer: {0}")]
    InvalidMap(String),
    /// A projection mode name other than `"exact"` or `"paper"`.
    #[error("unknown projection mode {0:?}; expected \"exact\" or \"paper\"")]
    UnknownMode(String),
    /// A polygon argument is unusable.
    #[error("{polygon}: {problem}")]
    InvalidPolygon {
        /// Which argument.
        polygon: PolygonName,
        /// What is wrong with it.
        problem: PolygonProblem,
    },
}

/// Names a polygon argument in error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolygonName {
    /// The first argument of a pairwise function, `poly_a`.
    A,
    /// The second argument of a pairwise function, `poly_b`.
    B,
    /// The single polygon of a batched function, `poly`.
    Single,
    /// Polygon `k` of the batch, `polys[k]`.
    Batch(usize),
}

impl fmt::Display for PolygonName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::A => f.write_str("poly_a"),
            Self::B => f.write_str("poly_b"),
            Self::Single => f.write_str("poly"),
            Self::Batch(k) => write!(f, "polys[{k}]"),
        }
    }
}

/// Why a polygon was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum PolygonProblem {
    /// Fewer than three vertices.
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    /// More than [`crate::MAX_POLYGON_VERTICES`] vertices.
    #[error(
        "a polygon may have at most {max} vertices (overlaps take time in proportion to the \
         product of the vertex counts), got {0}",
        max = crate::MAX_POLYGON_VERTICES
    )]
    TooManyVertices(usize),
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {0} is not finite")]
    NonFiniteVertex(usize),
    /// The vertices do not trace a convex polygon's boundary once.
    #[error(
        "the polygon is not convex (or its vertices are not in boundary order); \
         only convex polygons are supported"
    )]
    NotConvex,
    /// Two edges of the polygon cross.
    #[error("the polygon's boundary crosses itself (edges {0} and {1}); it must be simple")]
    SelfIntersecting(usize, usize),
}

impl PolygonProblem {
    /// Attaches the argument name, giving the crate error.
    pub(crate) fn of(self, polygon: PolygonName) -> GeometryError {
        GeometryError::InvalidPolygon {
            polygon,
            problem: self,
        }
    }
}
