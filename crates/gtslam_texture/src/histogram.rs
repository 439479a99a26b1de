//! Per-channel 256-bin intensity histograms of uint8 images, and their pooled accumulation.
//!
//! Counting is exact and independent of the thread count. The hot loop spreads each channel over
//! [`LANES`] sub-histograms, so that runs of equal neighbouring pixels (common in real textures)
//! do not serialise on one counter, and counts in `u32` that are flushed into `u64` totals well
//! before they could overflow.

use ndarray::{Array2, ArrayView, ArrayView2, ArrayView3, Axis, Dimension, Slice};

use crate::error::TextureError;
use crate::parallel::fold_blocks;

/// Number of bins of an intensity histogram: one per uint8 value.
pub const BINS: usize = 256;

/// Sub-histograms per channel in the counting loop.
const LANES: usize = 4;
/// Pixels counted into the `u32` sub-histograms between flushes (each lane stays below 2^32).
const FLUSH_PIXELS: usize = 1 << 24;
/// Images with fewer pixels are counted on the calling thread only.
const PARALLEL_PIXELS: usize = 1 << 16;
/// Pixels in a block of rows that one thread counts at a time.
const BLOCK_PIXELS: usize = 1 << 15;

/// Exact per-channel counts; `u32` sub-histograms flushed into `u64` totals.
struct Tally<const C: usize> {
    lanes: [[[u32; BINS]; LANES]; C],
    pending: usize,
    totals: [[u64; BINS]; C],
}

impl<const C: usize> Tally<C> {
    fn new() -> Self {
        Self {
            lanes: [[[0; BINS]; LANES]; C],
            pending: 0,
            totals: [[0; BINS]; C],
        }
    }

    /// Makes room for `pixels` more pixels (at most [`FLUSH_PIXELS`]) in the sub-histograms.
    fn reserve(&mut self, pixels: usize) {
        debug_assert!(pixels <= FLUSH_PIXELS);
        if self.pending + pixels > FLUSH_PIXELS {
            self.flush();
        }
        self.pending += pixels;
    }

    fn flush(&mut self) {
        for (total, lanes) in self.totals.iter_mut().zip(self.lanes.iter_mut()) {
            for lane in lanes.iter_mut() {
                for (t, l) in total.iter_mut().zip(lane.iter_mut()) {
                    *t += u64::from(*l);
                    *l = 0;
                }
            }
        }
        self.pending = 0;
    }

    /// Counts interleaved pixels `[c0, c1, .., c0, c1, ..]` (length a multiple of `C`).
    fn add_interleaved(&mut self, data: &[u8]) {
        for piece in data.chunks(FLUSH_PIXELS * C) {
            self.reserve(piece.len() / C);
            let mut quads = piece.chunks_exact(LANES * C);
            for quad in &mut quads {
                for (lane, pixel) in quad.chunks_exact(C).enumerate() {
                    for (c, &v) in pixel.iter().enumerate() {
                        self.lanes[c][lane][usize::from(v)] += 1;
                    }
                }
            }
            for pixel in quads.remainder().chunks_exact(C) {
                for (c, &v) in pixel.iter().enumerate() {
                    self.lanes[c][0][usize::from(v)] += 1;
                }
            }
        }
    }

    /// Counts one image row `(W, C)` of any strides. Each channel is split into [`LANES`]
    /// segments walked side by side, one sub-histogram each.
    fn add_strided(&mut self, row: ArrayView2<'_, u8>) {
        for piece in row.axis_chunks_iter(Axis(0), FLUSH_PIXELS) {
            self.reserve(piece.nrows());
            for (c, [t0, t1, t2, t3]) in self.lanes.iter_mut().enumerate() {
                let column = piece.column(c);
                let quarter = column.len() / LANES;
                let segment = |k: usize| column.slice_axis(Axis(0), Slice::from(k * quarter..));
                let (s0, s1, s2, s3) = (segment(0), segment(1), segment(2), segment(3));
                for (((&v0, &v1), &v2), &v3) in s0.iter().zip(&s1).zip(&s2).zip(&s3).take(quarter) {
                    t0[usize::from(v0)] += 1;
                    t1[usize::from(v1)] += 1;
                    t2[usize::from(v2)] += 1;
                    t3[usize::from(v3)] += 1;
                }
                for &v in s3.iter().skip(quarter) {
                    t3[usize::from(v)] += 1;
                }
            }
        }
    }

