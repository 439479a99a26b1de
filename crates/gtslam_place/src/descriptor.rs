//! 256-bit binary descriptors (ORB's 32 bytes): Hamming distance and per-bit majority.

/// Bytes in one descriptor.
pub const DESCRIPTOR_BYTES: usize = 32;

/// A 256-bit binary descriptor, as ORB computes it (32 bytes), packed into four `u64` words so
/// that a Hamming distance is four XORs and popcounts.
///
/// # Examples
/// ```
/// use gtslam_place::Descriptor;
///
/// let mut bytes = [0u8; 32];
/// let zero = Descriptor::from_bytes(&bytes);
/// bytes[3] = 0b1011;
/// let three = Descriptor::from_bytes(&bytes);
/// assert_eq!(zero.distance(&three), 3);
/// assert_eq!(three.to_bytes(), bytes);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Descriptor([u64; 4]);

impl Descriptor {
    /// Packs 32 bytes (byte `i` holds bits `8i .. 8i + 8`).
    pub fn from_bytes(bytes: &[u8; DESCRIPTOR_BYTES]) -> Self {
        let mut words = [0u64; 4];
        for (word, chunk) in words.iter_mut().zip(bytes.chunks_exact(8)) {
            let mut le = [0u8; 8];
            le.copy_from_slice(chunk);
            *word = u64::from_le_bytes(le);
        }
        Self(words)
    }

    /// The 32 bytes this descriptor was packed from.
    pub fn to_bytes(&self) -> [u8; DESCRIPTOR_BYTES] {
        let mut bytes = [0u8; DESCRIPTOR_BYTES];
        for (chunk, word) in bytes.chunks_exact_mut(8).zip(self.0) {
            chunk.copy_from_slice(&word.to_le_bytes());
        }
        bytes
    }

    /// Hamming distance: the number of differing bits, in `0..=256`.
    #[inline]
    pub fn distance(&self, other: &Self) -> u32 {
        (self.0[0] ^ other.0[0]).count_ones()
            + (self.0[1] ^ other.0[1]).count_ones()
            + (self.0[2] ^ other.0[2]).count_ones()
            + (self.0[3] ^ other.0[3]).count_ones()
    }
}

/// `SPREAD[b][i]` is bit `i` of byte `b`, so adding a row adds one byte's bits to 8 counters.
const SPREAD: [[u32; 8]; 256] = {
    let mut table = [[0u32; 8]; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut bit = 0;
        while bit < 8 {
            table[byte][bit] = ((byte >> bit) & 1) as u32;
            bit += 1;
        }
        byte += 1;
    }
    table
};

/// Per-bit counts of set bits over a group of descriptors, for the k-majority centre update.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct BitCounts {
    counts: [u32; 8 * DESCRIPTOR_BYTES],
    members: u32,
}

impl Default for BitCounts {
    fn default() -> Self {
        Self {
            counts: [0; 8 * DESCRIPTOR_BYTES],
            members: 0,
        }
    }
}

impl BitCounts {
    /// Counts the set bits of `descriptor`.
    pub(crate) fn add(&mut self, descriptor: &Descriptor) {
        for (lanes, byte) in self.counts.chunks_exact_mut(8).zip(descriptor.to_bytes()) {
            for (lane, bit) in lanes.iter_mut().zip(SPREAD[usize::from(byte)]) {
                *lane += bit;
            }
        }
        self.members += 1;
    }

    /// Adds another group's counts.
    pub(crate) fn merge(&mut self, other: &Self) {
        for (a, b) in self.counts.iter_mut().zip(other.counts) {
            *a += b;
        }
        self.members += other.members;
    }

    /// Number of descriptors counted.
    pub(crate) fn members(&self) -> u32 {
        self.members
    }

    /// The per-bit majority, DBoW2's `FORB::meanValue`: a bit is set when at least
    /// `ceil(n / 2)` members have it set (so an even split sets it).
    pub(crate) fn majority(&self) -> Descriptor {
        let half = self.members.div_ceil(2);
        let mut bytes = [0u8; DESCRIPTOR_BYTES];
        for (byte, lanes) in bytes.iter_mut().zip(self.counts.chunks_exact(8)) {
            for (bit, &count) in lanes.iter().enumerate() {
                if count >= half {
                    *byte |= 1 << bit;
                }
            }
        }
        Descriptor::from_bytes(&bytes)
    }
}

/// Descriptors from 32-byte chunks of `bytes` (a trailing partial chunk is dropped), for tests.
#[cfg(test)]
pub(crate) fn descriptors(bytes: &[u8]) -> Vec<Descriptor> {
    bytes
        .chunks_exact(DESCRIPTOR_BYTES)
        .map(|c| Descriptor::from_bytes(c.try_into().unwrap()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn descriptor(seed: u8) -> Descriptor {
        let mut bytes = [0u8; DESCRIPTOR_BYTES];
        for (i, b) in bytes.iter_mut().enumerate() {
            *b = seed
                .wrapping_mul(31)
                .wrapping_add((i as u8).wrapping_mul(17));
        }
        Descriptor::from_bytes(&bytes)
    }

    #[test]
    fn majority_sets_bits_held_by_at_least_half() {
        let a = Descriptor::from_bytes(&[0b0000_0111; 32]);
        let b = Descriptor::from_bytes(&[0b0000_0011; 32]);
        let c = Descriptor::from_bytes(&[0b0000_0001; 32]);
        let mut counts = BitCounts::default();
        for d in [a, b, c] {
            counts.add(&d);
        }
        assert_eq!(counts.members(), 3);
        assert_eq!(counts.majority(), b);
        // An even split sets the bit, as FORB::meanValue does.
        let mut two = BitCounts::default();
        two.add(&a);
        two.add(&c);
        assert_eq!(two.majority(), a);
    }

    #[test]
    fn merge_equals_counting_together() {
        let mut all = BitCounts::default();
        let mut left = BitCounts::default();
        let mut right = BitCounts::default();
        for seed in 0..10 {
            all.add(&descriptor(seed));
            if seed < 4 {
                left.add(&descriptor(seed));
            } else {
                right.add(&descriptor(seed));
            }
        }
        left.merge(&right);
        assert_eq!(left, all);
    }

    proptest! {
        #[test]
        fn bytes_round_trip_and_distance_is_a_metric(
            a in prop::array::uniform32(any::<u8>()),
            b in prop::array::uniform32(any::<u8>()),
        ) {
            let (da, db) = (Descriptor::from_bytes(&a), Descriptor::from_bytes(&b));
            prop_assert_eq!(da.to_bytes(), a);
            let naive: u32 = a.iter().zip(&b).map(|(x, y)| (x ^ y).count_ones()).sum();
            prop_assert_eq!(da.distance(&db), naive);
            prop_assert_eq!(db.distance(&da), naive);
            prop_assert_eq!(da.distance(&da), 0);
        }

        #[test]
        fn majority_of_one_is_itself(a in prop::array::uniform32(any::<u8>())) {
            let d = Descriptor::from_bytes(&a);
            let mut counts = BitCounts::default();
            counts.add(&d);
            prop_assert_eq!(counts.majority(), d);
        }
    }
}
