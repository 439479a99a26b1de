//! The inverted-index place database: add bag-of-words vectors, query the best-scoring ones.

use std::cmp::Ordering;
use std::sync::Arc;

use crate::bow::{fixed_score, fixed_weight, weight_of_fixed, BowVector};
use crate::codec::{Reader, Writer};
use crate::descriptor::Descriptor;
use crate::error::{corrupt, PlaceError};
use crate::vocabulary::Vocabulary;

/// First bytes of a database in gtslam's binary format.
pub const DATABASE_MAGIC: [u8; 8] = *b"GTSLPDB\0";
/// Version of the binary format that [`PlaceDatabase::to_bytes`] writes.
const VERSION: u32 = 1;

/// Parameters of [`PlaceDatabase::query`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueryConfig {
    /// Most results returned (`None`: every entry that passes `min_score`).
    pub top_k: Option<usize>,
    /// Smallest score returned (the authors stop at 0.1, docs/method.md §5). Entries that share no
    /// word with the query are never returned, whatever this is.
    pub min_score: f64,
    /// How many of the most recently added entries to leave out (e.g. the frame itself and its
    /// neighbours in time).
    pub exclude_last: usize,
}

impl Default for QueryConfig {
    fn default() -> Self {
        Self {
            top_k: Some(10),
            min_score: 0.0,
            exclude_last: 0,
        }
    }
}

/// One query result: a stored entry and its L1 score against the query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaceMatch {
    /// Entry id, as [`PlaceDatabase::add`] returned it.
    pub id: u32,
    /// L1 score in `[0, 1]`.
    pub score: f64,
}

/// One entry that contains a word, with the word's weight in it in units of 2⁻³¹
/// ([`fixed_weight`]): eight bytes, the two read together.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Posting {
    entry: u32,
    weight: u32,
}

/// The entries that contain one word, in increasing id order.
type Postings = Vec<Posting>;

/// An inverted-index database of bag-of-words vectors (DBoW2's `TemplatedDatabase` without the
/// direct index, as the authors use it).
///
/// Each word keeps a posting list of `(entry, weight)`; a query walks only the lists of its own
/// words and accumulates `Σ min(qᵢ, dᵢ)`, which equals the L1 score `1 − ½‖q − d‖₁` for
/// L1-normalised vectors (see [`BowVector::score`]) and is bit-identical to it: both sum the
/// weights as integers in units of 2⁻³¹. The cost is proportional to the postings of the
/// query's words, not to the database size.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use gtslam_place::{BowVector, PlaceDatabase, QueryConfig, TreeNode, TreeWord, Vocabulary};
/// use gtslam_place::Descriptor;
///
/// let node = |id, byte| TreeNode {
///     id, parent: 0, weight: 1.0, descriptor: Descriptor::from_bytes(&[byte; 32]),
/// };
/// let words: Vec<_> = (0..3).map(|w| TreeWord { word: w, node: w + 1 }).collect();
/// let vocabulary = Vocabulary::from_tree(3, 1, &[node(1, 0), node(2, 0x0F), node(3, 0xFF)], &words)?;
/// let mut db = PlaceDatabase::new(Arc::new(vocabulary));
/// db.add_bow(&BowVector::new(vec![0, 1], vec![0.5, 0.5])?)?;
/// db.add_bow(&BowVector::new(vec![2], vec![1.0])?)?;
/// let hits = db.query_bow(&BowVector::new(vec![1], vec![1.0])?, &QueryConfig::default())?;
/// assert_eq!(hits.len(), 1);
/// assert_eq!((hits[0].id, hits[0].score), (0, 0.5));
/// # Ok::<(), gtslam_place::PlaceError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceDatabase {
    vocabulary: Arc<Vocabulary>,
    postings: Vec<Postings>,
    len: u32,
    /// One past the newest entry with at least one word: entries from here on score 0.
    scored_end: usize,
}

/// How many of the query's words ahead the start of a posting list is prefetched (measured on
/// 4 000 frames of the `paper` floor: 4 and 16 less good, more lines than the first no better).
const PREFETCH_WORDS_AHEAD: usize = 8;

/// Asks the CPU to bring the cache line holding `value` in: a hint, no effect on any result.
#[inline]
fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    // SAFETY: `_mm_prefetch` needs SSE, part of every x86-64 CPU's baseline, and reads nothing.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(value).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// Best score first, then the smaller id: a total order, so results are deterministic.
fn best_first(a: &PlaceMatch, b: &PlaceMatch) -> Ordering {
    b.score.total_cmp(&a.score).then(a.id.cmp(&b.id))
}