    fn finish(mut self) -> [[u64; BINS]; C] {
        self.flush();
        self.totals
    }
}

fn sum_counts<const C: usize>(mut a: [[u64; BINS]; C], b: [[u64; BINS]; C]) -> [[u64; BINS]; C] {
    for (ra, rb) in a.iter_mut().zip(b.iter()) {
        for (x, y) in ra.iter_mut().zip(rb.iter()) {
            *x += y;
        }
    }
    a
}

/// The memory of `view` as one run of interleaved pixels `[c0, c1, .., c0, c1, ..]` in memory
/// order, if it is laid out so (the order of pixels does not matter to a histogram).
fn interleaved<'a, D: Dimension>(
    view: &ArrayView<'a, u8, D>,
    channel_axis: usize,
) -> Option<&'a [u8]> {
    let unit = view.len_of(Axis(channel_axis)) == 1 || view.strides()[channel_axis] == 1;
    unit.then(|| view.to_slice_memory_order()).flatten()
}

/// Counts a validated `(H, W, C)` image in blocks shared among threads: blocks of memory if the
/// image is one interleaved run (contiguous, flipped or transposed), else blocks of rows.
fn count_channels<const C: usize>(image: ArrayView3<'_, u8>) -> [[u64; BINS]; C] {
    let (height, width, _) = image.dim();
    let small = height * width < PARALLEL_PIXELS;
    let parts = if let Some(data) = interleaved(&image, 2) {
        let block = if small { data.len() } else { BLOCK_PIXELS * C };
        fold_blocks(data.len().div_ceil(block), Tally::<C>::new, |tally, k| {
            tally.add_interleaved(&data[k * block..((k + 1) * block).min(data.len())]);
        })
    } else {
        let rows = if small {
            height
        } else {
            (BLOCK_PIXELS / width).clamp(1, height)
        };
        fold_blocks(height.div_ceil(rows), Tally::<C>::new, |tally, k| {
            for r in k * rows..((k + 1) * rows).min(height) {
                let row = image.index_axis(Axis(0), r);
                match interleaved(&row, 1) {
                    Some(data) => tally.add_interleaved(data),
                    None => tally.add_strided(row),
                }
            }
        })
    };
    parts
        .into_iter()
        .map(Tally::finish)
        .fold([[0; BINS]; C], sum_counts)
}

/// Checks that `image` is non-empty with 1 to 4 channels and returns its channel count.
fn check_image(image: &ArrayView3<'_, u8>) -> Result<usize, TextureError> {
    let (height, width, channels) = image.dim();
    if !(1..=4).contains(&channels) {
        return Err(TextureError::ChannelCount { channels });
    }
    if height == 0 || width == 0 {
        return Err(TextureError::EmptyImage { height, width });
    }
    Ok(channels)
}

/// Counts the pixels of each intensity per channel: `counts[c][v]`, shape `(C, 256)`.
///
/// `image` is `(H, W, C)` with `1 <= C <= 4` and any strides; a gray image is `(H, W, 1)`.
///
/// # Examples
/// ```
/// use ndarray::Array3;
/// let image = Array3::<u8>::from_elem((2, 3, 1), 7);
/// let counts = gtslam_texture::histogram_counts(image.view())?;
/// assert_eq!(counts[[0, 7]], 6);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn histogram_counts(image: ArrayView3<'_, u8>) -> Result<Array2<u64>, TextureError> {
    let channels = check_image(&image)?;
    let rows: Vec<[u64; BINS]> = match channels {
        1 => count_channels::<1>(image).to_vec(),
        2 => count_channels::<2>(image).to_vec(),
        3 => count_channels::<3>(image).to_vec(),
        _ => count_channels::<4>(image).to_vec(),
    };
    Ok(Array2::from_shape_fn((channels, BINS), |(c, v)| rows[c][v]))
}

/// The normalised intensity distribution of each channel, shape `(C, 256)`: counts / pixels.
///
/// # Examples
/// ```
/// use ndarray::Array3;
/// let mut image = Array3::<u8>::zeros((2, 2, 3));
/// image[[0, 0, 1]] = 255;
/// let p = gtslam_texture::histograms(image.view())?;
/// assert_eq!((p[[1, 0]], p[[1, 255]]), (0.75, 0.25));
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn histograms(image: ArrayView3<'_, u8>) -> Result<Array2<f64>, TextureError> {
    let pixels = (image.dim().0 * image.dim().1) as u64;
    Ok(normalise(histogram_counts(image)?.view(), pixels))
}

