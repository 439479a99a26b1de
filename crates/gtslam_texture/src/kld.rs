//! The paper's Kullback-Leibler divergence of intensity distributions (Method 1, KLD).

use ndarray::{ArrayView2, ArrayView3};

use crate::error::TextureError;
use crate::histogram::{check_counts, check_shape, histogram_counts, normalise};

/// The paper's epsilon inside the logarithm.
pub const DEFAULT_EPS: f64 = 1e-20;

fn check_probabilities(values: &[f64], name: &'static str) -> Result<(), TextureError> {
    match values.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
        Some(index) => Err(TextureError::InvalidProbability {
            name,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// The paper's `KLD_c = Σ_b p_b · ln((p_b + eps) / (q_b + eps))`, natural log.
///
/// `p` and `q` are used as given (not renormalised). A bin with `p_b = 0` contributes 0 (the
/// limit of `x ln x`). With `skip_empty` only bins where both `p_b != 0` and `q_b != 0` are
/// summed, as the authors' code does; the sum then is no true divergence and can be negative
/// for normalised inputs unless `q` has full support. With `skip_empty = false` and `eps = 0`, a
/// bin with `p_b > 0 = q_b` makes the result `+inf`.
///
/// Errors: unequal or zero lengths, entries that are negative or not finite, `eps` negative or
/// not finite.
///
/// # Examples
/// ```
/// use gtslam_texture::kl_divergence;
/// let p = [0.5, 0.5, 0.0];
/// let q = [0.25, 0.25, 0.5];
/// let kl = kl_divergence(&p, &q, 0.0, false)?;
/// assert!((kl - 2f64.ln()).abs() < 1e-15);
/// assert_eq!(kl_divergence(&p, &p, 1e-20, true)?, 0.0);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn kl_divergence(
    p: &[f64],
    q: &[f64],
    eps: f64,
    skip_empty: bool,
) -> Result<f64, TextureError> {
    if p.len() != q.len() {
        return Err(TextureError::LengthMismatch {
            p: p.len(),
            q: q.len(),
        });
    }
    if p.is_empty() {
        return Err(TextureError::EmptyDistribution);
    }
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(TextureError::InvalidEpsilon(eps));
    }
    check_probabilities(p, "p")?;
    check_probabilities(q, "q")?;
    Ok(p.iter()
        .zip(q)
        .filter(|&(&pb, &qb)| pb != 0.0 && !(skip_empty && qb == 0.0))
        .map(|(&pb, &qb)| pb * ((pb + eps) / (qb + eps)).ln())
        .sum())
}

/// The paper's KLD: the mean over channels of [`kl_divergence`] between the image's
/// [`histograms`](crate::histograms) and the `(C, 256)` `baseline` (e.g. a
/// [`HistogramAccumulator`](crate::HistogramAccumulator)'s distribution).
///
/// `image` is `(H, W, C)` with any strides and the same `C` as `baseline`. Equal, bit for bit,
/// to [`kld_score_counts`] of the image's [`histogram_counts`].
///
/// # Examples
/// ```
/// use ndarray::{Array2, Array3};
/// let image = Array3::<u8>::from_elem((4, 4, 3), 9);
/// let baseline = gtslam_texture::histograms(image.view())?;
/// let score = gtslam_texture::kld_score(image.view(), baseline.view(), 1e-20, true)?;
/// assert_eq!(score, 0.0);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn kld_score(
    image: ArrayView3<'_, u8>,
    baseline: ArrayView2<'_, f64>,
    eps: f64,
    skip_empty: bool,
) -> Result<f64, TextureError> {
    kld_score_counts(histogram_counts(image)?.view(), baseline, eps, skip_empty)
}