impl PlaceDatabase {
    /// An empty database over `vocabulary`.
    pub fn new(vocabulary: Arc<Vocabulary>) -> Self {
        let postings = vec![Postings::default(); vocabulary.words()];
        Self {
            vocabulary,
            postings,
            len: 0,
            scored_end: 0,
        }
    }

    /// The vocabulary entries are transformed with.
    pub fn vocabulary(&self) -> &Arc<Vocabulary> {
        &self.vocabulary
    }

    /// Number of entries added.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether no entry was added.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Fails unless every word of `vector` exists in the vocabulary.
    fn check_words(&self, vector: &BowVector) -> Result<(), PlaceError> {
        match vector.words().last() {
            Some(&w) if w as usize >= self.postings.len() => {
                Err(PlaceError::InvalidBowVector(format!(
                    "word {w} is outside a vocabulary of {} words",
                    self.postings.len()
                )))
            }
            _ => Ok(()),
        }
    }

    /// Transforms a frame's descriptors and adds them; returns the entry id (0, 1, 2, …).
    pub fn add(&mut self, descriptors: &[Descriptor]) -> Result<u32, PlaceError> {
        let vector = self.vocabulary.transform(descriptors);
        self.add_bow(&vector)
    }

    /// Adds a bag-of-words vector of this vocabulary; returns the entry id.
    pub fn add_bow(&mut self, vector: &BowVector) -> Result<u32, PlaceError> {
        self.check_words(vector)?;
        let id = self.len;
        let Some(next) = id.checked_add(1).filter(|&n| n < u32::MAX) else {
            return Err(PlaceError::InvalidParameter {
                name: "database size",
                value: id.to_string(),
                expected: "below 2^32 - 1 entries",
            });
        };
        for (word, weight) in vector.iter() {
            self.postings[word as usize].push(Posting {
                entry: id,
                weight: fixed_weight(weight),
            });
        }
        if !vector.is_empty() {
            self.scored_end = next as usize;
        }
        self.len = next;
        Ok(id)
    }

    /// Transforms a frame's descriptors and queries with them.
    pub fn query(
        &self,
        descriptors: &[Descriptor],
        config: &QueryConfig,
    ) -> Result<Vec<PlaceMatch>, PlaceError> {
        self.query_bow(&self.vocabulary.transform(descriptors), config)
    }

    /// The stored entries that share a word with `vector` and score at least `min_score`,
    /// leaving out the `exclude_last` newest, best first (ties by smaller id), at most `top_k`.
    pub fn query_bow(
        &self,
        vector: &BowVector,
        config: &QueryConfig,
    ) -> Result<Vec<PlaceMatch>, PlaceError> {
        if config.min_score.is_nan() {
            return Err(PlaceError::InvalidParameter {
                name: "min_score",
                value: config.min_score.to_string(),
                expected: "a number",
            });
        }
        self.check_words(vector)?;
        let cutoff = self
            .len()
            .saturating_sub(config.exclude_last)
            .min(self.scored_end);
        if cutoff == 0 || config.top_k == Some(0) {
            return Ok(Vec::new());
        }
        // At most 2³¹ + (words) units per entry (Σ min ≤ Σ q = 1 and one unit of rounding per
        // word): a u32 holds it, half the bytes a u64 would move.
        let mut sums = vec![0u32; cutoff];
        let words = vector.words();
        for (i, (word, q)) in vector.iter().enumerate() {
            // The lists do not stay in the cache between frames: the start of the list a few
            // words on is fetched while this one is summed (0.85-0.93x the time of a cold query).
            if let Some(&ahead) = words.get(i + PREFETCH_WORDS_AHEAD) {
                if let Some(first) = self.postings[ahead as usize].first() {
                    prefetch(first);
                }
            }
            let postings = &self.postings[word as usize];
            // Entries are in increasing order: those before the cutoff are a prefix.
            let end = match postings.last() {
                Some(last) if last.entry as usize >= cutoff => {
                    postings.partition_point(|p| (p.entry as usize) < cutoff)
                }
                _ => postings.len(),
            };
            let q = fixed_weight(q);
            for posting in &postings[..end] {
                sums[posting.entry as usize] += posting.weight.min(q);
            }
        }
        let mut results: Vec<PlaceMatch> = sums
            .iter()
            .enumerate()
            .filter(|&(_, &sum)| sum > 0)
            .map(|(id, &sum)| PlaceMatch {
                id: id as u32,
                score: fixed_score(u64::from(sum)),
            })
            .filter(|m| m.score >= config.min_score)
            .collect();
        if let Some(k) = config.top_k.filter(|&k| k < results.len()) {
            results.select_nth_unstable_by(k - 1, best_first);
            results.truncate(k);
        }
        results.sort_unstable_by(best_first);
        Ok(results)
    }

