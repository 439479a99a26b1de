//! Guided matching (docs/method.md §15): Lowe's ratio test among the train descriptors whose
//! predicted floor point lies within a radius of the query's.
//!
//! The train points are given already moved into the query frame by a predicted motion. A
//! uniform grid of cells at least `radius` wide over them holds each query's candidates in its 3 × 3
//! cells, so a query compares tens of descriptors instead of every train descriptor. The two
//! nearest candidates follow the exhaustive matcher's tie rule (the lowest train index first);
//! a query with one candidate is judged by `max_distance` alone. It runs on the calling thread:
//! a guided match of 1 000 features takes a fifth of a millisecond, less than waking threads
//! that share their cores with the next frame's ORB.

use crate::knn::{Neighbours, RatioMatch};
use crate::popcount::popcnt_kernel;
use crate::Descriptor;

/// A floor point (x, y) in metres.
pub type Point = [f64; 2];

/// Most grid cells per train point (and at least this many cells in all): a wider spread of
/// train points gets larger cells, still at least the radius wide so that a query's 3 × 3
/// cells hold every candidate.
const CELLS_PER_POINT: f64 = 4.0;

/// Points farther than this from the origin [m] (and non-finite ones) are never matched.
const FARTHEST: f64 = 1e9;

fn within_reach(p: &Point) -> bool {
    p[0].abs() <= FARTHEST && p[1].abs() <= FARTHEST // false for NaN
}

/// Train rows by cell of a uniform grid over their points in reach, in compressed rows: cell
/// `c` holds `rows[start[c]..start[c + 1]]`, in increasing train order.
struct Grid {
    side: f64,
    origin: Point,
    width: i64,
    height: i64,
    start: Vec<u32>,
    rows: Vec<u32>,
}

