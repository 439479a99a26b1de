//! Correspondences in centred coordinates and the closed-form weighted 2-D Kabsch fit.
//!
//! The minimiser of `Σ wᵢ ‖aᵢ − R bᵢ − t‖²` has `θ = atan2(Σ w (b̃ × ã), Σ w (ã · b̃))` over the
//! points centred on their weighted centroids `ā`, `b̄`, and `t = ā − R b̄` (Umeyama without
//! scale). [`Matches`] stores both point sets once, centred on their unweighted centroids and as
//! separate coordinate columns: points far from the coordinate origin then lose no precision,
//! and the per-point sums run two points at a time ([`crate::lanes`]).

use nalgebra::{Isometry2, Point2, UnitComplex, Vector2};

use crate::lanes::{accumulate, f64x2, load, totals, Lane};

/// A rigid transform between the centred frames, `ã ≈ R b̃ + t`, with `R` stored as cos/sin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rigid {
    cos: f64,
    sin: f64,
    tx: f64,
    ty: f64,
}

impl Rigid {
    /// Squared residual `‖ã − R b̃ − t‖²` of centred pairs.
    #[inline]
    fn residual_sq<T: Lane>(&self, ax: T, ay: T, bx: T, by: T) -> T {
        let (c, s) = (T::splat(self.cos), T::splat(self.sin));
        let rx = ax - (c * bx - s * by) - T::splat(self.tx);
        let ry = ay - (s * bx + c * by) - T::splat(self.ty);
        rx * rx + ry * ry
    }

    /// Mean squared distance between `self · b̃` and `other · b̃` over centred points `b̃` of
    /// frame b with weighted moments `[Σ w, Σ w b̃x, Σ w b̃y, Σ w ‖b̃‖²]` (`Σ w > 0`), in closed
    /// form: with `D = R_self − R_other` (a scaled rotation) and `Δt = t_self − t_other`,
    /// `‖D b̃ + Δt‖²` averages to `‖D‖² ⟨‖b̃‖²⟩ + ‖Δt‖² + 2 Δt · D ⟨b̃⟩`.
    pub fn mean_displacement_sq(&self, other: &Rigid, moments: &[f64; 4]) -> f64 {
        let [total, sx, sy, s2] = *moments;
        let (dc, ds) = (self.cos - other.cos, self.sin - other.sin);
        let (dx, dy) = (self.tx - other.tx, self.ty - other.ty);
        let (mx, my) = (sx / total, sy / total);
        let (dmx, dmy) = (dc * mx - ds * my, ds * mx + dc * my);
        (dc * dc + ds * ds) * (s2 / total) + dx * dx + dy * dy + 2.0 * (dx * dmx + dy * dmy)
    }

    /// `R⁻¹ (ã − t)`: centred points of frame a expressed in centred frame b.
    #[inline]
    fn inverse_apply<T: Lane>(&self, ax: T, ay: T) -> (T, T) {
        let (c, s) = (T::splat(self.cos), T::splat(self.sin));
        let (dx, dy) = (ax - T::splat(self.tx), ay - T::splat(self.ty));
        (c * dx + s * dy, c * dy - s * dx)
    }
}

/// `K` per-point terms from one value `v` and the centred pair `(ã, b̃)` of each point, written
/// once for any [`Lane`] type.
trait Terms<const K: usize> {
    fn terms<T: Lane>(&self, v: T, ax: T, ay: T, bx: T, by: T) -> [T; K];
}

/// The seven sums of the weighted Kabsch fit (`v` is the weight).
struct FitSums;

impl Terms<7> for FitSums {
    #[inline]
    fn terms<T: Lane>(&self, w: T, ax: T, ay: T, bx: T, by: T) -> [T; 7] {
        let (wax, way) = (w * ax, w * ay);
        [
            w,
            wax,
            way,
            w * bx,
            w * by,
            wax * bx + way * by,
            way * bx - wax * by,
        ]
    }
}

/// Inlier count and inlier residual sum under `pose`.
struct InlierSums {
    pose: Rigid,
    threshold_sq: f64,
}

impl Terms<2> for InlierSums {
    #[inline]
    fn terms<T: Lane>(&self, _: T, ax: T, ay: T, bx: T, by: T) -> [T; 2] {
        let r2 = self.pose.residual_sq(ax, ay, bx, by);
        let inlier = r2.below(self.threshold_sq);
        [inlier, inlier * r2]
    }
}

