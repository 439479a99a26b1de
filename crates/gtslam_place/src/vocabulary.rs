//! The vocabulary tree: validated construction, descent of descriptors to words, TF-IDF
//! transform and the versioned binary format.

use std::collections::VecDeque;

use crate::bow::BowVector;
use crate::codec::{Reader, Writer};
use crate::descriptor::{Descriptor, DESCRIPTOR_BYTES};
use crate::error::{corrupt, PlaceError};
use crate::popcount::popcnt_kernel;

/// First bytes of a vocabulary in gtslam's binary format.
pub const VOCABULARY_MAGIC: [u8; 8] = *b"GTSLVOC\0";
/// Version of the binary format that [`Vocabulary::to_bytes`] writes.
const VERSION: u32 = 1;
/// DBoW2's code for TF-IDF weighting (`WeightingType::TF_IDF`), also used in our format.
pub(crate) const TF_IDF: i64 = 0;
/// DBoW2's code for L1 scoring (`ScoringType::L1_NORM`), also used in our format.
pub(crate) const L1_NORM: i64 = 0;
/// Largest branching factor accepted.
pub const MAX_K: usize = 1024;
/// Largest depth accepted.
pub const MAX_LEVELS: usize = 32;
/// Marks a node that is not a word.
const NO_WORD: u32 = u32::MAX;
/// Descriptors that descend the tree together (`words_of`, behind every transform).
const DESCENT_GROUP: usize = 16;

/// A non-root node of a vocabulary tree in DBoW2's layout: ids run from 1 (the root is node 0
/// and is not listed), `parent` is 0 for the root's children, and `weight` is the word's IDF
/// weight for a leaf (ignored for inner nodes, which DBoW2 saves with weight 0).
#[derive(Debug, Clone, PartialEq)]
pub struct TreeNode {
    /// Node id, `1..=number of nodes`.
    pub id: u32,
    /// Id of the parent node (0 = root).
    pub parent: u32,
    /// IDF weight `ln(N / N_w)` if the node is a word.
    pub weight: f64,
    /// The cluster centre.
    pub descriptor: Descriptor,
}

/// A word of a vocabulary tree in DBoW2's layout: word `word` is the leaf node `node`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TreeWord {
    /// Word id, `0..number of words`.
    pub word: u32,
    /// Id of the leaf node.
    pub node: u32,
}

/// A node in breadth-first order: its children are the `children` nodes from `first_child`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Node {
    first_child: u32,
    children: u32,
    word: u32,
}

/// A hierarchical vocabulary of binary words (DBoW2's `TemplatedVocabulary` with ORB
/// descriptors, TF-IDF weighting and L1 scoring).
///
/// A descriptor's word is found by descending from the root to the closest child (Hamming
/// distance, the first child winning ties) until a leaf; the leaves are the words. Nodes are
/// stored breadth first with each node's children contiguous, in the order DBoW2 lists them.
#[derive(Debug, Clone, PartialEq)]
pub struct Vocabulary {
    k: usize,
    levels: usize,
    nodes: Vec<Node>,
    descriptors: Vec<Descriptor>,
    idf: Vec<f64>,
}

/// Checks DBoW2 scoring and weighting codes: only L1 scoring with TF-IDF weighting is
/// supported (the configuration of the authors' vocabulary, docs/method.md §5).
pub(crate) fn check_schemes(scoring: i64, weighting: i64) -> Result<(), PlaceError> {
    const SCORING: [&str; 6] = [
        "L1_NORM",
        "L2_NORM",
        "CHI_SQUARE",
        "KL",
        "BHATTACHARYYA",
        "DOT_PRODUCT",
    ];
    const WEIGHTING: [&str; 4] = ["TF_IDF", "TF", "IDF", "BINARY"];
    let name = |names: &[&str], code: i64| {
        usize::try_from(code)
            .ok()
            .and_then(|i| names.get(i).copied())
            .map_or_else(
                || format!("unknown type {code}"),
                |n| format!("{n} ({code})"),
            )
    };
    if scoring != L1_NORM {
        return Err(PlaceError::Unsupported(format!(
            "scoring type {}: only L1_NORM (0) scoring is supported",
            name(&SCORING, scoring)
        )));
    }
    if weighting != TF_IDF {
        return Err(PlaceError::Unsupported(format!(
            "weighting type {}: only TF_IDF (0) weighting is supported",
            name(&WEIGHTING, weighting)
        )));
    }
    Ok(())
}

