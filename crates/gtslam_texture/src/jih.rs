//! The paper's joint-intensity-histogram symmetry score (Method 3, JIH).
//!
//! The joint histogram is counted into one `u32` table of 256 × 256 entries per thread, indexed
//! by `a << 8 | b` for 256 bins, else through lookup tables that map an intensity straight to its
//! row or column offset. With fewer bins the table holds up to [`LANES`] independent copies, so
//! that runs of equal bin pairs (frequent with coarse bins) do not serialise on one counter.

use std::ops::{Add, Mul};

use ndarray::{Array2, ArrayView, ArrayView1, ArrayView2, Axis, Dimension};

use crate::error::TextureError;
use crate::histogram::BINS;
use crate::parallel::fold_blocks;

/// Entries of the counting table: enough for 256 × 256 bins.
const TABLE: usize = BINS * BINS;
/// Maximum number of table copies (sub-histograms).
const LANES: usize = 4;
/// Pixels counted into the `u32` table between flushes (no entry can reach 2^32).
const FLUSH_PIXELS: usize = 1 << 31;
/// Images with fewer pixels are counted on the calling thread only.
const PARALLEL_PIXELS: usize = 1 << 16;
/// Pixels in a block of rows that one thread counts at a time.
const BLOCK_PIXELS: usize = 1 << 15;

/// Bin index lookup for a valid bin count.
struct Binning {
    bins: usize,
    /// `rows[k][v]`: offset of lane `k` plus `bin(v) * bins`.
    rows: [[u16; BINS]; LANES],
    /// `cols[v] = bin(v)`.
    cols: [u16; BINS],
    /// Entries in use: lanes × bins².
    used: usize,
}

impl Binning {
    fn new(bins: usize) -> Result<Self, TextureError> {
        if !(bins == 10 || (1..=BINS).contains(&bins) && BINS.is_multiple_of(bins)) {
            return Err(TextureError::InvalidBins(bins));
        }
        let square = bins * bins;
        let lanes = (TABLE / square).min(LANES);
        let bin = |v: usize| v * bins / BINS;
        let mut rows = [[0; BINS]; LANES];
        for (k, row) in rows.iter_mut().enumerate() {
            for (v, r) in row.iter_mut().enumerate() {
                *r = ((k % lanes) * square + bin(v) * bins) as u16;
            }
        }
        let mut cols = [0; BINS];
        for (v, c) in cols.iter_mut().enumerate() {
            *c = bin(v) as u16;
        }
        Ok(Self {
            bins,
            rows,
            cols,
            used: lanes * square,
        })
    }

    #[inline]
    fn index(&self, lane: usize, a: u8, b: u8) -> usize {
        usize::from(self.rows[lane][usize::from(a)].wrapping_add(self.cols[usize::from(b)]))
    }
}

/// Exact joint counts of one thread.
struct JointTally<'b> {
    binning: &'b Binning,
    /// `TABLE` counters; hot loops re-slice it to `[..TABLE]` so indices below 2^16 need no checks.
    table: Vec<u32>,
    pending: usize,
    /// Flushed counts of the first `used` counters; empty until the first flush.
    totals: Vec<u64>,
}

impl<'b> JointTally<'b> {
    fn new(binning: &'b Binning) -> Self {
        Self {
            binning,
            table: vec![0; TABLE],
            pending: 0,
            totals: Vec::new(),
        }
    }

    fn reserve(&mut self, pixels: usize) {
        if self.pending + pixels > FLUSH_PIXELS {
            self.totals.resize(self.binning.used, 0);
            for (t, n) in self.totals.iter_mut().zip(self.table.iter_mut()) {
                *t += u64::from(*n);
                *n = 0;
            }
            self.pending = 0;
        }
        self.pending += pixels;
    }