/// Inliers under `pose` counted with weight `v` (an indicator: the count among a subset).
struct WeightedInliers {
    pose: Rigid,
    threshold_sq: f64,
}

impl Terms<1> for WeightedInliers {
    #[inline]
    fn terms<T: Lane>(&self, v: T, ax: T, ay: T, bx: T, by: T) -> [T; 1] {
        [v * self
            .pose
            .residual_sq(ax, ay, bx, by)
            .below(self.threshold_sq)]
    }
}

/// Weighted first moments of the points of frame a seen in frame b (`v` is the weight).
struct MomentsInB {
    pose: Rigid,
}

impl Terms<3> for MomentsInB {
    #[inline]
    fn terms<T: Lane>(&self, w: T, ax: T, ay: T, _: T, _: T) -> [T; 3] {
        let (x, y) = self.pose.inverse_apply(ax, ay);
        [w, w * x, w * y]
    }
}

/// Weighted squared distance of the points of frame a seen in frame b from `mean`.
struct SpreadInB {
    pose: Rigid,
    mean: Vector2<f64>,
}

impl Terms<1> for SpreadInB {
    #[inline]
    fn terms<T: Lane>(&self, w: T, ax: T, ay: T, _: T, _: T) -> [T; 1] {
        let (x, y) = self.pose.inverse_apply(ax, ay);
        let (dx, dy) = (x - T::splat(self.mean.x), y - T::splat(self.mean.y));
        [w * (dx * dx + dy * dy)]
    }
}

/// Weighted moments of the centred points of frame b (`v` is the weight).
struct MomentsB;

impl Terms<4> for MomentsB {
    #[inline]
    fn terms<T: Lane>(&self, w: T, _: T, _: T, bx: T, by: T) -> [T; 4] {
        let (wx, wy) = (w * bx, w * by);
        [w, wx, wy, wx * bx + wy * by]
    }
}

/// Squared distance of the points of frame a from their centroid.
struct SpreadA;

impl Terms<1> for SpreadA {
    #[inline]
    fn terms<T: Lane>(&self, _: T, ax: T, ay: T, _: T, _: T) -> [T; 1] {
        [ax * ax + ay * ay]
    }
}

/// Correspondences `aᵢ ↔ bᵢ`, centred, with their centroids (the numerical origins).
#[derive(Debug, Clone)]
pub(crate) struct Matches {
    ax: Vec<f64>,
    ay: Vec<f64>,
    bx: Vec<f64>,
    by: Vec<f64>,
    /// Unit weights, the value column of the sums that need none.
    ones: Vec<f64>,
    origin_a: Vector2<f64>,
    origin_b: Vector2<f64>,
}

impl Matches {
    /// Centres two non-empty point sets of equal length.
    pub fn new(a: &[Point2<f64>], b: &[Point2<f64>]) -> Self {
        debug_assert!(!a.is_empty() && a.len() == b.len());
        let (origin_a, ax, ay) = centre(a);
        let (origin_b, bx, by) = centre(b);
        Self {
            ones: vec![1.0; a.len()],
            ax,
            ay,
            bx,
            by,
            origin_a,
            origin_b,
        }
    }

    /// Number of correspondences.
    pub fn len(&self) -> usize {
        self.ax.len()
    }

    /// Whether both centroids are finite, which holds when every coordinate is finite and their
    /// sums do not overflow.
    pub fn is_finite(&self) -> bool {
        self.origin_a
            .iter()
            .chain(self.origin_b.iter())
            .all(|v| v.is_finite())
    }

    /// Centred pair `i` as `(ã, b̃)`.
    pub fn pair(&self, i: usize) -> (Vector2<f64>, Vector2<f64>) {
        (
            Vector2::new(self.ax[i], self.ay[i]),
            Vector2::new(self.bx[i], self.by[i]),
        )
    }

    /// Centroid of the points of frame b.
    pub fn origin_b(&self) -> Vector2<f64> {
        self.origin_b
    }

    /// The centred form of `a_from_b`.
    pub fn to_centred(&self, a_from_b: &Isometry2<f64>) -> Rigid {
        let rotation = a_from_b.rotation;
        let t = a_from_b.translation.vector + rotation * self.origin_b - self.origin_a;
        Rigid {
            cos: rotation.re,
            sin: rotation.im,
            tx: t.x,
            ty: t.y,
        }
    }

