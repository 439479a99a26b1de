//! The framing shared by the binary formats: magic bytes, a format version, little-endian
//! fields and a trailing FNV-1a 64 checksum, read back with bounds checks on every field.

use crate::error::{corrupt, PlaceError};

/// Length of the magic prefix.
pub(crate) const MAGIC_LEN: usize = 8;

/// FNV-1a 64 of `bytes`: enough to catch truncation, bit flips and stray edits.
fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Builds a framed byte string.
pub(crate) struct Writer {
    bytes: Vec<u8>,
}

impl Writer {
    /// Starts a byte string with `magic` and `version`.
    pub(crate) fn new(magic: [u8; MAGIC_LEN], version: u32) -> Self {
        let mut writer = Self {
            bytes: magic.to_vec(),
        };
        writer.u32(version);
        writer
    }

    pub(crate) fn u8(&mut self, value: u8) {
        self.bytes.push(value);
    }

    pub(crate) fn u32(&mut self, value: u32) {
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    pub(crate) fn u64(&mut self, value: u64) {
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, value: f64) {
        self.bytes.extend_from_slice(&value.to_le_bytes());
    }

    pub(crate) fn bytes(&mut self, value: &[u8]) {
        self.bytes.extend_from_slice(value);
    }

    /// A count or index as `u32` (every count this crate stores fits: ids are `u32`).
    pub(crate) fn len(&mut self, value: usize) {
        self.u32(u32::try_from(value).unwrap_or(u32::MAX));
    }

    /// Appends the checksum and returns the bytes.
    pub(crate) fn finish(mut self) -> Vec<u8> {
        let sum = checksum(&self.bytes);
        self.u64(sum);
        self.bytes
    }
}

/// Reads a framed byte string written by [`Writer`], failing (never panicking) on truncation.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    what: &'static str,
}

impl<'a> Reader<'a> {
    /// Checks the checksum, magic and version of `bytes`, returning a reader positioned after
    /// the version. `what` names the format in error messages.
    pub(crate) fn open(
        bytes: &'a [u8],
        magic: [u8; MAGIC_LEN],
        version: u32,
        what: &'static str,
    ) -> Result<Self, PlaceError> {
        if bytes.len() < MAGIC_LEN || bytes[..MAGIC_LEN] != magic {
            return Err(corrupt!(
                "not a gtslam {what} (expected the magic bytes {:?})",
                String::from_utf8_lossy(&magic)
            ));
        }
        let header = MAGIC_LEN + 4;
        if bytes.len() < header + 8 {
            return Err(corrupt!("{what} is truncated ({} bytes)", bytes.len()));
        }
        let mut version_bytes = [0u8; 4];
        version_bytes.copy_from_slice(&bytes[MAGIC_LEN..header]);
        let found = u32::from_le_bytes(version_bytes);
        if found != version {
            return Err(if found > version {
                PlaceError::Unsupported(format!(
                    "{what} format version {found} is newer than this gtslam reads ({version})"
                ))
            } else {
                corrupt!("{what} has unknown format version {found}")
            });
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        let mut sum_bytes = [0u8; 8];
        sum_bytes.copy_from_slice(sum);
        if checksum(body) != u64::from_le_bytes(sum_bytes) {
            return Err(corrupt!(
                "{what} checksum mismatch: the bytes are truncated or corrupt"
            ));
        }
        Ok(Self {
            bytes: &body[header..],
            what,
        })
    }

    /// The next `n` bytes.
    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], PlaceError> {
        if n > self.bytes.len() {
            return Err(corrupt!(
                "{} is truncated: needed {n} more bytes, {} left",
                self.what,
                self.bytes.len()
            ));
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Ok(head)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], PlaceError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }

    pub(crate) fn u8(&mut self) -> Result<u8, PlaceError> {
        Ok(self.array::<1>()?[0])
    }

    pub(crate) fn u32(&mut self) -> Result<u32, PlaceError> {
        self.array().map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self) -> Result<u64, PlaceError> {
        self.array().map(u64::from_le_bytes)
    }

    pub(crate) fn f64(&mut self) -> Result<f64, PlaceError> {
        self.array().map(f64::from_le_bytes)
    }

    pub(crate) fn descriptor(&mut self) -> Result<[u8; 32], PlaceError> {
        self.array()
    }

    /// A count of items of `item_bytes` each, checked against the bytes left so that a corrupt
    /// count cannot trigger a huge allocation.
    pub(crate) fn count(&mut self, item_bytes: usize) -> Result<usize, PlaceError> {
        let n = self.u32()? as usize;
        if n.saturating_mul(item_bytes) > self.bytes.len() {
            return Err(corrupt!(
                "{} is truncated: a count of {n} items does not fit in the {} bytes left",
                self.what,
                self.bytes.len()
            ));
        }
        Ok(n)
    }

    /// Fails unless every byte was consumed.
    pub(crate) fn finish(self) -> Result<(), PlaceError> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(corrupt!(
                "{} has {} unexpected trailing bytes",
                self.what,
                self.bytes.len()
            ))
        }
    }
}

/// Recomputes the trailing checksum of framed bytes, so tests can feed deliberately
/// inconsistent content past the checksum to the validators.
#[cfg(test)]
pub(crate) fn reseal(bytes: &mut [u8]) {
    if bytes.len() >= 8 {
        let (body, sum) = bytes.split_at_mut(bytes.len() - 8);
        sum.copy_from_slice(&checksum(body).to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAGIC: [u8; 8] = *b"TESTFMT\0";

    fn sample() -> Vec<u8> {
        let mut w = Writer::new(MAGIC, 1);
        w.u8(7);
        w.u32(3);
        w.f64(0.5);
        w.finish()
    }

    #[test]
    fn round_trip() -> Result<(), PlaceError> {
        let bytes = sample();
        let mut r = Reader::open(&bytes, MAGIC, 1, "test")?;
        assert_eq!(r.u8()?, 7);
        assert_eq!(r.u32()?, 3);
        assert_eq!(r.f64()?.to_bits(), 0.5f64.to_bits());
        r.finish()
    }

    #[test]
    fn every_truncation_and_bit_flip_is_an_error() {
        let bytes = sample();
        for n in 0..bytes.len() {
            assert!(Reader::open(&bytes[..n], MAGIC, 1, "test").is_err());
        }
        for i in 0..bytes.len() {
            let mut flipped = bytes.clone();
            flipped[i] ^= 0x10;
            assert!(
                Reader::open(&flipped, MAGIC, 1, "test").is_err(),
                "byte {i}"
            );
        }
    }

    #[test]
    fn newer_versions_are_unsupported() {
        let bytes = Writer::new(MAGIC, 2).finish();
        assert!(matches!(
            Reader::open(&bytes, MAGIC, 1, "test"),
            Err(PlaceError::Unsupported(_))
        ));
    }

    #[test]
    fn reads_past_the_end_fail() -> Result<(), PlaceError> {
        let bytes = Writer::new(MAGIC, 1).finish();
        let mut r = Reader::open(&bytes, MAGIC, 1, "test")?;
        assert!(r.u32().is_err());
        assert!(r.take(1).is_err());
        r.finish()
    }
}