/// Counts divided by the pixels per channel: one distribution per row.
pub(crate) fn normalise(counts: ArrayView2<'_, u64>, pixels: u64) -> Array2<f64> {
    let pixels = pixels as f64;
    counts.mapv(|n| n as f64 / pixels)
}

/// Fails unless a histogram array of shape `(rows, cols)` is `(C, 256)` with `1 <= C <= 4`.
pub(crate) fn check_shape(
    name: &'static str,
    (rows, cols): (usize, usize),
) -> Result<(), TextureError> {
    if !(1..=4).contains(&rows) || cols != BINS {
        return Err(TextureError::HistogramShape { name, rows, cols });
    }
    Ok(())
}

/// Checks that `counts` is `(C, 256)` with `1 <= C <= 4` and that every row has the same sum
/// (as counts of whole images do); returns that sum, the pixels per channel.
pub(crate) fn check_counts(counts: ArrayView2<'_, u64>) -> Result<u64, TextureError> {
    check_shape("counts", counts.dim())?;
    let sums = counts
        .rows()
        .into_iter()
        .map(|row| row.iter().try_fold(0u64, |s, &n| s.checked_add(n)))
        .collect::<Option<Vec<u64>>>()
        .ok_or(TextureError::CountOverflow)?;
    if sums.iter().any(|&s| s != sums[0]) {
        return Err(TextureError::UnequalCounts { sums });
    }
    Ok(sums[0])
}

/// Pooled per-channel intensity counts over many images, without storing the images.
///
/// This is the KLD baseline of a session: [`add`](Self::add) every image of the session, then
/// take the [`distribution`](Self::distribution). The channel count is fixed by the first image
/// (or by [`from_counts`](Self::from_counts)); the counts can be saved and restored exactly.
///
/// # Examples
/// ```
/// use ndarray::Array3;
/// use gtslam_texture::HistogramAccumulator;
/// let mut acc = HistogramAccumulator::new();
/// acc.add(Array3::<u8>::from_elem((2, 2, 3), 10).view())?;
/// acc.add(Array3::<u8>::from_elem((2, 2, 3), 20).view())?;
/// let q = acc.distribution()?;
/// assert_eq!((q[[2, 10]], q[[2, 20]]), (0.5, 0.5));
/// let saved = acc.counts().map(|c| c.to_owned()).unwrap_or_default();
/// let restored = HistogramAccumulator::from_counts(saved)?;
/// assert_eq!(restored.distribution()?, q);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HistogramAccumulator {
    counts: Option<Array2<u64>>,
    images: u64,
}

impl HistogramAccumulator {
    /// An empty accumulator; its channel count is set by the first image.
    pub fn new() -> Self {
        Self::default()
    }

    /// Restores an accumulator from saved `(C, 256)` counts, `1 <= C <= 4`.
    ///
    /// Every row must have the same sum, as counts of whole images do. The restored accumulator
    /// reports 0 [`images`](Self::images): that count covers only images added to this object.
    pub fn from_counts(counts: Array2<u64>) -> Result<Self, TextureError> {
        check_counts(counts.view())?;
        Ok(Self {
            counts: Some(counts),
            images: 0,
        })
    }

    /// Adds the pixels of one image `(H, W, C)` (any strides) to the pooled counts.
    pub fn add(&mut self, image: ArrayView3<'_, u8>) -> Result<(), TextureError> {
        self.add_counts(histogram_counts(image)?)
    }

    /// Adds one image given by its [`histogram_counts`] (e.g. counted on another thread): the
    /// same as [`add`](Self::add) of that image. Nothing changes on error (shape, unequal row
    /// sums, no pixels, channel mismatch or overflow).
    pub fn add_counts(&mut self, counts: Array2<u64>) -> Result<(), TextureError> {
        let mut one = Self::from_counts(counts)?;
        if one.pixels() == 0 {
            return Err(TextureError::EmptyCounts);
        }
        one.images = 1;
        self.merge(&one)
    }