    /// The pose `a_from_b` in the original coordinates of a centred transform.
    pub fn to_isometry(&self, centred: &Rigid) -> Isometry2<f64> {
        let rotation = UnitComplex::from_cos_sin_unchecked(centred.cos, centred.sin);
        let t = Vector2::new(centred.tx, centred.ty) + self.origin_a - rotation * self.origin_b;
        Isometry2::from_parts(t.into(), rotation)
    }

    /// The centred transform with rotation `rotation` that maps the centred point `from_b` to
    /// `to_a`.
    pub fn rigid(rotation: UnitComplex<f64>, to_a: Vector2<f64>, from_b: Vector2<f64>) -> Rigid {
        let t = to_a - rotation * from_b;
        Rigid {
            cos: rotation.re,
            sin: rotation.im,
            tx: t.x,
            ty: t.y,
        }
    }

    /// `Σᵢ kernel(vᵢ, ãᵢ, b̃ᵢ)`, two points at a time.
    #[inline]
    fn sum<const K: usize>(&self, values: &[f64], kernel: &impl Terms<K>) -> [f64; K] {
        debug_assert_eq!(values.len(), self.len());
        let mut pairs = [f64x2::ZERO; K];
        let chunks = values
            .chunks_exact(2)
            .zip(self.ax.chunks_exact(2).zip(self.ay.chunks_exact(2)))
            .zip(self.bx.chunks_exact(2).zip(self.by.chunks_exact(2)));
        for ((v, (ax, ay)), (bx, by)) in chunks {
            let terms = kernel.terms(load(v), load(ax), load(ay), load(bx), load(by));
            accumulate(&mut pairs, terms);
        }
        let mut last = [0.0; K];
        if let Some(i) = self.len().checked_sub(1).filter(|i| i % 2 == 0) {
            last = kernel.terms(values[i], self.ax[i], self.ay[i], self.bx[i], self.by[i]);
        }
        totals(pairs, last)
    }