/// Children lists indexed by node id (0 = root) in the order `nodes` lists them, and the
/// position of each id in `nodes`.
fn link_children(nodes: &[TreeNode]) -> Result<(Vec<usize>, Vec<Vec<u32>>), PlaceError> {
    let m = nodes.len();
    let mut position = vec![usize::MAX; m + 1];
    let mut children: Vec<Vec<u32>> = vec![Vec::new(); m + 1];
    for (i, node) in nodes.iter().enumerate() {
        let id = node.id as usize;
        if id == 0 || id > m {
            return Err(corrupt!("node id {id} is outside 1..={m}"));
        }
        if position[id] != usize::MAX {
            return Err(corrupt!("node id {id} appears twice"));
        }
        let parent = node.parent as usize;
        if parent > m || parent == id {
            return Err(corrupt!("node {id} has an invalid parent {parent}"));
        }
        position[id] = i;
        children[parent].push(node.id);
    }
    Ok((position, children))
}

/// Node ids in breadth-first order from the root, checking fan-out, depth and that every node
/// is reachable.
fn breadth_first(children: &[Vec<u32>], k: usize, levels: usize) -> Result<Vec<u32>, PlaceError> {
    let mut order: Vec<u32> = vec![0];
    let mut depth = vec![0usize; children.len()];
    let mut queue = VecDeque::from([0u32]);
    while let Some(id) = queue.pop_front() {
        let kids = &children[id as usize];
        if kids.len() > k {
            return Err(corrupt!(
                "node {id} has {} children, more than k = {k}",
                kids.len()
            ));
        }
        for &child in kids {
            depth[child as usize] = depth[id as usize] + 1;
            if depth[child as usize] > levels {
                return Err(corrupt!("node {child} lies deeper than L = {levels}"));
            }
            order.push(child);
            queue.push_back(child);
        }
    }
    if order.len() != children.len() {
        return Err(corrupt!(
            "{} nodes are not reachable from the root (a cycle in the parent links)",
            children.len() - order.len()
        ));
    }
    Ok(order)
}

/// The word of each node id (`NO_WORD` for inner nodes) and the IDF weight of each word,
/// checking that the words are exactly the leaves, with ids `0..W`.
fn leaf_words(
    nodes: &[TreeNode],
    position: &[usize],
    children: &[Vec<u32>],
    words: &[TreeWord],
) -> Result<(Vec<u32>, Vec<f64>), PlaceError> {
    let mut word_of = vec![NO_WORD; children.len()];
    let mut idf = vec![f64::NAN; words.len()];
    for word in words {
        let node = word.node as usize;
        let w = word.word as usize;
        if node == 0 || node >= children.len() || !children[node].is_empty() {
            return Err(corrupt!(
                "word {w} refers to {node}, which is not a leaf node"
            ));
        }
        if w >= words.len() || !idf[w].is_nan() {
            return Err(corrupt!(
                "word id {w} is repeated or outside 0..{}",
                words.len()
            ));
        }
        if word_of[node] != NO_WORD {
            return Err(corrupt!("leaf node {node} is two words"));
        }
        let weight = nodes[position[node]].weight;
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(corrupt!(
                "word {w} has weight {weight}; IDF weights are finite and >= 0"
            ));
        }
        word_of[node] = word.word;
        idf[w] = weight;
    }
    let leaves = children[1..].iter().filter(|c| c.is_empty()).count();
    if leaves != words.len() {
        return Err(corrupt!(
            "the tree has {leaves} leaves but {} words; every leaf must be a word",
            words.len()
        ));
    }
    Ok((word_of, idf))
}