impl Grid {
    fn new(points: &[Point], radius: f64) -> Self {
        let reachable = || points.iter().filter(|p| within_reach(p));
        let (mut low, mut high) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in reachable() {
            for axis in 0..2 {
                low[axis] = low[axis].min(p[axis]);
                high[axis] = high[axis].max(p[axis]);
            }
        }
        if low[0] > high[0] {
            return Self {
                side: radius,
                origin: [0.0; 2],
                width: 0,
                height: 0,
                start: vec![0],
                rows: Vec::new(),
            };
        }
        let (span_x, span_y) = (high[0] - low[0], high[1] - low[1]);
        let mut side = radius;
        let cells = |side: f64| ((span_x / side).floor() + 1.0) * ((span_y / side).floor() + 1.0);
        let most = CELLS_PER_POINT * (points.len() as f64).max(64.0);
        while cells(side) > most {
            side *= 2.0; // spans are below 2 * FARTHEST: this ends
        }
        let width = (span_x / side).floor() as i64 + 1;
        let height = (span_y / side).floor() as i64 + 1;
        let mut grid = Self {
            side,
            origin: low,
            width,
            height,
            start: Vec::new(),
            rows: Vec::new(),
        };
        let count = usize::try_from(width * height).unwrap_or(0);
        let mut start = vec![0u32; count + 1];
        let cell = |p: &Point| grid.cell(p).map(|(x, y)| (y * width + x) as usize);
        for p in reachable() {
            if let Some(c) = cell(p) {
                start[c + 1] += 1;
            }
        }
        for c in 0..count {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut rows = vec![0u32; start[count] as usize];
        for (j, p) in points.iter().enumerate() {
            if let Some(c) = cell(p) {
                rows[fill[c] as usize] = j as u32;
                fill[c] += 1;
            }
        }
        grid.start = start;
        grid.rows = rows;
        grid
    }

    /// The cell (x, y) of a point, unbounded; `None` for a point out of reach.
    fn cell(&self, p: &Point) -> Option<(i64, i64)> {
        let x = ((p[0] - self.origin[0]) / self.side).floor();
        let y = ((p[1] - self.origin[1]) / self.side).floor();
        within_reach(p).then_some((x as i64, y as i64))
    }

    /// The train rows of cell (x, y); empty outside the grid.
    fn rows(&self, x: i64, y: i64) -> &[u32] {
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return &[];
        }
        let c = (y * self.width + x) as usize;
        &self.rows[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// Whether `(d, j)` comes before `(best, index)`: closer, or as close with a lower index.
#[allow(clippy::inline_always)] // compiled inside the popcnt kernel
#[inline(always)]
fn before(d: u32, j: u32, best: u32, index: u32) -> bool {
    d < best || (d == best && j < index)
}

#[allow(clippy::inline_always)] // compiled inside the popcnt kernel
#[inline(always)]
fn nearest_two_near(
    query: &Descriptor,
    point: &Point,
    train: &[Descriptor],
    train_points: &[Point],
    grid: &Grid,
    reach: f64,
) -> (Neighbours, usize) {
    let mut out = Neighbours::NONE;
    let mut candidates = 0;
    let Some((cx, cy)) = grid.cell(point) else {
        return (out, 0);
    };
    for dy in -1..=1 {
        for dx in -1..=1 {
            for &j in grid.rows(cx + dx, cy + dy) {
                let t = &train_points[j as usize];
                let (ex, ey) = (t[0] - point[0], t[1] - point[1]);
                if ex * ex + ey * ey > reach {
                    continue;
                }
                candidates += 1;
                let d = query.distance(&train[j as usize]);
                if before(d, j, out.best_distance, out.best) {
                    out.second = out.best;
                    out.second_distance = out.best_distance;
                    out.best = j;
                    out.best_distance = d;
                } else if before(d, j, out.second_distance, out.second) {
                    out.second = j;
                    out.second_distance = d;
                }
            }
        }
    }
    (out, candidates)
}

popcnt_kernel! {
    /// [`nearest_two_near`] of each of `rows`, into `found`.
    fn near_rows(
        rows: &[Descriptor],
        points: &[Point],
        train: &[Descriptor],
        train_points: &[Point],
        grid: &Grid,
        reach: f64,
        found: &mut [(Neighbours, usize)],
    ) -> () {
        for ((slot, row), point) in found.iter_mut().zip(rows).zip(points) {
            *slot = nearest_two_near(row, point, train, train_points, grid, reach);
        }
    }
}

/// Guided ratio matches of `query` (floor points `query_points`) among `train` (floor points
/// `train_points`, predicted into the query frame): query row `i` is matched to its nearest
/// candidate, the train rows within `radius` [m] of its point, when that is at most
/// `max_distance` bits away and, with two or more candidates, `best < ratio * second`; in query
/// order. Non-finite points and points more than 1e9 m from the origin are never matched;
/// `radius` must be positive and finite.
///
/// # Panics
/// When a point slice is not as long as its descriptor slice, or `radius` is not positive and
/// finite.
///
/// # Examples
/// ```
/// use gtslam_place::{guided_ratio_matches, Descriptor};
///
/// let d = |b: u8| Descriptor::from_bytes(&[b; 32]);
/// // Train row 1 is the same descriptor but 5 cm away: outside the 1 cm radius.
/// let kept = guided_ratio_matches(
///     &[d(1)],
///     &[[0.0, 0.0]],
///     &[d(1), d(1), d(3)],
///     &[[0.005, 0.0], [0.05, 0.0], [0.0, 0.004]],
///     0.01,
///     0.5,
///     64,
/// );
/// assert_eq!((kept[0].query, kept[0].train, kept[0].distance), (0, 0, 0));
/// ```
pub fn guided_ratio_matches(
    query: &[Descriptor],
    query_points: &[Point],
    train: &[Descriptor],
    train_points: &[Point],
    radius: f64,
    ratio: f64,
    max_distance: u32,
) -> Vec<RatioMatch> {
    assert_eq!(query.len(), query_points.len(), "one point per query row");
    assert_eq!(train.len(), train_points.len(), "one point per train row");
    assert!(
        radius.is_finite() && radius > 0.0,
        "radius must be positive"
    );
    let grid = Grid::new(train_points, radius);
    let mut found = vec![(Neighbours::NONE, 0); query.len()];
    near_rows(
        query,
        query_points,
        train,
        train_points,
        &grid,
        radius * radius,
        &mut found,
    );
    found
        .into_iter()
        .enumerate()
        .filter(|(_, (n, candidates))| {
            *candidates > 0
                && n.best_distance <= max_distance
                && (*candidates == 1
                    || f64::from(n.best_distance) < ratio * f64::from(n.second_distance))
        })
        .map(|(i, (n, _))| n.matched(i))
        .collect()
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::descriptor::descriptors;

    /// Every train row, filtered by distance and sorted by (Hamming, index): the specification.
    fn reference(
        query: &[Descriptor],
        points: &[Point],
        train: &[Descriptor],
        train_points: &[Point],
        radius: f64,
        ratio: f64,
        max_distance: u32,
    ) -> Vec<RatioMatch> {
        let mut out = Vec::new();
        for (i, (row, p)) in query.iter().zip(points).enumerate() {
            let mut near: Vec<(u32, u32)> = train
                .iter()
                .zip(train_points)
                .enumerate()
                .filter(|(_, (_, t))| {
                    (t[0] - p[0]).powi(2) + (t[1] - p[1]).powi(2) <= radius * radius
                })
                .map(|(j, (t, _))| (row.distance(t), j as u32))
                .collect();
            near.sort_unstable();
            let Some(&(best, j)) = near.first() else {
                continue;
            };
            let second_ok = near
                .get(1)
                .is_none_or(|&(second, _)| f64::from(best) < ratio * f64::from(second));
            if best <= max_distance && second_ok {
                out.push(RatioMatch {
                    query: i as u32,
                    train: j,
                    distance: best,
                });
            }
        }
        out
    }

    proptest! {
        #[test]
        fn matches_exhaustive_reference(
            // Few byte values make equal distances (ties) common; points on a coarse lattice
            // put candidates exactly on the radius and on cell borders.
            q in proptest::collection::vec(0u8..4, 32 * 60),
            t in proptest::collection::vec(0u8..4, 32 * 80),
            qp in proptest::collection::vec((-8i32..8, -8i32..8), 60),
            tp in proptest::collection::vec((-8i32..8, -8i32..8), 80),
            radius in prop_oneof![Just(0.01), Just(0.02), 0.001f64..0.05],
            ratio in 0.0f64..=1.0,
            max_distance in 0u32..=256,
        ) {
            let query = descriptors(&q);
            let train = descriptors(&t);
            let lattice = |v: &[(i32, i32)]| -> Vec<Point> {
                v.iter().map(|&(x, y)| [f64::from(x) * 0.005, f64::from(y) * 0.005]).collect()
            };
            let (points, train_points) = (lattice(&qp), lattice(&tp));
            let found = guided_ratio_matches(
                &query, &points, &train, &train_points, radius, ratio, max_distance,
            );
            let expected = reference(
                &query, &points, &train, &train_points, radius, ratio, max_distance,
            );
            prop_assert_eq!(found, expected);
        }
    }

    #[test]
    fn non_finite_points_never_match() {
        let one = descriptors(&[7u8; 32]);
        let far = [[f64::NAN, 0.0]];
        assert!(guided_ratio_matches(&one, &far, &one, &[[0.0, 0.0]], 0.01, 1.0, 256).is_empty());
        assert!(guided_ratio_matches(&one, &[[0.0, 0.0]], &one, &far, 0.01, 1.0, 256).is_empty());
        let huge = [[1e300, 0.0]];
        assert!(guided_ratio_matches(&one, &huge, &one, &huge, 0.01, 1.0, 256).is_empty());
        // Points out of reach do not stretch the grid: the one in reach still matches.
        let three = descriptors(&[7u8; 96]);
        let spread = [[-1e308, 0.0], [1e308, 0.0], [0.0, 0.0]];
        let kept = guided_ratio_matches(&one, &[[0.0, 0.0]], &three, &spread, 0.01, 1.0, 256);
        assert_eq!(kept.iter().map(|m| m.train).collect::<Vec<_>>(), vec![2]);
    }

    #[test]
    fn empty_inputs() {
        let one = descriptors(&[7u8; 32]);
        assert!(guided_ratio_matches(&[], &[], &one, &[[0.0, 0.0]], 0.01, 0.5, 64).is_empty());
        assert!(guided_ratio_matches(&one, &[[0.0, 0.0]], &[], &[], 0.01, 0.5, 64).is_empty());
    }
}