    /// Sets `out[i] = f(r²)` for the squared residual `r²` of every pair under `pose`.
    #[inline]
    pub fn map_residuals_sq(&self, pose: &Rigid, f: impl Fn(f64) -> f64, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.len());
        // A plain element-wise loop: the compiler vectorises this one by itself.
        let pairs = self
            .ax
            .iter()
            .zip(&self.ay)
            .zip(self.bx.iter().zip(&self.by));
        for (o, ((&ax, &ay), (&bx, &by))) in out.iter_mut().zip(pairs) {
            *o = f(pose.residual_sq(ax, ay, bx, by));
        }
    }

    /// Sets `out[i]` to 1 for the inliers of `pose` (`r² < threshold_sq`) and 0 for the others,
    /// and returns the moments `[Σ w, Σ w b̃x, Σ w b̃y, Σ w ‖b̃‖²]` of the inliers' centred points
    /// of frame b, in the same pass (two points at a time).
    pub fn inliers_and_moments_b(
        &self,
        pose: &Rigid,
        threshold_sq: f64,
        out: &mut [f64],
    ) -> [f64; 4] {
        #[inline]
        fn terms<T: Lane>(pose: &Rigid, threshold_sq: f64, a: (T, T), b: (T, T)) -> [T; 4] {
            let w = pose.residual_sq(a.0, a.1, b.0, b.1).below(threshold_sq);
            let (wx, wy) = (w * b.0, w * b.1);
            [w, wx, wy, wx * b.0 + wy * b.1]
        }
        debug_assert_eq!(out.len(), self.len());
        let mut pairs = [f64x2::ZERO; 4];
        let chunks = out
            .chunks_exact_mut(2)
            .zip(self.ax.chunks_exact(2).zip(self.ay.chunks_exact(2)))
            .zip(self.bx.chunks_exact(2).zip(self.by.chunks_exact(2)));
        for ((o, (ax, ay)), (bx, by)) in chunks {
            let t = terms(
                pose,
                threshold_sq,
                (load(ax), load(ay)),
                (load(bx), load(by)),
            );
            o.copy_from_slice(&t[0].to_array());
            accumulate(&mut pairs, t);
        }
        let mut last = [0.0; 4];
        if let Some(i) = self.len().checked_sub(1).filter(|i| i % 2 == 0) {
            last = terms(
                pose,
                threshold_sq,
                (self.ax[i], self.ay[i]),
                (self.bx[i], self.by[i]),
            );
            out[i] = last[0];
        }
        totals(pairs, last)
    }

    /// Inlier count and inlier residual sum `Σ r²` of `pose` for `r² < threshold_sq`.
    pub fn score(&self, pose: &Rigid, threshold_sq: f64) -> (usize, f64) {
        let kernel = InlierSums {
            pose: *pose,
            threshold_sq,
        };
        let [count, sum] = self.sum(&self.ones, &kernel);
        (count as usize, sum)
    }

    /// `Σ wᵢ [r²ᵢ < threshold_sq]` under `pose`: with 0/1 weights, the inliers among a subset.
    pub fn weighted_inliers(&self, pose: &Rigid, threshold_sq: f64, weights: &[f64]) -> usize {
        let kernel = WeightedInliers {
            pose: *pose,
            threshold_sq,
        };
        let [count] = self.sum(weights, &kernel);
        count.round() as usize
    }

    /// Weighted Kabsch with one weight `>= 0` per pair; `None` if the weights sum to zero (or
    /// are not finite).
    pub fn fit(&self, weights: &[f64]) -> Option<Rigid> {
        let [total, sax, say, sbx, sby, dot, cross] = self.sum(weights, &FitSums);
        if !(total.is_finite() && total > 0.0) {
            return None;
        }
        let mean_a = Vector2::new(sax, say) / total;
        let mean_b = Vector2::new(sbx, sby) / total;
        // Sums over the pairs centred on their weighted centroids.
        let c = dot - total * mean_a.dot(&mean_b);
        let s = cross - total * mean_b.perp(&mean_a);
        Some(Self::rigid(UnitComplex::new(s.atan2(c)), mean_a, mean_b))
    }

    /// Unweighted Kabsch over all pairs.
    pub fn fit_all(&self) -> Option<Rigid> {
        self.fit(&self.ones)
    }

    /// `[Σ w, Σ w q_x, Σ w q_y]` over the points `qᵢ = T⁻¹ aᵢ` of frame a seen in frame b,
    /// relative to the centroid of frame b's points ([`Matches::origin_b`]).
    pub fn weighted_moments_in_b(&self, pose: &Rigid, weights: &[f64]) -> [f64; 3] {
        self.sum(weights, &MomentsInB { pose: *pose })
    }

    /// `Σ w ‖qᵢ − mean‖²` with the `qᵢ` as in [`Matches::weighted_moments_in_b`].
    pub fn weighted_spread_in_b(&self, pose: &Rigid, weights: &[f64], mean: Vector2<f64>) -> f64 {
        let [spread] = self.sum(weights, &SpreadInB { pose: *pose, mean });
        spread
    }

    /// `[Σ w, Σ w b̃x, Σ w b̃y, Σ w ‖b̃‖²]` over the centred points `b̃` of frame b.
    pub fn weighted_moments_b(&self, weights: &[f64]) -> [f64; 4] {
        self.sum(weights, &MomentsB)
    }

    /// Mean squared distance of the points of frame a (equivalently of the `qᵢ`, a rigid image
    /// of them) from their centroid.
    pub fn spread_a(&self) -> f64 {
        let [sum] = self.sum(&self.ones, &SpreadA);
        sum / self.len() as f64
    }
}

