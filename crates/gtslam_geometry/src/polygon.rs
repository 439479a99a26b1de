//! Convex polygons on the floor: validation, intersection and overlap area.
//!
//! Polygons are vertex slices in boundary order, clockwise or counter-clockwise. The
//! intersection clips one polygon by the half-planes of the other's edges (Sutherland–Hodgman)
//! with the crossing point computed from the same signed distances as the inside test, so a
//! vertex on or within rounding of an edge never loses its crossing: shared edges, shared
//! vertices, nesting, identical and touching polygons all come out right. (parry2d 0.25's
//! `convex_polygons_intersection_points` doubles the area of identical polygons and misses
//! pieces when a vertex lies on the other polygon's edge line; its `clip_halfspace_polygon`
//! drops a vertex that rounding puts just outside an edge together with its crossing.)

use nalgebra::{Point2, Vector2};

use crate::error::{GeometryError, PolygonName, PolygonProblem};

/// Length tolerance relative to a polygon's size: shorter edges count as repeated vertices,
/// and a polygon whose vertices all lie this close to one line is degenerate (zero area).
pub const LENGTH_TOLERANCE: f64 = 1e-9;

/// Sine of the largest turn at a vertex that counts as straight (a collinear vertex).
const ANGLE_TOLERANCE: f64 = 1e-10;

/// Most vertices a polygon may have. Clipping takes time in proportion to the product of the
/// two polygons' vertex counts, so this bounds one overlap at about a millisecond; a field of
/// view footprint has 4.
pub const MAX_POLYGON_VERTICES: usize = 1024;

/// Signed area by the shoelace formula, positive for counter-clockwise vertices; 0 for fewer
/// than three.
pub(crate) fn signed_area(vertices: &[Point2<f64>]) -> f64 {
    let Some(&origin) = vertices.first() else {
        return 0.0;
    };
    let twice: f64 = vertices
        .windows(2)
        .skip(1)
        .map(|w| (w[0] - origin).perp(&(w[1] - origin)))
        .sum();
    0.5 * twice
}

/// Checks a polygon's vertex count (3 to [`MAX_POLYGON_VERTICES`]) and that every vertex is
/// finite.
fn check_vertices(vertices: &[Point2<f64>]) -> Result<(), PolygonProblem> {
    let n = vertices.len();
    if n < 3 {
        return Err(PolygonProblem::TooFewVertices(n));
    }
    if n > MAX_POLYGON_VERTICES {
        return Err(PolygonProblem::TooManyVertices(n));
    }
    match vertices
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        Some(i) => Err(PolygonProblem::NonFiniteVertex(i)),
        None => Ok(()),
    }
}

/// A validated convex polygon, borrowed.
#[derive(Debug, Clone, Copy)]
struct Convex<'a> {
    vertices: &'a [Point2<f64>],
    /// +1 counter-clockwise, -1 clockwise, 0 degenerate (all vertices on one line).
    orientation: f64,
    /// Edges no longer than this are repeated vertices (their direction means nothing).
    tolerance: f64,
    min: Point2<f64>,
    max: Point2<f64>,
}

impl<'a> Convex<'a> {
    /// Checks that `vertices` trace the boundary of a convex polygon once, in either direction.
    ///
    /// Repeated vertices and collinear vertices on an edge are allowed; so is a polygon whose
    /// vertices all lie on one line (its area is zero).
    fn new(vertices: &'a [Point2<f64>]) -> Result<Self, PolygonProblem> {
        check_vertices(vertices)?;
        let (min, max) = vertices
            .iter()
            .fold((vertices[0], vertices[0]), |(lo, hi), p| {
                (lo.inf(p), hi.sup(p))
            });
        let tolerance = LENGTH_TOLERANCE * (max - min).amax();
        let mut polygon = Self {
            vertices,
            orientation: 0.0,
            tolerance,
            min,
            max,
        };
        if !polygon.is_collinear(tolerance) {
            // What rounding a coordinate of this size may move a vertex by.
            let precision = 8.0 * f64::EPSILON * min.coords.amax().max(max.coords.amax());
            polygon.orientation = turning_direction(vertices, tolerance, precision)?;
        }
        Ok(polygon)
    }

