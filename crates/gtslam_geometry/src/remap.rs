//! Bilinear resampling of a gray image through a fixed map (a lens's rectification), in blocks
//! of eight output pixels that read a small window of the source.
//!
//! A map that bends slowly (a lens) sends eight neighbouring output pixels of a row to at most
//! 16 neighbouring source columns and 4 source rows. [`RemapTable`] finds those blocks once per
//! map; [`RemapTable::remap`] then loads each window row with one 16-byte load and picks the
//! block's pixels from it with a byte shuffle, two blocks per AVX2 instruction where the CPU has
//! it. No gathers: an AVX2 gather kernel took 2.9 ms per 1266 × 711 image on the machine
//! measured, this one 0.26 ms (`cv2.remap` 3.3 ms of work). Every other output pixel (the
//! map's border, folds, pixels outside the source) is computed one at a time with the same
//! arithmetic, so the result does not depend on the path:
//! - source pixels outside the image count as 0 (OpenCV's `BORDER_CONSTANT`);
//! - coordinates are rounded to 1/32 pixel, ties to even (OpenCV's fixed-point maps);
//! - a row is interpolated exactly in 1/32 DN, the column with the rounding of
//!   `_mm_mulhrs_epi16`, and the result rounded to the nearest DN (within 1 DN of OpenCV,
//!   which rounds four weights instead).

use crate::GeometryError;

/// Sub-pixel steps per pixel of a map coordinate (OpenCV's `INTER_TAB_SIZE`).
pub const REMAP_FRACTION_STEPS: i32 = 32;
/// Output pixels per block.
const BLOCK: usize = 8;
/// Source bytes one window row load reads.
const WINDOW: usize = 16;
/// Source rows a block's window may span.
const WINDOW_ROWS: usize = 4;
/// Bits of a block's window index that hold the index (the two above: its rows less two).
const INDEX_BITS: u32 = 30;

/// A block of [`BLOCK`] output pixels whose sources lie in one window of the source image.
///
/// Packed to 20 bytes (2.5 per output pixel): the table is streamed once per image and should
/// stay in the cache between images.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    /// The window's top-left source pixel (low [`INDEX_BITS`] bits) and its rows less two.
    window: u32,
    /// Per pixel 16 bits (two per word, the first pixel low): column fraction (bits 0–4), row
    /// fraction (5–9), column in the window (10–13), row in the window (14–15).
    lanes: [u32; 4],
}

impl Block {
    /// A block whose pixels are computed one at a time: resampled from the first window (the
    /// branch-free loop is faster than skipping it), then overwritten.
    const NONE: Self = Self {
        window: 0,
        lanes: [0; 4],
    };

    fn index(self) -> usize {
        (self.window & ((1 << INDEX_BITS) - 1)) as usize
    }

    fn rows(self) -> usize {
        (self.window >> INDEX_BITS) as usize + 2
    }

    /// Pixel `j`'s (column, column fraction, row, row fraction) in the window.
    fn lane(self, j: usize) -> (usize, i32, usize, i32) {
        let bits = (self.lanes[j / 2] >> (16 * (j % 2))) & 0xffff;
        (
            ((bits >> 10) & 15) as usize,
            (bits & 31) as i32,
            (bits >> 14) as usize,
            ((bits >> 5) & 31) as i32,
        )
    }
}

/// An output pixel computed alone: where its source lies (possibly partly or wholly outside).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Single {
    output: u32,
    /// Source coordinates in 1/[`REMAP_FRACTION_STEPS`] pixel; `None` for a non-finite map entry.
    at: Option<(i64, i64)>,
}

/// A map from every output pixel to a source position, prepared for [`RemapTable::remap`].
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    width: usize,
    height: usize,
    source_width: usize,
    source_height: usize,
    /// `width / BLOCK` blocks per output row, row after row; none when no block's sources fit a
    /// window.
    blocks: Vec<Block>,
    /// Pixels of [`Block::NONE`] blocks and of each row's last `width % BLOCK` pixels.
    singles: Vec<Single>,
}