    /// The database in gtslam's binary format (version 1, little endian), self-contained: the
    /// magic `GTSLPDB\0`, the version, the length and bytes of the vocabulary
    /// ([`Vocabulary::to_bytes`]), the entry count, the word count and per word its posting
    /// list (count, then entry id and weight per posting; the weights as the multiples of 2⁻³¹
    /// the database holds), then an FNV-1a 64 checksum.
    pub fn to_bytes(&self) -> Vec<u8> {
        let vocabulary = self.vocabulary.to_bytes();
        let mut w = Writer::new(DATABASE_MAGIC, VERSION);
        w.u64(vocabulary.len() as u64);
        w.bytes(&vocabulary);
        w.u32(self.len);
        w.len(self.postings.len());
        for postings in &self.postings {
            w.len(postings.len());
            for posting in postings {
                w.u32(posting.entry);
                w.f64(weight_of_fixed(posting.weight));
            }
        }
        w.finish()
    }

    /// Reads [`PlaceDatabase::to_bytes`] output, validating everything; queries on the result
    /// give identical results to the original (weights are rounded to multiples of 2⁻³¹, which
    /// those the database wrote already are).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PlaceError> {
        let mut r = Reader::open(bytes, DATABASE_MAGIC, VERSION, "place database")?;
        let vocabulary_len = usize::try_from(r.u64()?)
            .map_err(|_| corrupt!("place database: vocabulary length does not fit in memory"))?;
        let vocabulary = Vocabulary::from_bytes(r.take(vocabulary_len)?)?;
        let len = r.u32()?;
        if len == u32::MAX {
            return Err(corrupt!("place database: {len} entries is too many"));
        }
        let words = r.count(4)?;
        if words != vocabulary.words() {
            return Err(corrupt!(
                "place database has posting lists for {words} words, its vocabulary has {}",
                vocabulary.words()
            ));
        }
        let mut postings = Vec::with_capacity(words);
        for word in 0..words {
            let n = r.count(12)?;
            let mut list = Postings::with_capacity(n);
            for _ in 0..n {
                let entry = r.u32()?;
                let weight = r.f64()?;
                if entry >= len || list.last().is_some_and(|last| last.entry >= entry) {
                    return Err(corrupt!(
                        "place database: word {word} lists entry {entry} out of order or \
                         beyond the {len} entries"
                    ));
                }
                if !(weight > 0.0 && weight <= 1.0) {
                    return Err(corrupt!(
                        "place database: word {word} has weight {weight} outside (0, 1]"
                    ));
                }
                list.push(Posting {
                    entry,
                    weight: fixed_weight(weight),
                });
            }
            postings.push(list);
        }
        r.finish()?;
        let scored_end = postings
            .iter()
            .filter_map(|p| p.last())
            .map(|last| last.entry as usize + 1)
            .max()
            .unwrap_or(0);
        Ok(Self {
            vocabulary: Arc::new(vocabulary),
            postings,
            len,
            scored_end,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::tests::clustered_images;
    use crate::TrainConfig;
    use proptest::prelude::*;

    fn database(images: &[Vec<Descriptor>]) -> Result<PlaceDatabase, PlaceError> {
        let config = TrainConfig {
            k: 4,
            levels: 3,
            seed: 5,
        };
        let vocabulary = Arc::new(Vocabulary::train(images, &config)?);
        let mut db = PlaceDatabase::new(vocabulary);
        for (i, image) in images.iter().enumerate() {
            assert_eq!(db.add(image)? as usize, i);
        }
        Ok(db)
    }

    /// Scores of every entry by [`BowVector::score`], best first, ties by id.
    fn brute_force(
        db: &PlaceDatabase,
        images: &[Vec<Descriptor>],
        query: &[Descriptor],
        config: &QueryConfig,
    ) -> Vec<PlaceMatch> {
        let v = db.vocabulary().transform(query);
        let cutoff = images.len().saturating_sub(config.exclude_last);
        let mut all: Vec<PlaceMatch> = images[..cutoff]
            .iter()
            .enumerate()
            .map(|(id, image)| PlaceMatch {
                id: id as u32,
                score: v.score(&db.vocabulary().transform(image)),
            })
            .filter(|m| m.score > 0.0 && m.score >= config.min_score)
            .collect();
        all.sort_by(best_first);
        all.truncate(config.top_k.unwrap_or(usize::MAX));
        all
    }

    #[test]
    fn a_stored_frame_is_its_own_best_match() -> Result<(), PlaceError> {
        let images = clustered_images(30, 40, 2);
        let db = database(&images)?;
        for (i, image) in images.iter().enumerate() {
            let hits = db.query(image, &QueryConfig::default())?;
            assert_eq!(hits[0].id as usize, i);
            assert!((hits[0].score - 1.0).abs() <= image.len() as f64 * 2f64.powi(-31));
        }
        Ok(())
    }

    #[test]
    fn exclude_last_top_k_and_min_score() -> Result<(), PlaceError> {
        let images = clustered_images(20, 40, 9);
        let db = database(&images)?;
        let config = QueryConfig {
            top_k: Some(3),
            min_score: 0.2,
            exclude_last: 5,
        };
        let hits = db.query(&images[19], &config)?;
        assert!(hits.len() <= 3);
        assert!(hits.iter().all(|m| m.id < 15 && m.score >= 0.2));
        let everything = QueryConfig {
            exclude_last: 20,
            ..QueryConfig::default()
        };
        assert!(db.query(&images[0], &everything)?.is_empty());
        let none = QueryConfig {
            top_k: Some(0),
            ..QueryConfig::default()
        };
        assert!(db.query(&images[0], &none)?.is_empty());
        let nan = QueryConfig {
            min_score: f64::NAN,
            ..QueryConfig::default()
        };
        assert!(db.query(&images[0], &nan).is_err());
        Ok(())
    }

    #[test]
    fn foreign_words_are_rejected() -> Result<(), PlaceError> {
        let images = clustered_images(4, 20, 1);
        let mut db = database(&images)?;
        let words = db.vocabulary().words() as u32;
        let foreign = BowVector::new(vec![words], vec![1.0])?;
        assert!(db.add_bow(&foreign).is_err());
        assert!(db.query_bow(&foreign, &QueryConfig::default()).is_err());
        assert_eq!(db.len(), 4);
        Ok(())
    }

    #[test]
    fn bytes_round_trip_and_corruption_is_an_error() -> Result<(), PlaceError> {
        let images = clustered_images(6, 20, 4);
        let db = database(&images)?;
        let bytes = db.to_bytes();
        let back = PlaceDatabase::from_bytes(&bytes)?;
        assert_eq!(back, db);
        for n in (0..bytes.len()).step_by(97) {
            assert!(PlaceDatabase::from_bytes(&bytes[..n]).is_err());
        }
        for i in (0..bytes.len()).step_by(89) {
            let mut flipped = bytes.clone();
            flipped[i] ^= 0x01;
            assert!(PlaceDatabase::from_bytes(&flipped).is_err(), "byte {i}");
        }
        assert!(PlaceDatabase::from_bytes(&db.vocabulary().to_bytes()).is_err());
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Bytes that pass the checksum but break the content (a resealed edit) or arbitrary
        /// bytes are an error or a database that answers queries, never a panic.
        #[test]
        fn edited_or_arbitrary_bytes_never_panic(
            edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
            cut in any::<prop::sample::Index>(),
            noise in prop::collection::vec(any::<u8>(), 0..64),
        ) {
            let images = clustered_images(5, 12, 6);
            let db = database(&images).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let mut bytes = db.to_bytes();
            for (at, value) in &edits {
                let i = at.index(bytes.len());
                bytes[i] = *value;
            }
            crate::codec::reseal(&mut bytes);
            if let Ok(edited) = PlaceDatabase::from_bytes(&bytes) {
                for image in &images {
                    let _ = edited.query(image, &QueryConfig::default());
                }
            }
            let mut truncated = db.to_bytes();
            truncated.truncate(cut.index(truncated.len()));
            crate::codec::reseal(&mut truncated);
            prop_assert!(PlaceDatabase::from_bytes(&truncated).is_err());
            prop_assert!(PlaceDatabase::from_bytes(&noise).is_err());
            prop_assert!(Vocabulary::from_bytes(&noise).is_err());
            let vocabulary = db.vocabulary().to_bytes();
            let mut edited = vocabulary.clone();
            for (at, value) in &edits {
                let i = at.index(edited.len());
                edited[i] = *value;
            }
            crate::codec::reseal(&mut edited);
            if let Ok(v) = Vocabulary::from_bytes(&edited) {
                for image in &images {
                    let _ = v.transform(image);
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        #[test]
        fn queries_equal_brute_force_scoring(
            seed in any::<u64>(),
            query in 0usize..12,
            top_k in prop::option::of(0usize..15),
            min_score in 0.0f64..0.6,
            exclude_last in 0usize..14,
        ) {
            let images = clustered_images(12, 25, seed);
            let db = database(&images).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let config = QueryConfig { top_k, min_score, exclude_last };
            let hits = db.query(&images[query], &config).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&hits, &brute_force(&db, &images, &images[query], &config));
            let back = PlaceDatabase::from_bytes(&db.to_bytes()).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(back.query(&images[query], &config).map_err(|e| TestCaseError::fail(e.to_string()))?, hits);
        }
    }
}