    /// Whether every vertex lies within `tolerance` of the line through vertex 0 and the
    /// vertex farthest from it.
    fn is_collinear(&self, tolerance: f64) -> bool {
        let origin = self.vertices[0];
        let axis = self
            .vertices
            .iter()
            .map(|p| p - origin)
            .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .unwrap_or_else(Vector2::zeros);
        let limit = tolerance * axis.norm();
        self.vertices
            .iter()
            .all(|p| axis.perp(&(p - origin)).abs() <= limit)
    }

    /// Whether the bounding boxes overlap with positive area.
    fn boxes_overlap(&self, other: &Convex<'_>) -> bool {
        self.min.x < other.max.x
            && other.min.x < self.max.x
            && self.min.y < other.max.y
            && other.min.y < self.max.y
    }
}

/// +1 if a non-collinear polygon turns left at every vertex and winds once, -1 if it turns
/// right, else [`PolygonProblem::NotConvex`]. Edges shorter than `tolerance` are skipped; a
/// turn counts as straight within [`ANGLE_TOLERANCE`] plus what moving each vertex by
/// `precision` (the coordinates' rounding) can turn its edges by: a short edge of a polygon far
/// from the origin points in a direction known only so well (a rectangle with a vertex doubled
/// 2e-7 apart, rotated by 0.5 rad around a point 2 m away, turned the wrong way by 1e-9).
fn turning_direction(
    vertices: &[Point2<f64>],
    tolerance: f64,
    precision: f64,
) -> Result<f64, PolygonProblem> {
    let n = vertices.len();
    let edges = (0..n)
        .map(|i| vertices[(i + 1) % n] - vertices[i])
        .filter(|e| e.norm() > tolerance);
    let (mut left, mut right, mut reversal) = (false, false, false);
    // Sign changes of the edges' y components, cyclically: 2 for a polygon that winds once.
    let mut crossings = 0;
    let (mut first, mut previous): (Option<Vector2<f64>>, Option<Vector2<f64>>) = (None, None);
    let (mut first_sign, mut last_sign) = (0_i8, 0_i8);
    let mut turn = |a: &Vector2<f64>, b: &Vector2<f64>| {
        let sine = a.perp(b) / (a.norm() * b.norm());
        let straight = ANGLE_TOLERANCE + precision * (1.0 / a.norm() + 1.0 / b.norm());
        if sine > straight {
            left = true;
        } else if sine < -straight {
            right = true;
        } else if a.dot(b) < 0.0 {
            reversal = true;
        }
    };
    for edge in edges {
        match previous {
            Some(p) => turn(&p, &edge),
            None => first = Some(edge),
        }
        previous = Some(edge);
        if edge.y.abs() > ANGLE_TOLERANCE * edge.norm() + precision {
            let sign = if edge.y > 0.0 { 1 } else { -1 };
            if last_sign != 0 && sign != last_sign {
                crossings += 1;
            }
            if first_sign == 0 {
                first_sign = sign;
            }
            last_sign = sign;
        }
    }
    if let (Some(p), Some(f)) = (previous, first) {
        turn(&p, &f);
    }
    if first_sign != last_sign {
        crossings += 1;
    }
    match (left, right, reversal, crossings) {
        (true, false, false, 2) => Ok(1.0),
        (false, true, false, 2) => Ok(-1.0),
        _ => Err(PolygonProblem::NotConvex),
    }
}

/// Reusable vertex buffers for [`clip`].
#[derive(Debug, Default)]
struct Workspace {
    out: Vec<Point2<f64>>,
    scratch: Vec<Point2<f64>>,
}

/// Clips `subject` to the half-planes of the non-degenerate convex `clipper`; the result, in
/// `work.out`, keeps the subject's orientation and may hold repeated or collinear vertices.
fn clip(clipper: &Convex<'_>, subject: &[Point2<f64>], work: &mut Workspace) {
    let Workspace { out, scratch } = work;
    out.clear();
    out.extend_from_slice(subject);
    let n = clipper.vertices.len();
    for i in 0..n {
        let Some(&last) = out.last() else {
            return;
        };
        let start = clipper.vertices[i];
        let edge = clipper.vertices[(i + 1) % n] - start;
        if edge.norm() <= clipper.tolerance {
            // A repeated vertex: the validation skipped this edge, and its direction (rounding
            // noise) would clip by an arbitrary half-plane.
            continue;
        }
        // Positive inside (left of a counter-clockwise edge).
        let side = |p: &Point2<f64>| clipper.orientation * edge.perp(&(p - start));
        scratch.clear();
        let (mut p, mut dp) = (last, side(&last));
        for &q in out.iter() {
            let dq = side(&q);
            if (dp > 0.0 && dq < 0.0) || (dp < 0.0 && dq > 0.0) {
                scratch.push(p + (q - p) * (dp / (dp - dq)));
            }
            if dq >= 0.0 {
                scratch.push(q);
            }
            (p, dp) = (q, dq);
        }
        std::mem::swap(out, scratch);
    }
}