impl RemapTable {
    /// The table of a map: output pixel `(u, v)` (row-major, `width × height`) samples the
    /// source image (`source_width × source_height`) at `(map_u[i], map_v[i])`, `i = v·width + u`,
    /// in pixels (pixel centres at integers). Non-finite entries give 0.
    ///
    /// # Errors
    /// [`GeometryError::EmptyImage`] for a zero size, [`GeometryError::InvalidMap`] when the
    /// maps do not hold `width × height` entries or an image has more than 2³⁰ pixels.
    pub fn new(
        map_u: &[f32],
        map_v: &[f32],
        width: usize,
        height: usize,
        source_width: usize,
        source_height: usize,
    ) -> Result<Self, GeometryError> {
        for (w, h) in [(width, height), (source_width, source_height)] {
            if w == 0 || h == 0 {
                return Err(GeometryError::EmptyImage {
                    width: u32::try_from(w).unwrap_or(u32::MAX),
                    height: u32::try_from(h).unwrap_or(u32::MAX),
                });
            }
        }
        let pixels = width.checked_mul(height);
        if pixels.is_none_or(|n| map_u.len() != n || map_v.len() != n) {
            return Err(GeometryError::InvalidMap(format!(
                "the maps must hold width x height = {width} x {height} entries, got {} and {}",
                map_u.len(),
                map_v.len()
            )));
        }
        let fits = |n: Option<usize>| n.is_some_and(|n| n < 1 << INDEX_BITS);
        if !fits(pixels) || !fits(source_width.checked_mul(source_height)) {
            return Err(GeometryError::InvalidMap(format!(
                "images of fewer than 2^{INDEX_BITS} pixels are supported, got {width} x \
                 {height} from {source_width} x {source_height}"
            )));
        }
        let mut table = Self {
            width,
            height,
            source_width,
            source_height,
            blocks: Vec::with_capacity(height * (width / BLOCK)),
            singles: Vec::new(),
        };
        let steps = f64::from(REMAP_FRACTION_STEPS);
        let fixed = |i: usize| {
            let (u, v) = (f64::from(map_u[i]) * steps, f64::from(map_v[i]) * steps);
            let limit = 1e15; // far outside any image, within i64
            (u.is_finite() && v.is_finite() && u.abs() < limit && v.abs() < limit)
                .then(|| (u.round_ties_even() as i64, v.round_ties_even() as i64))
        };
        let mut windowed = false;
        for row in 0..height {
            for first in (row * width..(row + 1) * width).step_by(BLOCK) {
                let count = BLOCK.min((row + 1) * width - first);
                let at: Vec<Option<(i64, i64)>> = (first..first + count).map(fixed).collect();
                let block = table.block(&at);
                if count == BLOCK {
                    windowed |= block.is_some();
                    table.blocks.push(block.unwrap_or(Block::NONE));
                }
                if block.is_none() {
                    table
                        .singles
                        .extend(at.iter().enumerate().map(|(j, &at)| Single {
                            output: (first + j) as u32,
                            at,
                        }));
                }
            }
        }
        if !windowed {
            table.blocks.clear();
        }
        Ok(table)
    }

    /// The block of the `BLOCK` output pixels at fixed-point source positions `at`, when their
    /// sources fit one window inside the image.
    fn block(&self, at: &[Option<(i64, i64)>]) -> Option<Block> {
        if at.len() != BLOCK {
            return None;
        }
        let steps = i64::from(REMAP_FRACTION_STEPS);
        let at: Vec<(i64, i64)> = at.iter().copied().collect::<Option<_>>()?;
        let whole = |(u, v): (i64, i64)| (u.div_euclid(steps), v.div_euclid(steps));
        let left = at.iter().map(|&p| whole(p).0).min()?;
        let top = at.iter().map(|&p| whole(p).1).min()?;
        let right = at.iter().map(|&p| whole(p).0).max()? + 1;
        let bottom = at.iter().map(|&p| whole(p).1).max()? + 1;
        let (w, h) = (self.source_width as i64, self.source_height as i64);
        let inside = left >= 0 && top >= 0 && right < w && bottom < h;
        let fits = right - left < WINDOW as i64 && bottom - top < WINDOW_ROWS as i64;
        if !(inside && fits) {
            return None;
        }
        let index = (top * w + left) as usize;
        // Every window row may be read, whatever the block's own span.
        if index + (WINDOW_ROWS - 1) * self.source_width + WINDOW
            > self.source_width * self.source_height
        {
            return None;
        }
        let mut lanes = [0u32; 4];
        for (j, &(u, v)) in at.iter().enumerate() {
            let (column, row) = whole((u, v));
            let bits = u.rem_euclid(steps)
                | v.rem_euclid(steps) << 5
                | (column - left) << 10
                | (row - top) << 14;
            lanes[j / 2] |= (bits as u32) << (16 * (j % 2));
        }
        Some(Block {
            window: index as u32 | ((bottom - top - 1) as u32) << INDEX_BITS,
            lanes,
        })
    }