impl Vocabulary {
    /// Builds a vocabulary from a tree in DBoW2's layout, checking that it is one: node ids
    /// `1..=M` each once, every parent an existing node, every node reachable from the root,
    /// at most `k` children per node and at most `levels` levels below the root, word ids
    /// `0..W` each once and the words exactly the leaves, with finite non-negative weights.
    ///
    /// Children keep the order in which `nodes` lists them (DBoW2's tie-breaking order).
    pub fn from_tree(
        k: usize,
        levels: usize,
        nodes: &[TreeNode],
        words: &[TreeWord],
    ) -> Result<Self, PlaceError> {
        if !(2..=MAX_K).contains(&k) {
            return Err(corrupt!("k must be in 2..={MAX_K}, got {k}"));
        }
        if !(1..=MAX_LEVELS).contains(&levels) {
            return Err(corrupt!("L must be in 1..={MAX_LEVELS}, got {levels}"));
        }
        if nodes.is_empty() || nodes.len() >= NO_WORD as usize {
            return Err(corrupt!(
                "a vocabulary needs 1..{NO_WORD} nodes, got {}",
                nodes.len()
            ));
        }
        let (position, children) = link_children(nodes)?;
        let order = breadth_first(&children, k, levels)?;
        let (word_of, idf) = leaf_words(nodes, &position, &children, words)?;
        // Renumber breadth first: each node's children become contiguous.
        let mut built = Vec::with_capacity(order.len());
        let mut descriptors = Vec::with_capacity(order.len());
        let mut next = 1u32;
        for &id in &order {
            let count = children[id as usize].len() as u32;
            built.push(Node {
                first_child: next,
                children: count,
                word: word_of[id as usize],
            });
            next += count;
            descriptors.push(if id == 0 {
                Descriptor::default()
            } else {
                nodes[position[id as usize]].descriptor
            });
        }
        Ok(Self {
            k,
            levels,
            nodes: built,
            descriptors,
            idf,
        })
    }

    /// The tree in DBoW2's layout, nodes breadth first (ids are breadth-first positions).
    /// [`Vocabulary::from_tree`] of the result gives back an equal vocabulary.
    pub fn tree(&self) -> (Vec<TreeNode>, Vec<TreeWord>) {
        let mut parent = vec![0u32; self.nodes.len()];
        for (id, node) in self.nodes.iter().enumerate() {
            let first = node.first_child as usize;
            for p in &mut parent[first..first + node.children as usize] {
                *p = id as u32;
            }
        }
        let mut words = vec![TreeWord { word: 0, node: 0 }; self.idf.len()];
        let nodes = (1..self.nodes.len())
            .map(|id| {
                let word = self.nodes[id].word;
                let weight = if word == NO_WORD {
                    0.0
                } else {
                    words[word as usize] = TreeWord {
                        word,
                        node: id as u32,
                    };
                    self.idf[word as usize]
                };
                TreeNode {
                    id: id as u32,
                    parent: parent[id],
                    weight,
                    descriptor: self.descriptors[id],
                }
            })
            .collect();
        (nodes, words)
    }

    /// Branching factor `k`.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Depth `L`: the most levels below the root.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// Number of words (leaves).
    pub fn words(&self) -> usize {
        self.idf.len()
    }

    /// IDF weight `ln(N / N_w)` of each word, by word id (0 for a stop word).
    pub fn idf(&self) -> &[f64] {
        &self.idf
    }

    /// Replaces the IDF weights (training computes them once the tree exists).
    pub(crate) fn set_idf(&mut self, idf: Vec<f64>) {
        debug_assert_eq!(idf.len(), self.idf.len());
        self.idf = idf;
    }

    /// The word of `descriptor`: descend to the closest child (first wins ties) until a leaf.
    pub fn word(&self, descriptor: &Descriptor) -> u32 {
        self.words_of(std::slice::from_ref(descriptor))[0]
    }

    /// The word of each descriptor ([`Vocabulary::word`]).
    pub(crate) fn words_of(&self, descriptors: &[Descriptor]) -> Vec<u32> {
        words_of(self, descriptors)
    }