/// [`kld_score`] of an image given by its per-channel intensity counts `(C, 256)` (one image's
/// [`histogram_counts`]: every row counts the same, positive number of pixels), so that an
/// image counted once, e.g. on another thread, needs no second pass.
///
/// # Examples
/// ```
/// use ndarray::Array3;
/// let image = Array3::<u8>::from_elem((4, 4, 3), 9);
/// let baseline = gtslam_texture::histograms(image.view())?;
/// let counts = gtslam_texture::histogram_counts(image.view())?;
/// let score = gtslam_texture::kld_score_counts(counts.view(), baseline.view(), 1e-20, true)?;
/// assert_eq!(score, 0.0);
/// # Ok::<(), gtslam_texture::TextureError>(())
/// ```
pub fn kld_score_counts(
    counts: ArrayView2<'_, u64>,
    baseline: ArrayView2<'_, f64>,
    eps: f64,
    skip_empty: bool,
) -> Result<f64, TextureError> {
    check_baseline(baseline)?;
    let pixels = check_counts(counts)?;
    let rows = counts.nrows();
    if rows != baseline.nrows() {
        return Err(TextureError::ChannelMismatch {
            expected: baseline.nrows(),
            got: rows,
        });
    }
    if pixels == 0 {
        return Err(TextureError::EmptyCounts);
    }
    let mut total = 0.0;
    for (pc, qc) in normalise(counts, pixels)
        .rows()
        .into_iter()
        .zip(baseline.rows())
    {
        total += kl_divergence(&pc.to_vec(), &qc.to_vec(), eps, skip_empty)?;
    }
    Ok(total / rows as f64)
}