    /// Counts pixel pairs of two equally long contiguous runs.
    fn add_slices(&mut self, a: &[u8], b: &[u8]) {
        debug_assert_eq!(a.len(), b.len());
        for (pa, pb) in a.chunks(FLUSH_PIXELS).zip(b.chunks(FLUSH_PIXELS)) {
            self.reserve(pa.len());
            let (table, binning) = (&mut self.table[..TABLE], self.binning);
            if binning.bins == BINS {
                for (&x, &y) in pa.iter().zip(pb) {
                    table[(usize::from(x) << 8) | usize::from(y)] += 1;
                }
                continue;
            }
            let (ca, cb) = (pa.chunks_exact(LANES), pb.chunks_exact(LANES));
            let (ra, rb) = (ca.remainder(), cb.remainder());
            for (qa, qb) in ca.zip(cb) {
                for lane in 0..LANES {
                    table[binning.index(lane, qa[lane], qb[lane])] += 1;
                }
            }
            for (&x, &y) in ra.iter().zip(rb) {
                table[binning.index(0, x, y)] += 1;
            }
        }
    }

    /// Counts the pixel pairs of two equally long rows of any strides.
    fn add_rows(&mut self, a: ArrayView1<'_, u8>, b: ArrayView1<'_, u8>) {
        if let Some((sa, sb)) = paired_memory(&a, &b) {
            self.add_slices(sa, sb);
            return;
        }
        for (pa, pb) in a
            .axis_chunks_iter(Axis(0), FLUSH_PIXELS)
            .zip(b.axis_chunks_iter(Axis(0), FLUSH_PIXELS))
        {
            self.reserve(pa.len());
            let (table, binning) = (&mut self.table[..TABLE], self.binning);
            for (i, (&x, &y)) in pa.iter().zip(pb.iter()).enumerate() {
                table[binning.index(i % LANES, x, y)] += 1;
            }
        }
    }

    /// Adds these counts, with the lanes folded together, to a `bins × bins` table.
    fn add_to(&self, joint: &mut [u64]) {
        let square = joint.len();
        for lane in self.table[..self.binning.used].chunks_exact(square) {
            for (j, n) in joint.iter_mut().zip(lane) {
                *j += u64::from(*n);
            }
        }
        for lane in self.totals.chunks_exact(square) {
            for (j, n) in joint.iter_mut().zip(lane) {
                *j += n;
            }
        }
    }
}

/// The memory of two equally shaped views in memory order, if both are contiguous with equal
/// strides, so that equal offsets hold the same pixel position.
fn paired_memory<'a, D: Dimension>(
    a: &ArrayView<'a, u8, D>,
    b: &ArrayView<'a, u8, D>,
) -> Option<(&'a [u8], &'a [u8])> {
    if a.strides() != b.strides() {
        return None;
    }
    a.to_slice_memory_order().zip(b.to_slice_memory_order())
}

/// Counts validated images into a row-major `bins × bins` table, in blocks shared among
/// threads: blocks of memory if both images are contiguous alike, else blocks of rows.
fn count_pairs(a: ArrayView2<'_, u8>, b: ArrayView2<'_, u8>, binning: &Binning) -> Vec<u64> {
    let (height, width) = a.dim();
    let small = height * width < PARALLEL_PIXELS;
    let init = || JointTally::new(binning);
    let parts = if let Some((sa, sb)) = paired_memory(&a, &b) {
        let block = if small { sa.len() } else { BLOCK_PIXELS };
        fold_blocks(sa.len().div_ceil(block), init, |tally, k| {
            let range = k * block..((k + 1) * block).min(sa.len());
            tally.add_slices(&sa[range.clone()], &sb[range]);
        })
    } else {
        let rows = if small {
            height
        } else {
            (BLOCK_PIXELS / width).clamp(1, height)
        };
        fold_blocks(height.div_ceil(rows), init, |tally, k| {
            for r in k * rows..((k + 1) * rows).min(height) {
                tally.add_rows(a.row(r), b.row(r));
            }
        })
    };
    let mut joint = vec![0; binning.bins * binning.bins];
    for part in &parts {
        part.add_to(&mut joint);
    }
    joint
}