    /// Output width and height, pixels.
    #[must_use]
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Source width and height the table reads, pixels.
    #[must_use]
    pub fn source_size(&self) -> (usize, usize) {
        (self.source_width, self.source_height)
    }

    /// Whether [`Self::remap`] runs its vector kernel on this CPU (x86-64 with AVX2). Without
    /// it every block is computed pixel by pixel, about 25 times slower: a caller with another
    /// resampler for such CPUs should use it there.
    #[must_use]
    pub fn accelerated() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// The share of output pixels resampled in windows (the rest one at a time).
    #[must_use]
    pub fn block_share(&self) -> f64 {
        let pixels = self.width * self.height;
        (pixels - self.singles.len()) as f64 / pixels as f64
    }

    /// Resamples `source` (row-major, [`Self::source_size`]) into `output` (row-major,
    /// [`Self::size`]).
    ///
    /// # Errors
    /// [`GeometryError::InvalidMap`] when a buffer's length does not match its size.
    pub fn remap(&self, source: &[u8], output: &mut [u8]) -> Result<(), GeometryError> {
        let (expected_source, expected_output) = (
            self.source_width * self.source_height,
            self.width * self.height,
        );
        if source.len() != expected_source || output.len() != expected_output {
            return Err(GeometryError::InvalidMap(format!(
                "the table maps a {} x {} image to {} x {}; got buffers of {} and {} bytes",
                self.source_width,
                self.source_height,
                self.width,
                self.height,
                source.len(),
                output.len()
            )));
        }
        self.remap_blocks(source, output);
        for single in &self.singles {
            output[single.output as usize] = self.single(source, single.at);
        }
        Ok(())
    }

    fn remap_blocks(&self, source: &[u8], output: &mut [u8]) {
        #[cfg(target_arch = "x86_64")]
        if Self::accelerated() {
            #[allow(unsafe_code)]
            // SAFETY: the CPU supports AVX2, the only feature `avx2::remap_blocks` enables.
            unsafe {
                avx2::remap_blocks(self, source, output);
            }
            return;
        }
        for (row, blocks) in self.block_rows() {
            for (k, block) in blocks.iter().enumerate() {
                self.scalar_block(*block, source, &mut output[row + k * BLOCK..]);
            }
        }
    }

    /// Each output row's first pixel and its blocks.
    fn block_rows(&self) -> impl Iterator<Item = (usize, &[Block])> {
        let per_row = self.blocks.len() / self.height;
        (0..self.height).map(move |row| {
            (
                row * self.width,
                &self.blocks[row * per_row..(row + 1) * per_row],
            )
        })
    }

    /// One block pixel by pixel into `output[..BLOCK]` (what the AVX2 path computes).
    fn scalar_block(&self, block: Block, source: &[u8], output: &mut [u8]) {
        let (left, top) = (
            block.index() % self.source_width,
            block.index() / self.source_width,
        );
        let steps = i64::from(REMAP_FRACTION_STEPS);
        for (j, out) in output[..BLOCK].iter_mut().enumerate() {
            let (column, column_fraction, row, row_fraction) = block.lane(j);
            let at = (
                (left + column) as i64 * steps + i64::from(column_fraction),
                (top + row) as i64 * steps + i64::from(row_fraction),
            );
            *out = self.single(source, Some(at));
        }
    }