    /// The child of inner node `node` closest to `descriptor`, the first one on ties.
    #[allow(clippy::inline_always)] // compiled inside the popcnt kernel `words_of`
    #[inline(always)]
    fn closest_child(&self, node: Node, descriptor: &Descriptor) -> usize {
        let first = node.first_child as usize;
        let centres = &self.descriptors[first..first + node.children as usize];
        // A branch-free arg-min: distance and offset packed in one key (k <= MAX_K < 2^16), so
        // the smallest distance wins and then the first child.
        let mut best = u32::MAX;
        for (offset, centre) in centres.iter().enumerate() {
            best = best.min(descriptor.distance(centre) << 16 | offset as u32);
        }
        first + (best & 0xFFFF) as usize
    }

    /// The TF-IDF bag-of-words vector of a descriptor set (DBoW2's `transform`): each
    /// descriptor adds its word's IDF weight, stop words (weight 0) are skipped, and the result
    /// is L1-normalised. Deterministic.
    ///
    /// # Examples
    /// ```
    /// use gtslam_place::{Descriptor, TrainConfig, Vocabulary};
    ///
    /// // Images far apart in descriptor space, so no word occurs in all of them.
    /// let image = |fill: u8| -> Vec<Descriptor> {
    ///     (0..40u8)
    ///         .map(|i| {
    ///             let mut bytes = [fill; 32];
    ///             bytes[usize::from(i % 32)] = i;
    ///             Descriptor::from_bytes(&bytes)
    ///         })
    ///         .collect()
    /// };
    /// let images = vec![image(0x00), image(0x55), image(0xFF)];
    /// let config = TrainConfig { k: 3, levels: 2, seed: 1 };
    /// let vocabulary = Vocabulary::train(&images, &config)?;
    /// let v = vocabulary.transform(&images[0]);
    /// assert!(!v.is_empty());
    /// assert!((v.weights().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    /// assert!((v.score(&v) - 1.0).abs() < 1e-6);
    /// # Ok::<(), gtslam_place::PlaceError>(())
    /// ```
    pub fn transform(&self, descriptors: &[Descriptor]) -> BowVector {
        let contributions: Vec<(u32, f64)> = self
            .words_of(descriptors)
            .into_iter()
            .map(|word| (word, self.idf[word as usize]))
            .filter(|&(_, w)| w > 0.0)
            .collect();
        BowVector::from_contributions(contributions)
    }

    /// The vocabulary in gtslam's binary format (version 1, little endian): the magic
    /// `GTSLVOC\0`, the version, `k`, `L`, the weighting and scoring codes (DBoW2's numbering,
    /// both 0), the node count and per node its parent and 32-byte descriptor, the word count
    /// and per word its node and IDF weight, then an FNV-1a 64 checksum of everything before.
    pub fn to_bytes(&self) -> Vec<u8> {
        let (nodes, words) = self.tree();
        let mut w = Writer::new(VOCABULARY_MAGIC, VERSION);
        w.len(self.k);
        w.len(self.levels);
        w.u8(TF_IDF as u8);
        w.u8(L1_NORM as u8);
        w.len(nodes.len());
        for node in &nodes {
            w.u32(node.parent);
            w.bytes(&node.descriptor.to_bytes());
        }
        w.len(words.len());
        for word in &words {
            w.u32(word.node);
            w.f64(self.idf[word.word as usize]);
        }
        w.finish()
    }

    /// Reads [`Vocabulary::to_bytes`] output, validating everything; truncated, corrupt or
    /// inconsistent bytes give an error.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PlaceError> {
        let mut r = Reader::open(bytes, VOCABULARY_MAGIC, VERSION, "vocabulary")?;
        let k = r.u32()? as usize;
        let levels = r.u32()? as usize;
        let weighting = i64::from(r.u8()?);
        let scoring = i64::from(r.u8()?);
        check_schemes(scoring, weighting)?;
        let m = r.count(4 + DESCRIPTOR_BYTES)?;
        let mut nodes = Vec::with_capacity(m);
        for i in 0..m {
            let parent = r.u32()?;
            let descriptor = Descriptor::from_bytes(&r.descriptor()?);
            nodes.push(TreeNode {
                id: i as u32 + 1,
                parent,
                weight: 0.0,
                descriptor,
            });
        }
        let w = r.count(12)?;
        let mut words = Vec::with_capacity(w);
        for i in 0..w {
            let node = r.u32()?;
            let weight = r.f64()?;
            if let Some(n) = (node as usize)
                .checked_sub(1)
                .and_then(|n| nodes.get_mut(n))
            {
                n.weight = weight;
            }
            words.push(TreeWord {
                word: i as u32,
                node,
            });
        }
        r.finish()?;
        Self::from_tree(k, levels, &nodes, &words)
    }
}