    /// Adds the counts and image count of `other`, e.g. one accumulated on another thread.
    ///
    /// Nothing changes on error (channel mismatch or overflow).
    pub fn merge(&mut self, other: &Self) -> Result<(), TextureError> {
        let Some(theirs) = &other.counts else {
            return Ok(());
        };
        let images = self
            .images
            .checked_add(other.images)
            .ok_or(TextureError::CountOverflow)?;
        let merged = match &self.counts {
            None => theirs.clone(),
            Some(ours) => {
                if ours.nrows() != theirs.nrows() {
                    return Err(TextureError::ChannelMismatch {
                        expected: ours.nrows(),
                        got: theirs.nrows(),
                    });
                }
                let sum: Option<Vec<u64>> = ours
                    .iter()
                    .zip(theirs.iter())
                    .map(|(a, b)| a.checked_add(*b))
                    .collect();
                let sum = sum.ok_or(TextureError::CountOverflow)?;
                Array2::from_shape_fn(ours.dim(), |(c, v)| sum[c * BINS + v])
            }
        };
        self.counts = Some(merged);
        self.images = images;
        Ok(())
    }

    /// The pooled counts `(C, 256)`, or `None` before the first image.
    pub fn counts(&self) -> Option<ArrayView2<'_, u64>> {
        self.counts.as_ref().map(|c| c.view())
    }

    /// The pooled distribution `(C, 256)`: each channel's counts divided by their sum.
    pub fn distribution(&self) -> Result<Array2<f64>, TextureError> {
        let counts = self.counts.as_ref().ok_or(TextureError::EmptyAccumulator)?;
        let pixels = counts.row(0).sum();
        if pixels == 0 {
            return Err(TextureError::EmptyAccumulator);
        }
        Ok(normalise(counts.view(), pixels))
    }

    /// The channel count, or `None` before the first image.
    pub fn channels(&self) -> Option<usize> {
        self.counts.as_ref().map(ndarray::ArrayBase::nrows)
    }

    /// The number of images added (with [`add`](Self::add) or [`merge`](Self::merge)).
    pub fn images(&self) -> u64 {
        self.images
    }

    /// The number of pixels per channel pooled so far.
    pub fn pixels(&self) -> u64 {
        self.counts.as_ref().map_or(0, |c| c.row(0).sum())
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values are the point of these tests
mod tests {
    use super::*;
    use ndarray::Array3;
    use proptest::prelude::*;

    /// A deterministic pseudo-random image (xorshift), textured enough to fill many bins.
    fn image(h: usize, w: usize, c: usize, seed: u64) -> Array3<u8> {
        let mut state = seed | 1;
        Array3::from_shape_simple_fn((h, w, c), || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 56) as u8
        })
    }

    /// The obvious per-pixel count, the reference for the optimised paths.
    fn naive(image: ArrayView3<'_, u8>) -> Array2<u64> {
        let mut counts = Array2::zeros((image.dim().2, BINS));
        for ((_, _, c), &v) in image.indexed_iter() {
            counts[[c, usize::from(v)]] += 1;
        }
        counts
    }

    #[test]
    fn counts_match_naive_for_every_layout() -> Result<(), TextureError> {
        for c in 1..=4 {
            // Large enough for the parallel path, odd sizes for the remainder loops.
            let img = image(301, 257, c, 3 + c as u64);
            let crop = img
                .slice_axis(Axis(0), Slice::new(10, Some(200), 1))
                .slice_axis_move(Axis(1), Slice::new(3, Some(250), 3));
            let views = [
                img.view(),
                img.slice_axis(Axis(0), Slice::new(0, None, -1)),
                crop,
                img.slice_axis(Axis(1), Slice::new(0, None, -2)),
                img.slice_axis(Axis(1), Slice::new(0, None, -1)),
                img.slice_axis(Axis(2), Slice::new(0, None, -1)),
                img.view().permuted_axes([1, 0, 2]),
            ];
            for view in views {
                assert_eq!(histogram_counts(view)?, naive(view));
            }
            let channel = img.slice_axis(Axis(2), Slice::from(c - 1..c));
            assert_eq!(histogram_counts(channel)?, naive(channel));
        }
        Ok(())
    }

    #[test]
    fn gray_image_from_inserted_axis() -> Result<(), TextureError> {
        let gray = image(50, 40, 1, 9).index_axis_move(Axis(2), 0);
        let view = gray.view().insert_axis(Axis(2));
        assert_eq!(histogram_counts(view)?, naive(view));
        Ok(())
    }

    #[test]
    fn flushes_before_u32_overflow() {
        let mut tally = Tally::<1>::new();
        tally.lanes[0][0][5] = u32::MAX - 1;
        tally.pending = FLUSH_PIXELS;
        tally.add_interleaved(&[5, 5, 5, 5]);
        assert_eq!(tally.finish()[0][5], u64::from(u32::MAX) + 3);
    }

    #[test]
    fn rejects_bad_images() {
        let empty = Array3::<u8>::zeros((0, 4, 3));
        assert_eq!(
            histograms(empty.view()),
            Err(TextureError::EmptyImage {
                height: 0,
                width: 4
            })
        );
        let five = Array3::<u8>::zeros((2, 2, 5));
        assert_eq!(
            histograms(five.view()),
            Err(TextureError::ChannelCount { channels: 5 })
        );
    }

    #[test]
    fn accumulator_pools_and_round_trips() -> Result<(), TextureError> {
        let a = image(20, 30, 3, 1);
        let b = image(7, 11, 3, 2);
        let mut acc = HistogramAccumulator::new();
        assert_eq!(acc.channels(), None);
        assert_eq!(acc.distribution(), Err(TextureError::EmptyAccumulator));
        acc.add(a.view())?;
        acc.add(b.view())?;
        assert_eq!(
            (acc.channels(), acc.images(), acc.pixels()),
            (Some(3), 2, 677)
        );
        let expected = naive(a.view()) + naive(b.view());
        assert_eq!(acc.counts(), Some(expected.view()));
        let restored = HistogramAccumulator::from_counts(expected)?;
        assert_eq!(restored.images(), 0);
        assert_eq!(restored.distribution()?, acc.distribution()?);
        Ok(())
    }

    #[test]
    fn add_counts_is_add() -> Result<(), TextureError> {
        let (a, b) = (image(20, 30, 3, 1), image(7, 11, 3, 2));
        let mut by_image = HistogramAccumulator::new();
        by_image.add(a.view())?;
        by_image.add(b.view())?;
        let mut by_counts = HistogramAccumulator::new();
        by_counts.add_counts(histogram_counts(a.view())?)?;
        by_counts.add_counts(histogram_counts(b.view())?)?;
        assert_eq!(by_counts, by_image);
        let before = by_counts.clone();
        let mut unequal = Array2::<u64>::zeros((3, 256));
        unequal[[0, 0]] = 1;
        assert!(by_counts.add_counts(unequal).is_err());
        assert!(by_counts.add_counts(Array2::zeros((1, 256))).is_err());
        assert_eq!(
            by_counts.add_counts(Array2::zeros((3, 256))),
            Err(TextureError::EmptyCounts)
        );
        assert_eq!(by_counts, before);
        Ok(())
    }

    #[test]
    fn accumulator_rejects_mismatch_and_bad_counts() -> Result<(), TextureError> {
        let mut acc = HistogramAccumulator::new();
        acc.add(image(4, 4, 3, 1).view())?;
        let before = acc.clone();
        assert_eq!(
            acc.add(image(4, 4, 1, 1).view()),
            Err(TextureError::ChannelMismatch {
                expected: 3,
                got: 1
            })
        );
        assert_eq!(acc, before);
        assert!(matches!(
            HistogramAccumulator::from_counts(Array2::zeros((5, 256))),
            Err(TextureError::HistogramShape { rows: 5, .. })
        ));
        assert!(matches!(
            HistogramAccumulator::from_counts(Array2::zeros((3, 255))),
            Err(TextureError::HistogramShape { cols: 255, .. })
        ));
        let mut unequal = Array2::zeros((2, 256));
        unequal[[0, 0]] = 1;
        assert!(matches!(
            HistogramAccumulator::from_counts(unequal),
            Err(TextureError::UnequalCounts { .. })
        ));
        let mut huge = Array2::zeros((1, 256));
        huge[[0, 0]] = u64::MAX;
        let mut full = HistogramAccumulator::from_counts(huge)?;
        assert_eq!(
            full.add(image(1, 1, 1, 1).view()),
            Err(TextureError::CountOverflow)
        );
        let zeros = HistogramAccumulator::from_counts(Array2::zeros((1, 256)))?;
        assert_eq!(zeros.distribution(), Err(TextureError::EmptyAccumulator));
        Ok(())
    }

    proptest! {
        #[test]
        fn histogram_rows_sum_to_one(
            h in 1usize..40, w in 1usize..40, c in 1usize..=4, seed in any::<u64>()
        ) {
            let p = histograms(image(h, w, c, seed).view()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            for row in p.rows() {
                prop_assert!((row.sum() - 1.0).abs() < 1e-12);
            }
        }
    }
}