/// The intersection of two checked polygons, in `b`'s orientation; empty without clipping when
/// a polygon is degenerate or the bounding boxes do not overlap.
fn intersect<'w>(a: &Convex<'_>, b: &Convex<'_>, work: &'w mut Workspace) -> &'w [Point2<f64>] {
    if a.orientation == 0.0 || b.orientation == 0.0 || !a.boxes_overlap(b) {
        work.out.clear();
    } else {
        clip(a, b.vertices, work);
    }
    &work.out
}

/// Overlap area of two checked polygons.
fn overlap(a: &Convex<'_>, b: &Convex<'_>, work: &mut Workspace) -> f64 {
    signed_area(intersect(a, b, work)).abs()
}

/// The intersection of two convex polygons, counter-clockwise.
///
/// Both polygons are given in boundary order, either orientation. The result is empty when the
/// polygons' bounding boxes are disjoint or a polygon is degenerate; when the polygons only
/// touch it may be a zero-area chain of points on the shared boundary. It may repeat vertices.
///
/// # Examples
///
/// ```
/// use gtslam_geometry::intersect_convex_polygons;
/// use nalgebra::Point2;
///
/// let square = |x: f64, y: f64| {
///     [(x, y), (x + 1.0, y), (x + 1.0, y + 1.0), (x, y + 1.0)].map(|(u, v)| Point2::new(u, v))
/// };
/// let corner = intersect_convex_polygons(&square(0.0, 0.0), &square(0.5, 0.5))?;
/// assert!(corner.contains(&Point2::new(1.0, 1.0)) && corner.contains(&Point2::new(0.5, 0.5)));
/// # Ok::<(), gtslam_geometry::GeometryError>(())
/// ```
pub fn intersect_convex_polygons(
    poly_a: &[Point2<f64>],
    poly_b: &[Point2<f64>],
) -> Result<Vec<Point2<f64>>, GeometryError> {
    let a = Convex::new(poly_a).map_err(|p| p.of(PolygonName::A))?;
    let b = Convex::new(poly_b).map_err(|p| p.of(PolygonName::B))?;
    let mut work = Workspace::default();
    let mut vertices = intersect(&a, &b, &mut work).to_vec();
    if b.orientation < 0.0 {
        vertices.reverse();
    }
    Ok(vertices)
}

/// Area of the intersection of two convex polygons, in the square of the input unit.
///
/// Either orientation; 0.0 when the polygons are disjoint or only touch, or when one is
/// degenerate (all its vertices on one line). Fails with [`GeometryError::InvalidPolygon`]
/// for fewer than three or more than [`MAX_POLYGON_VERTICES`] vertices, non-finite
/// coordinates or a non-convex polygon.
///
/// # Examples
///
/// ```
/// use gtslam_geometry::overlap_area;
/// use nalgebra::Point2;
///
/// let a = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)].map(|(x, y)| Point2::new(x, y));
/// let b = [(1.0, 0.0), (1.0, 1.0), (3.0, 1.0), (3.0, 0.0)].map(|(x, y)| Point2::new(x, y));
/// assert_eq!(overlap_area(&a, &b)?, 1.0);
/// # Ok::<(), gtslam_geometry::GeometryError>(())
/// ```
pub fn overlap_area(poly_a: &[Point2<f64>], poly_b: &[Point2<f64>]) -> Result<f64, GeometryError> {
    let a = Convex::new(poly_a).map_err(|p| p.of(PolygonName::A))?;
    let b = Convex::new(poly_b).map_err(|p| p.of(PolygonName::B))?;
    Ok(overlap(&a, &b, &mut Workspace::default()))
}

