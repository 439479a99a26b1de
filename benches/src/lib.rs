//! Shared input generators for the criterion benchmarks.

/// SplitMix64 (Steele, Lea and Flood 2014): a tiny seeded generator, so every benchmark run sees
/// identical inputs.
///
/// # Examples
///
/// ```
/// use gtslam_bench::SplitMix64;
///
/// let mut rng = SplitMix64::new(7);
/// let x = rng.uniform();
/// assert!((0.0..1.0).contains(&x));
/// assert!(rng.below(10) < 10);
/// assert_eq!(SplitMix64::new(7).uniform(), x);
/// ```
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator whose sequence is fixed by `seed`.
    #[must_use]
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 uniformly random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A double uniform in [0, 1), from the top 53 bits of one draw.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// An index uniform in `0..n` (Lemire's multiply-shift, from one draw); 0 when `n` is 0.
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}