/// The centroid of a non-empty point set and the centred coordinates.
fn centre(points: &[Point2<f64>]) -> (Vector2<f64>, Vec<f64>, Vec<f64>) {
    // Two running sums per coordinate, to halve the add latency chain.
    let mut sums = [Vector2::zeros(); 2];
    for pair in points.chunks_exact(2) {
        sums[0] += pair[0].coords;
        sums[1] += pair[1].coords;
    }
    if points.len() % 2 == 1 {
        sums[0] += points[points.len() - 1].coords;
    }
    let origin = (sums[0] + sums[1]) / points.len() as f64;
    let x = points.iter().map(|p| p.x - origin.x).collect();
    let y = points.iter().map(|p| p.y - origin.y).collect();
    (origin, x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<Point2<f64>> {
        vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 2.0),
            Point2::new(0.0, 2.0),
            Point2::new(0.3, 0.7),
        ]
    }

    fn assert_close(got: &Isometry2<f64>, want: &Isometry2<f64>, tol: f64) {
        let dt = (got.translation.vector - want.translation.vector).norm();
        let dtheta = got.rotation.angle_to(&want.rotation).abs();
        assert!(
            dt < tol && dtheta < tol,
            "{got} vs {want}: {dt} m, {dtheta} rad"
        );
    }

    #[test]
    fn recovers_an_exact_transform_far_from_the_origin() -> Result<(), String> {
        let truth = Isometry2::new(Vector2::new(1.0e4, -2.0e4), 2.9);
        let b: Vec<_> = square()
            .iter()
            .map(|p| Point2::new(p.x + 5.0e3, p.y - 7.0e3))
            .collect();
        let a: Vec<_> = b.iter().map(|p| truth * p).collect();
        let matches = Matches::new(&a, &b);
        let fit = matches.fit_all().ok_or("no fit")?;
        assert_close(&matches.to_isometry(&fit), &truth, 1e-8);
        Ok(())
    }

    #[test]
    fn centred_and_original_forms_round_trip() {
        let b = square();
        let matches = Matches::new(&b, &b);
        let pose = Isometry2::new(Vector2::new(0.3, -4.0), -2.0);
        assert_close(
            &matches.to_isometry(&matches.to_centred(&pose)),
            &pose,
            1e-14,
        );
        let centred = matches.to_centred(&pose);
        let [_, sx, sy] = matches.weighted_moments_in_b(&centred, &[1.0; 5]);
        let want = b
            .iter()
            .map(|p| pose.inverse_transform_point(p).coords - matches.origin_b())
            .sum::<Vector2<f64>>();
        let error = (Vector2::new(sx, sy) - want).norm();
        assert!(error < 1e-13);
    }

    #[test]
    fn zero_weights_are_ignored_and_all_zero_gives_no_fit() -> Result<(), String> {
        let truth = Isometry2::new(Vector2::new(0.5, 0.25), -0.4);
        let b = square();
        let mut a: Vec<_> = b.iter().map(|p| truth * p).collect();
        a[4] = Point2::new(9.0, 9.0); // an outlier
        let matches = Matches::new(&a, &b);
        let start = matches.to_centred(&truth);
        let fit = matches.fit(&[1.0, 1.0, 1.0, 1.0, 0.0]).ok_or("no fit")?;
        assert_close(&matches.to_isometry(&fit), &truth, 1e-12);
        assert!(matches.fit(&[0.0; 5]).is_none());
        assert_eq!(matches.score(&start, 1.0).0, 4);
        Ok(())
    }

    #[test]
    fn weighted_fit_minimises_the_weighted_cost() -> Result<(), String> {
        // Perturbing the optimum in any direction must not lower Σ w ‖a − T b‖².
        let b = square();
        let a: Vec<_> = b
            .iter()
            .enumerate()
            .map(|(i, p)| Point2::new(p.y + 0.1 * i as f64, -p.x + 0.05 * (i * i) as f64))
            .collect();
        let weights = [0.2, 1.0, 0.7, 0.1, 0.9];
        let matches = Matches::new(&a, &b);
        let fit = matches.to_isometry(&matches.fit(&weights).ok_or("no fit")?);
        let cost = |t: &Isometry2<f64>| -> f64 {
            a.iter()
                .zip(&b)
                .zip(weights)
                .map(|((p, q), w)| w * (p - t * q).norm_squared())
                .sum()
        };
        let best = cost(&fit);
        for delta in [
            Isometry2::new(Vector2::new(1e-4, 0.0), 0.0),
            Isometry2::new(Vector2::new(0.0, -1e-4), 0.0),
            Isometry2::new(Vector2::zeros(), 1e-4),
            Isometry2::new(Vector2::zeros(), -1e-4),
        ] {
            assert!(cost(&(delta * fit)) > best);
        }
        Ok(())
    }

    #[test]
    fn sums_cover_the_tail_beyond_full_lanes() -> Result<(), String> {
        for n in 1..=9 {
            let b: Vec<_> = (0..n).map(|i| Point2::new(f64::from(i), 0.5)).collect();
            let matches = Matches::new(&b, &b);
            let pose = matches.to_centred(&Isometry2::identity());
            let (count, _) = matches.score(&pose, 1e-12);
            assert_eq!(count, n as usize);
            let fit = matches.fit(&vec![1.0; n as usize]).ok_or("no fit")?;
            assert_close(&matches.to_isometry(&fit), &Isometry2::identity(), 1e-12);
        }
        Ok(())
    }
}