fn check_pair(a: &ArrayView2<'_, u8>, b: &ArrayView2<'_, u8>) -> Result<(), TextureError> {
    if a.dim() != b.dim() {
        return Err(TextureError::ShapeMismatch {
            a: a.dim(),
            b: b.dim(),
        });
    }
    if a.is_empty() {
        return Err(TextureError::EmptyImage {
            height: a.nrows(),
            width: a.ncols(),
        });
    }
    Ok(())
}

/// The joint intensity histogram `H[i, j]`: the number of pixel positions where
/// `bin(a) = i` and `bin(b) = j`, with `bin(v) = floor(v · bins / 256)`; shape `(bins, bins)`.
///
/// `a` and `b` are gray images of equal shape and any strides. `bins` must divide 256 or be
/// 10; `bins = 10` matches NumPy's `histogram2d(a.ravel(), b.ravel(), range=((0, 256), (0, 256)))`.
///
/// # Examples
/// ```
/// use ndarray::array;
/// let a = array![[0u8, 128], [255, 255]];
/// let b = array![[0u8, 0], [255, 64]];
/// let h = gtslam_texture::joint_histogram(a.view(), b.view(), 2)?;
/// assert_eq!(h, array![[1u64, 0], [2, 1]]);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn joint_histogram(
    a: ArrayView2<'_, u8>,
    b: ArrayView2<'_, u8>,
    bins: usize,
) -> Result<Array2<u64>, TextureError> {
    let binning = Binning::new(bins)?;
    check_pair(&a, &b)?;
    let joint = count_pairs(a, b, &binning);
    Ok(Array2::from_shape_fn((bins, bins), |(i, j)| {
        joint[i * bins + j]
    }))
}

/// `2‖S‖²` and `2‖A‖²` of a row-major `bins × bins` count matrix, exactly, over its upper
/// triangle: `2‖S‖² = 2 Σ_i H_ii² + Σ_{i<j} (H_ij + H_ji)²` and `2‖A‖² = Σ_{i<j} (H_ij − H_ji)²`.
/// `T` must hold `2 N²` for `N` counted pixels.
fn doubled_square_norms<T>(joint: &[u64], bins: usize) -> (T, T)
where
    T: Copy + From<u64> + Add<Output = T> + Mul<Output = T>,
{
    let (mut sym, mut anti) = (T::from(0), T::from(0));
    for i in 0..bins {
        let d = T::from(joint[i * bins + i]);
        sym = sym + T::from(2) * d * d;
        for j in i + 1..bins {
            let (upper, lower) = (joint[i * bins + j], joint[j * bins + i]);
            let (sum, diff) = (T::from(upper + lower), T::from(upper.abs_diff(lower)));
            sym = sym + sum * sum;
            anti = anti + diff * diff;
        }
    }
    (sym, anti)
}

/// The JIH score `‖S‖ / (‖S‖ + ‖A‖)` (the paper's formula simplified) of `pixels` counts.
fn symmetry_score(joint: &[u64], bins: usize, pixels: usize) -> f64 {
    // 2 N² fits in u64 for N <= 2^31; u128 arithmetic is twice as slow.
    let (sym, anti) = if pixels <= 1 << 31 {
        let (s, a) = doubled_square_norms::<u64>(joint, bins);
        (s as f64, a as f64)
    } else {
        let (s, a) = doubled_square_norms::<u128>(joint, bins);
        (s as f64, a as f64)
    };
    let (s, a) = (sym.sqrt(), anti.sqrt());
    s / (s + a)
}