/// [`overlap_area`] of `poly` with each of `polys`, rejecting by bounding box before clipping.
///
/// Fails on the first invalid polygon, naming it (`poly` or `polys[k]`).
pub fn overlap_areas<P: AsRef<[Point2<f64>]>>(
    poly: &[Point2<f64>],
    polys: &[P],
) -> Result<Vec<f64>, GeometryError> {
    let a = Convex::new(poly).map_err(|p| p.of(PolygonName::Single))?;
    let mut work = Workspace::default();
    polys
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let b = Convex::new(b.as_ref()).map_err(|p| p.of(PolygonName::Batch(k)))?;
            Ok(overlap(&a, &b, &mut work))
        })
        .collect()
}

/// Checks that `vertices` (finite, 3 to [`MAX_POLYGON_VERTICES`]) trace a simple polygon: no
/// two non-adjacent edges cross or touch (a repeated vertex counts as touching).
fn check_simple(vertices: &[Point2<f64>]) -> Result<(), PolygonProblem> {
    check_vertices(vertices)?;
    let n = vertices.len();
    let edge = |i: usize| (vertices[i], vertices[(i + 1) % n]);
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through vertex 0
            }
            if segments_meet(edge(i), edge(j)) {
                return Err(PolygonProblem::SelfIntersecting(i, j));
            }
        }
    }
    Ok(())
}

/// Whether two closed segments share a point.
fn segments_meet(a: (Point2<f64>, Point2<f64>), b: (Point2<f64>, Point2<f64>)) -> bool {
    let side = |p: Point2<f64>, q: Point2<f64>, r: Point2<f64>| (q - p).perp(&(r - p));
    let within = |p: Point2<f64>, q: Point2<f64>, r: Point2<f64>| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    let (d1, d2) = (side(b.0, b.1, a.0), side(b.0, b.1, a.1));
    let (d3, d4) = (side(a.0, a.1, b.0), side(a.0, a.1, b.1));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && within(b.0, b.1, a.0))
        || (d2 == 0.0 && within(b.0, b.1, a.1))
        || (d3 == 0.0 && within(a.0, a.1, b.0))
        || (d4 == 0.0 && within(a.0, a.1, b.1))
}

/// The fan triangles `(v0, vi, vi+1)` of a simple polygon with the sign that makes their sum the
/// polygon's indicator function (the winding number): the triangle's orientation relative to the
/// polygon's.
fn signed_fan(vertices: &[Point2<f64>]) -> Vec<([Point2<f64>; 3], f64)> {
    let orientation = signed_area(vertices).signum();
    let apex = vertices[0];
    vertices
        .windows(2)
        .skip(1)
        .filter_map(|w| {
            let triangle = [apex, w[0], w[1]];
            let sign = signed_area(&triangle).signum() * orientation;
            (sign != 0.0).then_some((triangle, sign))
        })
        .collect()
}