popcnt_kernel! {
    /// The word of each descriptor, found for [`DESCENT_GROUP`] descriptors at a time, level by
    /// level: their descents are independent, so the CPU overlaps their cache misses in the
    /// tree instead of waiting on each in turn (1.3x faster at k = 9, L = 5).
    fn words_of(vocabulary: &Vocabulary, descriptors: &[Descriptor]) -> Vec<u32> {
        let mut words = Vec::with_capacity(descriptors.len());
        for group in descriptors.chunks(DESCENT_GROUP) {
            let mut at = [0usize; DESCENT_GROUP];
            let mut descending = true;
            while descending {
                descending = false;
                for (slot, descriptor) in at.iter_mut().zip(group) {
                    let node = vocabulary.nodes[*slot];
                    if node.children > 0 {
                        *slot = vocabulary.closest_child(node, descriptor);
                        descending = true;
                    }
                }
            }
            words.extend(at[..group.len()].iter().map(|&n| vocabulary.nodes[n].word));
        }
        words
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn descriptor(byte: u8) -> Descriptor {
        Descriptor::from_bytes(&[byte; DESCRIPTOR_BYTES])
    }

    /// The word of `d` by a plain descent over [`Vocabulary::tree`]: the closest child, the
    /// first listed on ties, until a node without children.
    fn reference_word(nodes: &[TreeNode], words: &[TreeWord], d: &Descriptor) -> u32 {
        let mut at = 0u32;
        loop {
            let mut best: Option<(u32, u32)> = None;
            for child in nodes.iter().filter(|n| n.parent == at && n.id != 0) {
                let distance = d.distance(&child.descriptor);
                if best.is_none_or(|(_, b)| distance < b) {
                    best = Some((child.id, distance));
                }
            }
            match best {
                Some((id, _)) => at = id,
                None => {
                    return words
                        .iter()
                        .find(|w| w.node == at)
                        .map_or(u32::MAX, |w| w.word)
                }
            }
        }
    }

    #[test]
    fn grouped_descent_equals_a_plain_descent() -> Result<(), PlaceError> {
        let images = crate::train::tests::clustered_images(12, 40, 3);
        let config = crate::TrainConfig {
            k: 3,
            levels: 4,
            seed: 2,
        };
        let vocabulary = Vocabulary::train(&images, &config)?;
        let (nodes, words) = vocabulary.tree();
        // 53 descriptors: three full groups of 16 and a short one, plus exact centres (ties
        // between equal children are the first listed).
        let mut queries: Vec<Descriptor> = images.concat().into_iter().take(45).collect();
        queries.extend(
            nodes
                .iter()
                .step_by(nodes.len().div_ceil(8))
                .map(|n| n.descriptor),
        );
        let found = vocabulary.words_of(&queries);
        assert_eq!(found.len(), queries.len());
        for (d, &word) in queries.iter().zip(&found) {
            assert_eq!(word, reference_word(&nodes, &words, d));
            assert_eq!(vocabulary.word(d), word);
        }
        Ok(())
    }

    /// Root → {1: (word 0), 2 → {3: (word 2), 4: (word 1)}}, listed out of breadth-first order.
    pub(crate) fn small_tree() -> (Vec<TreeNode>, Vec<TreeWord>) {
        let node = |id, parent, weight, byte| TreeNode {
            id,
            parent,
            weight,
            descriptor: descriptor(byte),
        };
        let nodes = vec![
            node(2, 0, 0.0, 0xF0),
            node(4, 2, 0.7, 0xFF),
            node(1, 0, 0.5, 0x00),
            node(3, 2, 0.3, 0xF0),
        ];
        let words = vec![
            TreeWord { word: 0, node: 1 },
            TreeWord { word: 2, node: 3 },
            TreeWord { word: 1, node: 4 },
        ];
        (nodes, words)
    }

    #[test]
    fn descent_picks_the_closest_child_and_the_first_on_ties() -> Result<(), PlaceError> {
        let (nodes, words) = small_tree();
        let v = Vocabulary::from_tree(2, 2, &nodes, &words)?;
        assert_eq!(v.words(), 3);
        assert_eq!(v.word(&descriptor(0x01)), 0);
        assert_eq!(v.word(&descriptor(0xFE)), 1);
        assert_eq!(v.word(&descriptor(0xF0)), 2);
        // 0x3C is 4 bits from both 0x00 and 0xF0: node 2 is listed first, so it wins; below it
        // 0x3C is 4 bits from 0xFF and 0xF0, and node 4 is listed first.
        assert_eq!(v.word(&descriptor(0x3C)), 1);
        Ok(())
    }

    #[test]
    fn transform_is_normalised_tf_idf() -> Result<(), PlaceError> {
        let (nodes, words) = small_tree();
        let v = Vocabulary::from_tree(2, 2, &nodes, &words)?;
        let bow = v.transform(&[descriptor(0x00), descriptor(0x00), descriptor(0xFF)]);
        assert_eq!(bow.words(), &[0, 1]);
        let total = 2.0 * 0.5 + 0.7;
        assert!((bow.weights()[0] - 1.0 / total).abs() < 1e-15);
        assert!((bow.weights()[1] - 0.7 / total).abs() < 1e-15);
        Ok(())
    }

    #[test]
    fn tree_and_bytes_round_trip() -> Result<(), PlaceError> {
        let (nodes, words) = small_tree();
        let v = Vocabulary::from_tree(2, 2, &nodes, &words)?;
        let (n2, w2) = v.tree();
        assert_eq!(Vocabulary::from_tree(2, 2, &n2, &w2)?, v);
        assert_eq!(Vocabulary::from_bytes(&v.to_bytes())?, v);
        Ok(())
    }

    #[test]
    fn malformed_trees_are_rejected() {
        let (nodes, words) = small_tree();
        let check = |k, levels, nodes: &[TreeNode], words: &[TreeWord]| {
            assert!(matches!(
                Vocabulary::from_tree(k, levels, nodes, words),
                Err(PlaceError::Corrupt(_))
            ));
        };
        check(1, 2, &nodes, &words);
        check(2, 1, &nodes, &words);
        check(2, 2, &[], &[]);
        let mut cycle = nodes.clone();
        cycle[0].parent = 4; // 2 → 4 → 2
        check(2, 2, &cycle, &words);
        let mut dangling = nodes.clone();
        dangling[2].parent = 9;
        check(2, 2, &dangling, &words);
        let mut repeated = nodes.clone();
        repeated[3].id = 1;
        check(2, 2, &repeated, &words);
        check(2, 2, &nodes, &words[..2]);
        let mut inner_word = words.clone();
        inner_word[0].node = 2;
        check(2, 2, &nodes, &inner_word);
        let mut twice = words.clone();
        twice[1].word = 0;
        check(2, 2, &nodes, &twice);
        let mut bad_weight = nodes.clone();
        bad_weight[1].weight = f64::NAN;
        check(2, 2, &bad_weight, &words);
    }

    #[test]
    fn only_l1_tf_idf_is_supported() {
        assert!(check_schemes(0, 0).is_ok());
        let err = check_schemes(1, 0).map_err(|e| e.to_string());
        assert!(err.is_err_and(|m| m.contains("L2_NORM")));
        let err = check_schemes(0, 3).map_err(|e| e.to_string());
        assert!(err.is_err_and(|m| m.contains("BINARY")));
        assert!(check_schemes(17, 0).is_err());
    }
}