/// The paper's JIH score of two gray images: the symmetry of their [`joint_histogram`].
///
/// With `S = (H + Hᵀ) / 2`, `A = (H − Hᵀ) / 2` and Frobenius norms,
/// `JIH = ½((‖S‖ − ‖A‖) / (‖S‖ + ‖A‖) + 1) = ‖S‖ / (‖S‖ + ‖A‖)`, with the squared norms summed
/// exactly in integers. It is 1 for a symmetric `H` (e.g. identical images). Since counts are
/// non-negative, `‖S‖ ≥ ‖A‖`, so the score lies in `[0.5, 1]`; 0.5 is reached when no pair of
/// bins is seen in both orders (e.g. `b = a + 128` for `a < 128`).
///
/// # Examples
/// ```
/// use ndarray::Array2;
/// let a = Array2::<u8>::from_shape_fn((4, 5), |(i, j)| (i * 50 + j) as u8);
/// assert_eq!(gtslam_texture::jih_score(a.view(), a.view(), 256)?, 1.0);
/// let b = a.mapv(|v| v + 100);
/// assert_eq!(gtslam_texture::jih_score(a.view(), b.view(), 256)?, 0.5);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn jih_score(
    a: ArrayView2<'_, u8>,
    b: ArrayView2<'_, u8>,
    bins: usize,
) -> Result<f64, TextureError> {
    let binning = Binning::new(bins)?;
    check_pair(&a, &b)?;
    Ok(symmetry_score(&count_pairs(a, b, &binning), bins, a.len()))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact scores are the point of these tests
mod tests {
    use super::*;
    use ndarray::{Array2, Slice};
    use proptest::prelude::*;

    fn image(h: usize, w: usize, seed: u64) -> Array2<u8> {
        let mut state = seed | 1;
        Array2::from_shape_simple_fn((h, w), || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 56) as u8
        })
    }

    fn naive(a: ArrayView2<'_, u8>, b: ArrayView2<'_, u8>, bins: usize) -> Array2<u64> {
        let mut h = Array2::zeros((bins, bins));
        for (&x, &y) in a.iter().zip(b.iter()) {
            h[[usize::from(x) * bins / 256, usize::from(y) * bins / 256]] += 1;
        }
        h
    }

    /// The paper's formula, literally, in floating point.
    fn naive_score(h: &Array2<u64>) -> f64 {
        let h = h.mapv(|n| n as f64);
        let sym = (&h + &h.t()) / 2.0;
        let anti = (&h - &h.t()) / 2.0;
        let (s, a) = (
            sym.iter().map(|v| v * v).sum::<f64>().sqrt(),
            anti.iter().map(|v| v * v).sum::<f64>().sqrt(),
        );
        0.5 * ((s - a) / (s + a) + 1.0)
    }

    #[test]
    fn joint_histogram_matches_naive_for_every_layout() -> Result<(), TextureError> {
        let a = image(300, 259, 1);
        let b = image(300, 259, 2);
        let flip = Slice::new(0, None, -1);
        // Transposed content in row-major memory: strides differ from `a.t()`'s.
        let b_t = b.t().as_standard_layout().into_owned();
        let pairs = [
            (a.view(), b.view()),
            (a.slice_axis(Axis(0), flip), b.slice_axis(Axis(0), flip)),
            (
                a.slice_axis(Axis(0), Slice::new(1, Some(290), 2))
                    .slice_axis_move(Axis(1), Slice::from(5..)),
                b.slice_axis(Axis(0), Slice::new(0, Some(289), 2))
                    .slice_axis_move(Axis(1), Slice::from(..254)),
            ),
            (a.view(), b.slice_axis(Axis(1), flip)),
            (a.slice_axis(Axis(1), flip), b.slice_axis(Axis(1), flip)),
            (a.t(), b.t()),
            (a.t(), b_t.view()),
        ];
        for bins in [1, 2, 4, 10, 16, 64, 128, 256] {
            for (va, vb) in &pairs {
                let h = joint_histogram(va.view(), vb.view(), bins)?;
                assert_eq!(h, naive(va.view(), vb.view(), bins), "bins {bins}");
                let score = jih_score(va.view(), vb.view(), bins)?;
                assert!((score - naive_score(&h)).abs() < 1e-12);
            }
        }
        Ok(())
    }

    #[test]
    fn ten_bins_follow_numpy_edges() -> Result<(), TextureError> {
        // np.histogram2d(range=(0, 256), bins=10) edges are multiples of 25.6.
        let values = Array2::from_shape_fn((1, 256), |(_, j)| j as u8);
        let h = joint_histogram(values.view(), values.view(), 10)?;
        let diag: Vec<u64> = (0..10).map(|i| h[[i, i]]).collect();
        assert_eq!(diag, [26, 26, 25, 26, 25, 26, 26, 25, 26, 25]);
        Ok(())
    }

    #[test]
    fn flushes_before_u32_overflow() {
        let binning = Binning::new(2).unwrap_or_else(|e| panic!("{e}"));
        let mut tally = JointTally::new(&binning);
        tally.table[3] = u32::MAX;
        tally.pending = FLUSH_PIXELS;
        tally.add_slices(&[200], &[200]);
        let mut joint = vec![0; 4];
        tally.add_to(&mut joint);
        assert_eq!(joint, [0, 0, 0, u64::from(u32::MAX) + 1]);
    }

    #[test]
    fn wide_and_narrow_norms_agree() -> Result<(), TextureError> {
        let h = joint_histogram(image(50, 60, 1).view(), image(50, 60, 2).view(), 16)?;
        let joint: Vec<u64> = h.iter().copied().collect();
        let (s64, a64) = doubled_square_norms::<u64>(&joint, 16);
        let (s128, a128) = doubled_square_norms::<u128>(&joint, 16);
        assert_eq!((u128::from(s64), u128::from(a64)), (s128, a128));
        assert_eq!(
            symmetry_score(&joint, 16, 3000),
            symmetry_score(&joint, 16, usize::MAX)
        );
        Ok(())
    }

    #[test]
    fn extreme_scores() -> Result<(), TextureError> {
        let a = image(64, 64, 5);
        assert_eq!(jih_score(a.view(), a.view(), 10)?, 1.0);
        let low = a.mapv(|v| v / 2);
        let high = low.mapv(|v| v + 128);
        assert_eq!(jih_score(low.view(), high.view(), 256)?, 0.5);
        let black = Array2::<u8>::zeros((3, 3));
        let white = Array2::<u8>::from_elem((3, 3), 255);
        assert_eq!(jih_score(black.view(), white.view(), 256)?, 0.5);
        assert_eq!(jih_score(black.view(), white.view(), 1)?, 1.0);
        Ok(())
    }

    #[test]
    fn rejects_bad_arguments() {
        let a = Array2::<u8>::zeros((4, 5));
        let b = Array2::<u8>::zeros((5, 4));
        assert_eq!(
            jih_score(a.view(), b.view(), 256),
            Err(TextureError::ShapeMismatch {
                a: (4, 5),
                b: (5, 4)
            })
        );
        for bins in [0, 3, 100, 257, 512] {
            assert_eq!(
                jih_score(a.view(), a.view(), bins),
                Err(TextureError::InvalidBins(bins))
            );
        }
        let empty = Array2::<u8>::zeros((0, 5));
        assert!(matches!(
            jih_score(empty.view(), empty.view(), 256),
            Err(TextureError::EmptyImage { .. })
        ));
    }

    proptest! {
        #[test]
        fn score_of_itself_is_one(h in 1usize..30, w in 1usize..30, seed in any::<u64>(),
                                  bins in prop::sample::select(vec![1usize, 8, 10, 256])) {
            let a = image(h, w, seed);
            prop_assert_eq!(jih_score(a.view(), a.view(), bins).ok(), Some(1.0));
        }

        #[test]
        fn score_is_symmetric_and_bounded(h in 1usize..30, w in 1usize..30,
                                          sa in any::<u64>(), sb in any::<u64>()) {
            let (a, b) = (image(h, w, sa), image(h, w, sb));
            let ab = jih_score(a.view(), b.view(), 256).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let ba = jih_score(b.view(), a.view(), 256).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(ab, ba);
            prop_assert!((0.5..=1.0).contains(&ab));
        }
    }
}