/// Area of the intersection of two simple polygons (convex or not), in the square of the input
/// unit.
///
/// Each polygon's indicator function is the signed sum of its fan triangles, so the overlap is
/// `Σᵢ Σⱼ sᵢ sⱼ |Tᵢ ∩ Tⱼ|` over pairs of triangles (convex clipping, bounding boxes first): exact
/// for any simple polygon, at a cost in proportion to the product of the vertex counts. Either
/// orientation. Fails with [`GeometryError::InvalidPolygon`] for fewer than three or more than
/// [`MAX_POLYGON_VERTICES`] vertices, non-finite coordinates or a boundary that crosses or
/// touches itself.
///
/// # Examples
///
/// ```
/// use gtslam_geometry::simple_overlap_area;
/// use nalgebra::Point2;
///
/// // An L of three unit squares, and the unit square at its missing corner shifted by half.
/// let l = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
///     .map(|(x, y)| Point2::new(x, y));
/// let square = [(0.5, 0.5), (1.5, 0.5), (1.5, 1.5), (0.5, 1.5)].map(|(x, y)| Point2::new(x, y));
/// assert!((simple_overlap_area(&l, &square)? - 0.75).abs() < 1e-12);
/// # Ok::<(), gtslam_geometry::GeometryError>(())
/// ```
pub fn simple_overlap_area(
    poly_a: &[Point2<f64>],
    poly_b: &[Point2<f64>],
) -> Result<f64, GeometryError> {
    check_simple(poly_a).map_err(|p| p.of(PolygonName::A))?;
    check_simple(poly_b).map_err(|p| p.of(PolygonName::B))?;
    let (fan_a, fan_b) = (signed_fan(poly_a), signed_fan(poly_b));
    let mut work = Workspace::default();
    let mut total = 0.0;
    for (ta, sa) in &fan_a {
        // A triangle is convex (or degenerate, which the fan dropped): it always validates.
        let Ok(a) = Convex::new(ta) else { continue };
        for (tb, sb) in &fan_b {
            let Ok(b) = Convex::new(tb) else { continue };
            total += sa * sb * overlap(&a, &b, &mut work);
        }
    }
    Ok(total.max(0.0))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact results on exactly representable inputs are the point
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<Point2<f64>> {
        v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    fn square(x: f64, y: f64, size: f64) -> Vec<Point2<f64>> {
        pts(&[(x, y), (x + size, y), (x + size, y + size), (x, y + size)])
    }

    fn reversed(v: &[Point2<f64>]) -> Vec<Point2<f64>> {
        v.iter().rev().copied().collect()
    }

    fn check(a: &[Point2<f64>], b: &[Point2<f64>], expected: f64) -> Result<(), GeometryError> {
        for (a, b) in [(a, b), (b, a)] {
            for a in [a.to_vec(), reversed(a)] {
                for b in [b.to_vec(), reversed(b)] {
                    let got = overlap_area(&a, &b)?;
                    assert!(
                        (got - expected).abs() < 1e-12,
                        "{got} != {expected}: {a:?} {b:?}"
                    );
                }
            }
        }
        Ok(())
    }

    #[test]
    fn signed_area_orientation() {
        let s = square(1.0, 2.0, 3.0);
        assert_eq!(signed_area(&s), 9.0);
        assert_eq!(signed_area(&reversed(&s)), -9.0);
        assert_eq!(signed_area(&s[..2]), 0.0);
        assert_eq!(signed_area(&[]), 0.0);
    }

    #[test]
    fn special_configurations() -> Result<(), GeometryError> {
        let unit = square(0.0, 0.0, 1.0);
        check(&unit, &unit, 1.0)?; // identical
        check(&unit, &square(0.25, 0.25, 0.5), 0.25)?; // nested
        check(&unit, &square(0.0, 0.0, 0.5), 0.25)?; // nested, sharing a corner
        check(
            &unit,
            &pts(&[(0.25, 0.0), (0.75, 0.0), (0.75, 0.5), (0.25, 0.5)]),
            0.25,
        )?;
        check(&unit, &square(1.0, 0.0, 1.0), 0.0)?; // touching along an edge
        check(&unit, &square(1.0, 0.5, 1.0), 0.0)?; // touching along part of an edge
        check(&unit, &square(1.0, 1.0, 1.0), 0.0)?; // touching at a vertex
        check(&unit, &square(3.0, 3.0, 1.0), 0.0)?; // disjoint
        check(&unit, &square(0.5, 0.0, 1.0), 0.5)?; // collinear bottom edges
        check(&unit, &square(0.5, 0.5, 1.0), 0.25)?; // generic corner overlap
        let diamond = pts(&[(0.5, -0.5), (1.5, 0.5), (0.5, 1.5), (-0.5, 0.5)]);
        check(&unit, &diamond, 1.0)?; // square inscribed, its corners on the diamond's edges
        let triangles = (
            pts(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]),
            pts(&[(0.0, 0.0), (1.0, 1.0), (0.0, 1.0)]),
        );
        check(&triangles.0, &triangles.1, 0.0)?; // sharing the diagonal
        Ok(())
    }

    #[test]
    fn vertex_on_edge_line_cases() -> Result<(), GeometryError> {
        // Configurations that parry 0.25's clippers get wrong (see the module docs).
        let a = pts(&[(0.5, 1.0), (1.0, 0.5), (1.0, 1.0)]);
        let b = pts(&[(0.0, 2.0), (0.5, 1.0), (1.5, 0.5), (2.0, 1.0), (0.5, 2.0)]);
        check(&a, &b, 0.0625)?;
        let third = 1.0 / 3.0;
        let a = pts(&[
            (0.0, 2.0),
            (third, 4.0 * third),
            (1.0, 0.0),
            (5.0 * third, third),
            (2.0, 1.0),
        ]);
        let b = pts(&[(third, 0.0), (5.0 * third, 0.0), (2.0 * third, 2.0 * third)]);
        // The triangle (1, 0), (29/21, 4/21), (2/3, 2/3) cut from b by a's edge lines
        // y = 2 - 2x (through b's apex) and y = (x - 1) / 2.
        let expected = 10.0 / 63.0;
        for (a, b) in [(&a, &b), (&b, &a)] {
            assert!((overlap_area(a, b)? - expected).abs() < 1e-12);
        }
        Ok(())
    }

    #[test]
    fn polygons_beyond_the_vertex_limit_are_refused() -> Result<(), GeometryError> {
        let circle = |n: usize| -> Vec<Point2<f64>> {
            (0..n)
                .map(|i| {
                    let angle = std::f64::consts::TAU * i as f64 / n as f64;
                    Point2::new(angle.cos(), angle.sin())
                })
                .collect()
        };
        let largest = circle(MAX_POLYGON_VERTICES);
        assert!(overlap_area(&largest, &largest)? > 3.0);
        let beyond = circle(MAX_POLYGON_VERTICES + 1);
        let expected = PolygonProblem::TooManyVertices(MAX_POLYGON_VERTICES + 1);
        assert_eq!(
            overlap_area(&largest, &beyond),
            Err(expected.of(PolygonName::B))
        );
        assert_eq!(
            overlap_areas(&largest, &[&largest[..], &beyond[..]]),
            Err(expected.of(PolygonName::Batch(1)))
        );
        Ok(())
    }

    #[test]
    fn collinear_and_repeated_vertices_are_allowed() -> Result<(), GeometryError> {
        let a = pts(&[
            (0.0, 0.0),
            (0.5, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (1.0, 1.0),
            (0.0, 1.0),
        ]);
        check(&a, &square(0.5, 0.5, 1.0), 0.25)?;
        assert_eq!(Convex::new(&a).map(|c| c.orientation), Ok(1.0));
        Ok(())
    }

    #[test]
    fn nearly_repeated_vertices_do_not_clip() -> Result<(), GeometryError> {
        // Found by hypothesis: a hull whose vertex (1, 0) appears twice, 4e-227 apart; the
        // tiny edge between them once clipped by a half-plane pointing the wrong way.
        let triangle = pts(&[
            (1.0, -1.0),
            (1.0, 3.947_667_427_933_981_6e-227),
            (1.0, 0.0),
            (2.0, -1.0),
        ]);
        check(&triangle, &square(0.5, -0.5, 1.0), 0.125)?;
        let exact = pts(&[(1.0, -1.0), (1.0, 0.0), (2.0, -1.0)]);
        check(&exact, &square(0.5, -0.5, 1.0), 0.125)
    }

    #[test]
    fn degenerate_polygons_have_no_overlap() -> Result<(), GeometryError> {
        let unit = square(0.0, 0.0, 1.0);
        let segment = pts(&[(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)]);
        let point = pts(&[(0.5, 0.5); 3]);
        let sliver = pts(&[(0.0, 0.2), (1.0, 0.2), (0.5, 0.2 + 1e-12)]);
        for degenerate in [segment, point, sliver] {
            assert_eq!(overlap_area(&unit, &degenerate)?, 0.0);
            assert_eq!(overlap_area(&degenerate, &unit)?, 0.0);
            assert_eq!(Convex::new(&degenerate).map(|c| c.orientation), Ok(0.0));
        }
        Ok(())
    }

    #[test]
    fn invalid_polygons_are_refused() {
        let unit = square(0.0, 0.0, 1.0);
        let refused = |poly: &[(f64, f64)]| overlap_area(&unit, &pts(poly)).err();
        let problem = |problem| Some(problem).map(|p: PolygonProblem| p.of(PolygonName::B));
        assert_eq!(
            refused(&[(0.0, 0.0), (1.0, 1.0)]),
            problem(PolygonProblem::TooFewVertices(2))
        );
        assert_eq!(
            refused(&[(0.0, 0.0), (1.0, f64::NAN), (0.0, 1.0)]),
            problem(PolygonProblem::NonFiniteVertex(1))
        );
        let not_convex = problem(PolygonProblem::NotConvex);
        // Bow tie: a rectangle's corners in the wrong order (zero signed area).
        assert_eq!(
            refused(&[(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]),
            not_convex
        );
        // Reflex vertex.
        assert_eq!(
            refused(&[(0.0, 0.0), (2.0, 0.0), (1.0, 0.5), (2.0, 2.0), (0.0, 2.0)]),
            not_convex
        );
        // Pentagram: turns the same way at every vertex but winds twice.
        let star: Vec<(f64, f64)> = (0..5)
            .map(|i| f64::from(i * 2) * std::f64::consts::TAU / 5.0)
            .map(|t| (t.cos(), t.sin()))
            .collect();
        assert_eq!(refused(&star), not_convex);
        // A spike that doubles back along an edge.
        assert_eq!(
            refused(&[(0.0, 0.0), (2.0, 0.0), (1.0, 0.0), (1.0, 1.0)]),
            not_convex
        );
        let err = overlap_areas(&unit, &[unit.clone(), pts(&[(0.0, 0.0), (1.0, 0.0)])]);
        assert_eq!(
            err.err().map(|e| e.to_string()),
            Some("polys[1]: a polygon needs at least 3 vertices, got 2".to_owned())
        );
    }

    #[test]
    fn a_short_edge_far_from_the_origin_keeps_its_polygon_convex() -> Result<(), GeometryError> {
        // A triangle with a vertex doubled 1e-7 apart, rotated and moved (what hypothesis
        // found): the rounding of the moved coordinates turns the short edge by ~1e-9, which
        // read as a left turn in a right-turning polygon.
        let b = pts(&[
            (-1.423_361_649_642_896_2, 1.794_597_820_886_886_5),
            (-1.423_361_549_121_465, 1.794_597_788_548_975_4),
            (-1.729_606_342_289_241, 0.842_644_992_104_936_4),
            (-2.375_314_345_565_504, 2.100_842_581_716_751_3),
        ]);
        let a = pts(&[
            (-0.794_262_754_315_557_6, 2.117_451_790_187_107),
            (-1.746_215_550_759_596_7, 2.423_696_583_354_883),
            (-2.052_460_343_927_372_8, 1.471_743_786_910_843_8),
            (-1.100_507_547_483_333_5, 1.165_498_993_743_068),
        ]);
        // The unmoved pair (the unit square and the triangle of legs 1) overlap by 0.25 m².
        assert!((overlap_area(&a, &b)? - 0.25).abs() < 1e-9);
        // A real reflex vertex on a short edge is still refused.
        let reflex = pts(&[
            (0.0, 0.0),
            (1e-3, 1e-3),
            (2e-3, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
        ]);
        assert!(overlap_area(&a, &reflex).is_err());
        Ok(())
    }

    #[test]
    fn batch_matches_pairwise() -> Result<(), GeometryError> {
        let unit = square(0.0, 0.0, 1.0);
        let others: Vec<Vec<Point2<f64>>> = (0..20)
            .map(|i| square(f64::from(i) * 0.1 - 1.0, 0.3, 1.0))
            .collect();
        let batch = overlap_areas(&unit, &others)?;
        for (got, other) in batch.iter().zip(&others) {
            assert_eq!(*got, overlap_area(&unit, other)?);
        }
        assert!(overlap_areas::<Vec<Point2<f64>>>(&unit, &[])?.is_empty());
        Ok(())
    }

    mod properties {
        use parry2d_f64::transformation::{convex_hull, convex_polygons_intersection_points};
        use proptest::prelude::*;

        use super::*;

        /// Convex hulls of 3 to 12 random points in a 4 x 4 square.
        fn hull() -> impl Strategy<Value = Vec<Point2<f64>>> {
            proptest::collection::vec((-2.0..2.0f64, -2.0..2.0f64), 3..12)
                .prop_map(|v| convex_hull(&pts(&v)))
                .prop_filter("non-degenerate hull", |h| {
                    h.len() >= 3 && signed_area(h).abs() > 1e-3
                })
        }

        /// Rotated rectangles, footprint-sized.
        fn rectangle() -> impl Strategy<Value = Vec<Point2<f64>>> {
            (-1.0..1.0f64, -1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(x, y, t)| {
                let (s, c) = t.sin_cos();
                [
                    (-0.495, -0.275),
                    (0.495, -0.275),
                    (0.495, 0.275),
                    (-0.495, 0.275),
                ]
                .iter()
                .map(|&(u, v)| Point2::new(x + c * u - s * v, y + s * u + c * v))
                .collect()
            })
        }

        fn polygon() -> impl Strategy<Value = Vec<Point2<f64>>> {
            prop_oneof![hull(), rectangle()]
        }

        /// Whether `p` is inside (or within `tol` of) the convex polygon `poly`.
        fn inside(poly: &[Point2<f64>], p: &Point2<f64>, tol: f64) -> bool {
            let sign = signed_area(poly).signum();
            (0..poly.len()).all(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                sign * (b - a).perp(&(p - a)) >= -tol * (b - a).norm()
            })
        }

        proptest! {
            #[test]
            fn symmetric_and_bounded(a in polygon(), b in polygon()) {
                let ab = overlap_area(&a, &b).unwrap();
                let ba = overlap_area(&b, &a).unwrap();
                prop_assert!((ab - ba).abs() < 1e-12, "{ab} vs {ba}");
                let bound = signed_area(&a).abs().min(signed_area(&b).abs());
                prop_assert!(ab >= 0.0 && ab <= bound + 1e-12);
            }

            #[test]
            fn vertices_inside_both(a in polygon(), b in polygon()) {
                let inter = intersect_convex_polygons(&a, &b).unwrap();
                for p in &inter {
                    prop_assert!(inside(&a, p, 1e-12) && inside(&b, p, 1e-12), "{p}");
                }
                prop_assert!(signed_area(&inter) >= -1e-15);
            }

            #[test]
            fn orientation_does_not_matter(a in polygon(), b in polygon()) {
                let ab = overlap_area(&a, &b).unwrap();
                prop_assert!((overlap_area(&reversed(&a), &b).unwrap() - ab).abs() < 1e-12);
                prop_assert!((overlap_area(&a, &reversed(&b)).unwrap() - ab).abs() < 1e-12);
            }

            #[test]
            fn arbitrary_vertex_lists_never_panic(
                a in proptest::collection::vec((any::<f64>(), any::<f64>()), 0..8),
                b in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 0..8),
            ) {
                let (a, b) = (pts(&a), pts(&b));
                for (p, q) in [(&a, &b), (&b, &a), (&b, &b)] {
                    if let Ok(area) = overlap_area(p, q) {
                        prop_assert!(area.is_finite() && area >= 0.0);
                    }
                }
            }

            #[test]
            fn simple_overlap_agrees_on_convex_polygons(a in polygon(), b in polygon()) {
                let convex = overlap_area(&a, &b).unwrap();
                let simple = simple_overlap_area(&a, &b).unwrap();
                prop_assert!((convex - simple).abs() < 1e-9 * (1.0 + convex), "{convex} vs {simple}");
            }

            #[test]
            fn agrees_with_parry_in_general_position(a in polygon(), b in polygon()) {
                // Random real coordinates put no vertex on the other polygon's edge lines.
                let mut expected = Vec::new();
                convex_polygons_intersection_points(&a, &b, &mut expected);
                let got = overlap_area(&a, &b).unwrap();
                prop_assert!((got - signed_area(&expected)).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn simple_overlap_of_convex_polygons_matches_convex_clipping() -> Result<(), GeometryError> {
        let unit = square(0.0, 0.0, 1.0);
        for other in [
            square(0.5, 0.5, 1.0),
            square(0.25, 0.25, 0.5),
            square(3.0, 0.0, 1.0),
        ] {
            let convex = overlap_area(&unit, &other)?;
            for b in [other.clone(), reversed(&other)] {
                assert!((simple_overlap_area(&unit, &b)? - convex).abs() < 1e-12);
            }
        }
        Ok(())
    }

    #[test]
    fn simple_overlap_of_non_convex_polygons() -> Result<(), GeometryError> {
        // A U (a 3x2 block without its middle top unit square) against a bar across its arms.
        let u = pts(&[
            (0.0, 0.0),
            (3.0, 0.0),
            (3.0, 2.0),
            (2.0, 2.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (1.0, 2.0),
            (0.0, 2.0),
        ]);
        let bar = pts(&[(-1.0, 1.5), (4.0, 1.5), (4.0, 1.75), (-1.0, 1.75)]);
        assert!((simple_overlap_area(&u, &bar)? - 0.5).abs() < 1e-12);
        assert!((simple_overlap_area(&u, &u)? - 5.0).abs() < 1e-12);
        assert!((simple_overlap_area(&reversed(&u), &u)? - 5.0).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn self_intersecting_polygons_are_refused() {
        let bowtie = pts(&[(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]);
        let unit = square(0.0, 0.0, 1.0);
        assert!(matches!(
            simple_overlap_area(&unit, &bowtie),
            Err(GeometryError::InvalidPolygon {
                polygon: PolygonName::B,
                problem: PolygonProblem::SelfIntersecting(0, 2)
            })
        ));
        assert!(simple_overlap_area(&unit[..2], &unit).is_err());
    }
}