/// Fails unless `baseline` is `(C, 256)`, `1 <= C <= 4`, of finite non-negative entries.
fn check_baseline(baseline: ArrayView2<'_, f64>) -> Result<(), TextureError> {
    check_shape("baseline", baseline.dim())?;
    match baseline
        .indexed_iter()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        Some(((channel, bin), &value)) => Err(TextureError::InvalidBaseline {
            channel,
            bin,
            value,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values are the point of these tests
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};
    use proptest::collection::vec;
    use proptest::prelude::*;

    fn normalise(w: &[f64]) -> Vec<f64> {
        let s: f64 = w.iter().sum();
        w.iter().map(|x| x / s).collect()
    }

    #[test]
    fn matches_hand_computed_values() -> Result<(), TextureError> {
        let p = [0.5, 0.25, 0.25, 0.0];
        let q = [0.25, 0.25, 0.0, 0.5];
        // Only bins 0 and 1 have p and q non-zero.
        let skipped = kl_divergence(&p, &q, 0.0, true)?;
        assert!((skipped - 0.5 * 2f64.ln()).abs() < 1e-15);
        assert_eq!(kl_divergence(&p, &q, 0.0, false)?, f64::INFINITY);
        let eps = 1e-3;
        let full = kl_divergence(&p, &q, eps, false)?;
        let expected = 0.5 * ((0.5 + eps) / (0.25 + eps)).ln()
            + 0.25 * ((0.25 + eps) / (0.25 + eps)).ln()
            + 0.25 * ((0.25 + eps) / eps).ln();
        assert!((full - expected).abs() < 1e-14);
        Ok(())
    }

    #[test]
    fn skip_empty_can_be_negative() -> Result<(), TextureError> {
        // q's mass sits where p has none, so the kept bins have p_b < q_b only.
        let kl = kl_divergence(&[0.5, 0.5, 0.0], &[0.0, 0.6, 0.4], 1e-20, true)?;
        assert!(kl < 0.0);
        Ok(())
    }

    #[test]
    fn rejects_bad_inputs() {
        let e = 1e-20;
        assert_eq!(
            kl_divergence(&[1.0], &[0.5, 0.5], e, true),
            Err(TextureError::LengthMismatch { p: 1, q: 2 })
        );
        assert_eq!(
            kl_divergence(&[], &[], e, true),
            Err(TextureError::EmptyDistribution)
        );
        assert!(matches!(
            kl_divergence(&[1.0, -0.5], &[0.5, 0.5], e, true),
            Err(TextureError::InvalidProbability {
                name: "p",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            kl_divergence(&[1.0, 0.0], &[f64::NAN, 0.5], e, true),
            Err(TextureError::InvalidProbability {
                name: "q",
                index: 0,
                ..
            })
        ));
        assert!(matches!(
            kl_divergence(&[1.0], &[1.0], -1.0, true),
            Err(TextureError::InvalidEpsilon(_))
        ));
    }

    #[test]
    fn kld_score_checks_baseline() -> Result<(), TextureError> {
        let image = Array3::<u8>::from_elem((3, 3, 3), 1);
        let gray = Array2::from_elem((1, 256), 1.0 / 256.0);
        assert_eq!(
            kld_score(image.view(), gray.view(), 1e-20, true),
            Err(TextureError::ChannelMismatch {
                expected: 1,
                got: 3
            })
        );
        assert!(matches!(
            kld_score(image.view(), Array2::zeros((3, 10)).view(), 1e-20, true),
            Err(TextureError::HistogramShape { cols: 10, .. })
        ));
        let mut bad = Array2::from_elem((3, 256), 1.0 / 256.0);
        bad[[2, 7]] = -1.0;
        assert!(matches!(
            kld_score(image.view(), bad.view(), 1e-20, true),
            Err(TextureError::InvalidBaseline {
                channel: 2,
                bin: 7,
                ..
            })
        ));
        // A uniform baseline: each channel is a point mass, KL = ln 256 per channel.
        // Given transposed, so its rows are strided.
        let uniform = Array2::from_elem((256, 3), 1.0 / 256.0);
        let score = kld_score(image.view(), uniform.t(), 0.0, true)?;
        assert!((score - 256f64.ln()).abs() < 1e-12);
        Ok(())
    }

    #[test]
    fn kld_score_counts_checks_its_counts() {
        let baseline = Array2::from_elem((3, 256), 1.0 / 256.0);
        let mut counts = Array2::<u64>::zeros((3, 256));
        assert_eq!(
            kld_score_counts(counts.view(), baseline.view(), 1e-20, true),
            Err(TextureError::EmptyCounts)
        );
        counts[[0, 3]] = 2;
        counts[[1, 3]] = 2;
        counts[[2, 3]] = 1;
        assert_eq!(
            kld_score_counts(counts.view(), baseline.view(), 1e-20, true),
            Err(TextureError::UnequalCounts {
                sums: vec![2, 2, 1]
            })
        );
        assert!(matches!(
            kld_score_counts(Array2::zeros((3, 255)).view(), baseline.view(), 1e-20, true),
            Err(TextureError::HistogramShape { name: "counts", .. })
        ));
        assert_eq!(
            kld_score_counts(Array2::zeros((1, 256)).view(), baseline.view(), 1e-20, true),
            Err(TextureError::ChannelMismatch {
                expected: 3,
                got: 1
            })
        );
    }

    proptest! {
        /// Scoring an image and scoring its counts are the same computation.
        #[test]
        fn counts_score_equals_image_score(
            pixels in vec(any::<u8>(), 3..600),
            weights in vec(0.0f64..1.0, 768),
            skip in any::<bool>(),
        ) {
            let n = pixels.len() / 3;
            let image = Array3::from_shape_vec((1, n, 3), pixels[..3 * n].to_vec())
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let mut baseline = Array2::from_shape_vec((3, 256), weights)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            for mut row in baseline.rows_mut() {
                let sum = row.sum();
                row.mapv_inplace(|v| v / sum);
            }
            let counts = histogram_counts(image.view()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let from_image = kld_score(image.view(), baseline.view(), DEFAULT_EPS, skip);
            let from_counts = kld_score_counts(counts.view(), baseline.view(), DEFAULT_EPS, skip);
            prop_assert_eq!(from_image, from_counts);
        }
    }

    proptest! {
        #[test]
        fn kl_of_itself_is_zero(w in vec(0.0f64..1.0, 1..300), skip in any::<bool>()) {
            prop_assume!(w.iter().sum::<f64>() > 0.0);
            let p = normalise(&w);
            prop_assert_eq!(kl_divergence(&p, &p, DEFAULT_EPS, skip).ok(), Some(0.0));
        }

        #[test]
        fn kl_is_non_negative_without_skipping(
            pairs in vec((0.0f64..1.0, 0.0f64..1.0), 1..300)
        ) {
            let (wp, wq): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            prop_assume!(wp.iter().sum::<f64>() > 0.0 && wq.iter().sum::<f64>() > 0.0);
            let (p, q) = (normalise(&wp), normalise(&wq));
            let kl = kl_divergence(&p, &q, DEFAULT_EPS, false)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(kl >= -1e-12, "kl = {}", kl);
        }

        #[test]
        fn kl_is_non_negative_skipping_when_q_has_full_support(
            pairs in vec((0.0f64..1.0, 1e-6f64..1.0), 1..300)
        ) {
            let (wp, wq): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            prop_assume!(wp.iter().sum::<f64>() > 0.0);
            let (p, q) = (normalise(&wp), normalise(&wq));
            let kl = kl_divergence(&p, &q, DEFAULT_EPS, true)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(kl >= -1e-12, "kl = {}", kl);
        }
    }
}
