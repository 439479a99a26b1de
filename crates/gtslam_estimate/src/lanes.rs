//! Two-lane arithmetic for the per-point sums.
//!
//! Sums over all correspondences run two points at a time as [`f64x2`] values (one SSE2 or NEON
//! register, through the safe `wide` crate). That halves the floating-point add latency chain
//! of a running sum and halves the instruction count; the compiler does not find this itself
//! because the sums may not be reassociated. Kernels are written once, generic over [`Lane`],
//! and applied to the pairs of points as `f64x2` and to an odd last point as `f64`.

use std::ops::{Add, AddAssign, Mul, Sub};

pub(crate) use wide::f64x2;
use wide::CmpLt;

/// `f64` or [`f64x2`]: what a kernel needs from a lane type.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + AddAssign
{
    /// `v` in every lane.
    fn splat(v: f64) -> Self;
    /// 1 where the lane is below `threshold`, else 0.
    fn below(self, threshold: f64) -> Self;
    /// Sum of the lanes.
    fn total(self) -> f64;
}

impl Lane for f64 {
    #[inline]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline]
    fn below(self, threshold: f64) -> Self {
        if self < threshold {
            1.0
        } else {
            0.0
        }
    }
    #[inline]
    fn total(self) -> f64 {
        self
    }
}

impl Lane for f64x2 {
    #[inline]
    fn splat(v: f64) -> Self {
        f64x2::splat(v)
    }
    #[inline]
    fn below(self, threshold: f64) -> Self {
        self.cmp_lt(f64x2::splat(threshold))
            .blend(f64x2::ONE, f64x2::ZERO)
    }
    #[inline]
    fn total(self) -> f64 {
        self.reduce_add()
    }
}

/// Lanes from a chunk of two values.
#[inline]
pub(crate) fn load(chunk: &[f64]) -> f64x2 {
    f64x2::new([chunk[0], chunk[1]])
}

/// Adds `terms` lane-wise into `sums`.
#[inline]
pub(crate) fn accumulate<T: Lane, const K: usize>(sums: &mut [T; K], terms: [T; K]) {
    for (s, t) in sums.iter_mut().zip(terms) {
        *s += t;
    }
}

/// The totals of `K` two-lane sums plus the `K` sums of an odd last element.
#[inline]
pub(crate) fn totals<const K: usize>(pairs: [f64x2; K], last: [f64; K]) -> [f64; K] {
    let mut out = last;
    for (o, p) in out.iter_mut().zip(pairs) {
        *o += p.total();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::float_cmp)] // small integers, exact in floating point
    fn lanes_compute_lane_wise() {
        let a = load(&[1.0, 2.0]);
        let b = <f64x2 as Lane>::splat(3.0);
        assert_eq!((a * b - a).to_array(), [2.0, 4.0]);
        assert_eq!(a.below(1.5).to_array(), [1.0, 0.0]);
        assert_eq!([0.5.below(1.0), 2.0.below(1.0)], [1.0, 0.0]);
        let mut sums = [f64x2::ZERO; 2];
        accumulate(&mut sums, [a, b]);
        accumulate(&mut sums, [a, a]);
        assert_eq!(totals(sums, [1.0, 0.0]), [7.0, 9.0]);
    }
}