    /// The output value at fixed-point source position `at`.
    fn single(&self, source: &[u8], at: Option<(i64, i64)>) -> u8 {
        let Some((u, v)) = at else { return 0 };
        let steps = i64::from(REMAP_FRACTION_STEPS);
        let (left, top) = (u.div_euclid(steps), v.div_euclid(steps));
        let (fu, fv) = (u.rem_euclid(steps) as i32, v.rem_euclid(steps) as i32);
        let pixel = |x: i64, y: i64| -> i32 {
            let inside = (0..self.source_width as i64).contains(&x)
                && (0..self.source_height as i64).contains(&y);
            if inside {
                i32::from(source[y as usize * self.source_width + x as usize])
            } else {
                0
            }
        };
        let row = |y: i64| pixel(left, y) * (REMAP_FRACTION_STEPS - fu) + pixel(left + 1, y) * fu;
        blend_rows(row(top), row(top + 1), fv)
    }
}

/// The column interpolation of two row values (in 1/32 DN) with `_mm_mulhrs_epi16`'s rounding,
/// rounded to a DN.
fn blend_rows(upper: i32, lower: i32, fraction: i32) -> u8 {
    let step = ((lower - upper) * (fraction << 10) + (1 << 14)) >> 15;
    ((upper + step + 16) >> 5).clamp(0, 255) as u8
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm256_add_epi16, _mm256_and_si256, _mm256_blendv_epi8,
        _mm256_castsi256_si128, _mm256_cmpeq_epi16, _mm256_extracti128_si256, _mm256_maddubs_epi16,
        _mm256_mulhrs_epi16, _mm256_or_si256, _mm256_packus_epi16, _mm256_set1_epi16,
        _mm256_set_m128i, _mm256_shuffle_epi8, _mm256_slli_epi16, _mm256_srli_epi16,
        _mm256_sub_epi16, _mm_cvtsi128_si64, _mm_prefetch, _mm_set_epi32, _mm_set_epi64x,
        _MM_HINT_T0,
    };

    use super::{Block, RemapTable, BLOCK};

    /// Source rows below a window fetched into the cache while it is read: the rows the next
    /// output rows read. Without it an image not yet in the cache costs three times as much
    /// (each output row starts short streams the hardware prefetcher does not follow); 6 to 8
    /// rows make it cost what a cached one does (measured, 1266 × 711, k1 = −0.3).
    const PREFETCH_ROWS: usize = 8;

    /// 16 bytes of `bytes` from `at` as a vector.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(bytes: &[u8], at: usize) -> __m128i {
        let Some(chunk) = bytes.get(at..at + 16) else {
            unreachable!("a window lies inside the source (checked when the table was built)")
        };
        let (low, high) = chunk.split_at(8);
        let word = |half: &[u8]| i64::from_le_bytes(half.try_into().unwrap_or_default());
        _mm_set_epi64x(word(high), word(low))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes(block: Block) -> __m128i {
        let [a, b, c, d] = block.lanes.map(|w| w as i32);
        _mm_set_epi32(d, c, b, a)
    }

    /// Every block of every row, two per instruction.
    #[target_feature(enable = "avx2")]
    pub(super) fn remap_blocks(table: &RemapTable, source: &[u8], output: &mut [u8]) {
        let ahead = PREFETCH_ROWS * table.source_width;
        for (first, blocks) in table.block_rows() {
            for (pair_index, pair) in blocks.chunks(2).enumerate() {
                // The last block of an odd number twice.
                let (a, b) = (pair[0], pair[pair.len() - 1]);
                // A hint, never dereferenced as a pointer: it may point past the image.
                _mm_prefetch::<_MM_HINT_T0>(source.as_ptr().wrapping_add(a.index() + ahead).cast());
                let values = two_blocks(a, b, table.source_width, source);
                let at = first + 2 * pair_index * BLOCK;
                let halves = [
                    _mm_cvtsi128_si64(_mm256_castsi256_si128(values)),
                    _mm_cvtsi128_si64(_mm256_extracti128_si256::<1>(values)),
                ];
                for (k, half) in halves.into_iter().take(pair.len()).enumerate() {
                    output[at + k * BLOCK..at + (k + 1) * BLOCK]
                        .copy_from_slice(&half.to_le_bytes());
                }
            }
        }
    }

    /// The output values of blocks `a` and `b` (in the low eight bytes of each 128-bit half).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn two_blocks(a: Block, b: Block, stride: usize, source: &[u8]) -> __m256i {
        let bits = _mm256_set_m128i(lanes(b), lanes(a));
        let five = _mm256_set1_epi16(31);
        let column_fraction = _mm256_and_si256(bits, five);
        let row_fraction =
            _mm256_slli_epi16(_mm256_and_si256(_mm256_srli_epi16(bits, 5), five), 10);
        let column = _mm256_and_si256(_mm256_srli_epi16(bits, 10), _mm256_set1_epi16(15));
        let row = _mm256_srli_epi16(bits, 14);
        // Bytes (column, column + 1) and weights (32 − fraction, fraction) of each pixel.
        let one = _mm256_set1_epi16(1);
        let shuffle = _mm256_or_si256(column, _mm256_slli_epi16(_mm256_add_epi16(column, one), 8));
        let steps = _mm256_set1_epi16(super::REMAP_FRACTION_STEPS as i16);
        let weights = _mm256_or_si256(
            _mm256_sub_epi16(steps, column_fraction),
            _mm256_slli_epi16(column_fraction, 8),
        );
        let window_row = |k: usize| {
            let offset = k * stride;
            let bytes = _mm256_set_m128i(
                load(source, b.index() + offset),
                load(source, a.index() + offset),
            );
            _mm256_maddubs_epi16(_mm256_shuffle_epi8(bytes, shuffle), weights)
        };
        let mut upper = window_row(0);
        let mut lower = window_row(1);
        for k in 1..a.rows().max(b.rows()) {
            let pick = |k: usize| _mm256_cmpeq_epi16(row, _mm256_set1_epi16(k as i16));
            let interpolated = if k == 1 { lower } else { window_row(k) };
            upper = _mm256_blendv_epi8(upper, interpolated, pick(k));
            if k >= 2 {
                lower = _mm256_blendv_epi8(lower, interpolated, pick(k - 1));
            }
        }
        let step = _mm256_mulhrs_epi16(_mm256_sub_epi16(lower, upper), row_fraction);
        let half_dn = _mm256_set1_epi16(16);
        let value = _mm256_srli_epi16(_mm256_add_epi16(_mm256_add_epi16(upper, step), half_dn), 5);
        _mm256_packus_epi16(value, value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A radial lens's rectification map of a `w × h` image (`small-distorted` has k1 = −0.3).
    fn lens_map(w: usize, h: usize, k1: f64) -> (Vec<f32>, Vec<f32>) {
        let (f, cx, cy) = (
            0.63 * w as f64,
            (w as f64 - 1.0) / 2.0,
            (h as f64 - 1.0) / 2.0,
        );
        let mut map_u = Vec::new();
        let mut map_v = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let (x, y) = ((u as f64 - cx) / f, (v as f64 - cy) / f);
                let k = 1.0 + k1 * (x * x + y * y);
                map_u.push((x * k * f + cx) as f32);
                map_v.push((y * k * f + cy) as f32);
            }
        }
        (map_u, map_v)
    }

    fn noise(n: usize, seed: u64) -> Vec<u8> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                (s >> 56) as u8
            })
            .collect()
    }

    /// Plain float bilinear sampling with zeros outside (the reference), at the position
    /// rounded to 1/32 pixel as the table rounds it.
    fn reference(source: &[u8], w: usize, h: usize, u: f32, v: f32) -> f64 {
        let (u, v) = (
            (f64::from(u) * 32.0).round_ties_even() / 32.0,
            (f64::from(v) * 32.0).round_ties_even() / 32.0,
        );
        let (x, y) = (u.floor(), v.floor());
        let (fu, fv) = (u - x, v - y);
        let at = |x: f64, y: f64| {
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                0.0
            } else {
                f64::from(source[y as usize * w + x as usize])
            }
        };
        let upper = at(x, y) * (1.0 - fu) + at(x + 1.0, y) * fu;
        let lower = at(x, y + 1.0) * (1.0 - fu) + at(x + 1.0, y + 1.0) * fu;
        upper * (1.0 - fv) + lower * fv
    }

    #[test]
    fn blocks_and_singles_agree_with_float_bilinear() {
        let (w, h) = (203, 97);
        let (map_u, map_v) = lens_map(w, h, -0.3);
        let table = RemapTable::new(&map_u, &map_v, w, h, w, h).unwrap();
        assert!(table.block_share() > 0.9, "{}", table.block_share());
        let source = noise(w * h, 3);
        let mut output = vec![0; w * h];
        table.remap(&source, &mut output).unwrap();
        for i in 0..w * h {
            let expected = reference(&source, w, h, map_u[i], map_v[i]);
            let error = (f64::from(output[i]) - expected).abs();
            assert!(error <= 1.0, "pixel {i}: {} against {expected}", output[i]);
        }
    }

    #[test]
    fn the_window_path_equals_the_pixel_path() {
        let (w, h) = (160, 90);
        for k1 in [-0.3, 0.25, 0.0] {
            let (map_u, map_v) = lens_map(w, h, k1);
            let table = RemapTable::new(&map_u, &map_v, w, h, w, h).unwrap();
            let source = noise(w * h, 7);
            let mut fast = vec![0; w * h];
            table.remap(&source, &mut fast).unwrap();
            let mut slow = fast.clone();
            for (first, blocks) in table.block_rows() {
                for (k, block) in blocks.iter().enumerate() {
                    table.scalar_block(*block, &source, &mut slow[first + k * BLOCK..]);
                }
            }
            for single in &table.singles {
                slow[single.output as usize] = table.single(&source, single.at);
            }
            let differ = fast.iter().zip(&slow).filter(|(a, b)| a != b).count();
            assert_eq!(differ, 0, "k1 = {k1}: {differ} pixels differ");
        }
    }

    #[test]
    fn the_identity_map_copies_and_outside_is_black() {
        let (w, h) = (40, 20);
        let map_u: Vec<f32> = (0..w * h).map(|i| (i % w) as f32).collect();
        let map_v: Vec<f32> = (0..w * h).map(|i| (i / w) as f32).collect();
        let source = noise(w * h, 1);
        let table = RemapTable::new(&map_u, &map_v, w, h, w, h).unwrap();
        let mut output = vec![0; w * h];
        table.remap(&source, &mut output).unwrap();
        assert_eq!(output, source);
        let far = vec![-5.0; w * h];
        let nan = vec![f32::NAN; w * h];
        for (mu, mv) in [(&far, &map_v), (&map_u, &nan)] {
            let table = RemapTable::new(mu, mv, w, h, w, h).unwrap();
            table.remap(&source, &mut output).unwrap();
            assert!(output.iter().all(|&p| p == 0));
        }
    }

    #[test]
    fn wrong_sizes_are_refused() {
        let map = vec![0.0; 12];
        assert!(matches!(
            RemapTable::new(&map, &map, 4, 4, 4, 4),
            Err(GeometryError::InvalidMap(_))
        ));
        assert!(matches!(
            RemapTable::new(&map, &map, 4, 3, 0, 3),
            Err(GeometryError::EmptyImage { .. })
        ));
        let table = RemapTable::new(&map, &map, 4, 3, 5, 5).unwrap();
        let mut output = vec![0; 12];
        let error = table.remap(&[0; 24], &mut output).unwrap_err();
        assert!(error.to_string().contains("5 x 5"), "{error}");
    }

    proptest! {
        #[test]
        fn any_smooth_map_matches_the_pixel_path(
            k1 in -0.4f64..0.4, shift in -3.0f32..3.0, w in 17usize..70, h in 5usize..40,
            seed in any::<u64>(),
        ) {
            let (mut map_u, map_v) = lens_map(w, h, k1);
            for u in &mut map_u {
                *u += shift;
            }
            let table = RemapTable::new(&map_u, &map_v, w, h, w, h).unwrap();
            let source = noise(w * h, seed);
            let mut fast = vec![0; w * h];
            table.remap(&source, &mut fast).unwrap();
            for i in 0..w * h {
                let expected = reference(&source, w, h, map_u[i], map_v[i]);
                prop_assert!((f64::from(fast[i]) - expected).abs() <= 1.0);
            }
        }
    }
}
