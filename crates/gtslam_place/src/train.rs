//! Vocabulary training: hierarchical k-majority clustering (DBoW2's `HKmeansStep` for binary
//! descriptors) and IDF weights from the training images.

use std::collections::VecDeque;

use gtslam_estimate::SplitMix64;
use rayon::prelude::*;

use crate::descriptor::{BitCounts, Descriptor};
use crate::error::PlaceError;
use crate::vocabulary::{TreeNode, TreeWord, Vocabulary, MAX_K, MAX_LEVELS};

/// DBoW2 iterates k-majority until the assignment stops changing; we stop there too, or after
/// this many updates (a guard against rare oscillation).
const MAX_ITERATIONS: usize = 100;
/// Descriptors per parallel work item in the assignment step.
const CHUNK: usize = 4096;

/// Parameters of [`Vocabulary::train`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainConfig {
    /// Branching factor, `2..=1024` (DBoW2 and the authors: 9).
    pub k: usize,
    /// Depth below the root, `1..=32` (DBoW2 and the authors: 5); at most `k^levels` words.
    pub levels: usize,
    /// Seed of the k-means++ seeding; equal seeds and data give equal vocabularies.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            k: 9,
            levels: 5,
            seed: 0,
        }
    }
}

/// The seed of child `index` of a node seeded with `seed`: each subtree draws from its own
/// stream, so the result does not depend on how rayon schedules the subtrees.
fn child_seed(seed: u64, index: usize) -> u64 {
    SplitMix64::new(seed ^ (index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// A cluster centre with the subtree grown from its members.
struct Subtree {
    centre: Descriptor,
    children: Vec<Subtree>,
}

/// Index of the centre closest to `d`, the first winning ties.
fn nearest(d: &Descriptor, centres: &[Descriptor]) -> u32 {
    let mut best = 0;
    let mut best_distance = u32::MAX;
    for (i, c) in centres.iter().enumerate() {
        let distance = d.distance(c);
        if distance < best_distance {
            best_distance = distance;
            best = i;
        }
    }
    best as u32
}

/// DBoW2's k-means++ seeding for Hamming distance: a uniform first centre, then each next
/// centre drawn with probability proportional to its distance D(x) to the closest chosen one
/// (DBoW2 uses D(x), not D(x)²). Stops early when every member coincides with a centre.
fn seed_centres(
    all: &[Descriptor],
    members: &[u32],
    k: usize,
    rng: &mut SplitMix64,
) -> Vec<Descriptor> {
    let first = all[members[rng.below(members.len())] as usize];
    let mut centres = vec![first];
    let mut distances: Vec<u32> = members
        .iter()
        .map(|&m| all[m as usize].distance(&first))
        .collect();
    while centres.len() < k {
        let total: u64 = distances.iter().map(|&d| u64::from(d)).sum();
        if total == 0 {
            break;
        }
        let cut = rng.below(total as usize) as u64 + 1;
        let mut cumulative = 0u64;
        let mut chosen = members.len() - 1;
        for (i, &d) in distances.iter().enumerate() {
            cumulative += u64::from(d);
            if cumulative >= cut {
                chosen = i;
                break;
            }
        }
        let centre = all[members[chosen] as usize];
        centres.push(centre);
        for (d, &m) in distances.iter_mut().zip(members) {
            *d = (*d).min(all[m as usize].distance(&centre));
        }
    }
    centres
}

/// Assigns each member to its nearest centre; returns whether any assignment changed and the
/// bit counts of each cluster. Integer counts make the parallel reduction exact.
fn assign(
    all: &[Descriptor],
    members: &[u32],
    centres: &[Descriptor],
    assignment: &mut [u32],
) -> (bool, Vec<BitCounts>) {
    let empty = || (false, vec![BitCounts::default(); centres.len()]);
    members
        .par_chunks(CHUNK)
        .zip(assignment.par_chunks_mut(CHUNK))
        .map(|(members, assignment)| {
            let (mut changed, mut counts) = empty();
            for (&m, slot) in members.iter().zip(assignment) {
                let d = &all[m as usize];
                let c = nearest(d, centres);
                changed |= *slot != c;
                *slot = c;
                counts[c as usize].add(d);
            }
            (changed, counts)
        })
        .reduce(empty, |(changed_a, mut a), (changed_b, b)| {
            for (x, y) in a.iter_mut().zip(&b) {
                x.merge(y);
            }
            (changed_a || changed_b, a)
        })
}

/// Clusters `members` into at most `k` groups: one per distinct descriptor when there are at
/// most `k` members (DBoW2's trivial case, without the duplicate words identical descriptors
/// would make), else k-majority from a k-means++ seeding. Empty clusters are dropped.
fn cluster(
    all: &[Descriptor],
    members: &[u32],
    k: usize,
    seed: u64,
) -> (Vec<Descriptor>, Vec<Vec<u32>>) {
    if members.len() <= k {
        let mut centres: Vec<Descriptor> = Vec::new();
        let mut groups: Vec<Vec<u32>> = Vec::new();
        for &m in members {
            let d = all[m as usize];
            if let Some(i) = centres.iter().position(|c| *c == d) {
                groups[i].push(m);
            } else {
                centres.push(d);
                groups.push(vec![m]);
            }
        }
        return (centres, groups);
    }
    let mut rng = SplitMix64::new(seed);
    let mut centres = seed_centres(all, members, k, &mut rng);
    let mut assignment = vec![u32::MAX; members.len()];
    let (_, mut counts) = assign(all, members, &centres, &mut assignment);
    for _ in 0..MAX_ITERATIONS {
        for (centre, count) in centres.iter_mut().zip(&counts) {
            if count.members() > 0 {
                *centre = count.majority();
            }
        }
        let (changed, next) = assign(all, members, &centres, &mut assignment);
        counts = next;
        if !changed {
            break;
        }
    }
    let mut groups = vec![Vec::new(); centres.len()];
    for (&m, &c) in members.iter().zip(&assignment) {
        groups[c as usize].push(m);
    }
    centres
        .into_iter()
        .zip(groups)
        .filter(|(_, g)| !g.is_empty())
        .unzip()
}

/// The children of a node at depth `level - 1` whose training descriptors are `members`.
/// A node whose members are all identical gets no children (DBoW2 would grow a chain of single
/// children below it, with the same words).
fn grow(
    all: &[Descriptor],
    members: &[u32],
    level: usize,
    config: &TrainConfig,
    seed: u64,
) -> Vec<Subtree> {
    let (centres, groups) = cluster(all, members, config.k, seed);
    if centres.len() < 2 && level > 1 {
        return Vec::new();
    }
    centres
        .into_par_iter()
        .zip(groups)
        .enumerate()
        .map(|(i, (centre, group))| Subtree {
            centre,
            children: if level < config.levels && group.len() > 1 {
                grow(all, &group, level + 1, config, child_seed(seed, i))
            } else {
                Vec::new()
            },
        })
        .collect()
}

/// IDF weights `ln(N / N_w)`: `N` training images (empty ones included, as in DBoW2), `N_w`
/// of them containing word `w`; 0 for a word no image reaches.
fn idf_weights(vocabulary: &Vocabulary, images: &[Vec<Descriptor>]) -> Vec<f64> {
    let per_image: Vec<Vec<u32>> = images
        .par_iter()
        .map(|image| {
            let mut words = vocabulary.words_of(image);
            words.sort_unstable();
            words.dedup();
            words
        })
        .collect();
    let mut containing = vec![0u32; vocabulary.words()];
    for word in per_image.iter().flatten() {
        containing[*word as usize] += 1;
    }
    let n = images.len() as f64;
    containing
        .iter()
        .map(|&c| if c > 0 { (n / f64::from(c)).ln() } else { 0.0 })
        .collect()
}

impl Vocabulary {
    /// Trains a vocabulary from the descriptors of training images, one slice per image
    /// (DBoW2's `create`): hierarchical k-majority clustering with k-means++ seeding and Hamming
    /// distance to `levels` levels, the leaves becoming words, then TF-IDF weights from the same
    /// images. Deterministic for a given seed, whatever the number of threads.
    ///
    /// Needs at least two images (with one, every IDF weight is `ln 1 = 0`) and at least one
    /// descriptor.
    pub fn train(images: &[Vec<Descriptor>], config: &TrainConfig) -> Result<Self, PlaceError> {
        if !(2..=MAX_K).contains(&config.k) {
            return Err(PlaceError::InvalidParameter {
                name: "k",
                value: config.k.to_string(),
                expected: "in 2..=1024",
            });
        }
        if !(1..=MAX_LEVELS).contains(&config.levels) {
            return Err(PlaceError::InvalidParameter {
                name: "levels",
                value: config.levels.to_string(),
                expected: "in 1..=32",
            });
        }
        if images.len() < 2 {
            return Err(PlaceError::NoTrainingData(format!(
                "TF-IDF weights need at least 2 training images, got {}",
                images.len()
            )));
        }
        let all: Vec<Descriptor> = images.concat();
        if all.is_empty() {
            return Err(PlaceError::NoTrainingData(
                "the training images hold no descriptors".to_owned(),
            ));
        }
        let Ok(count) = u32::try_from(all.len()) else {
            return Err(PlaceError::NoTrainingData(format!(
                "at most {} training descriptors are supported, got {}",
                u32::MAX,
                all.len()
            )));
        };
        let members: Vec<u32> = (0..count).collect();
        let roots = grow(&all, &members, 1, config, config.seed);
        let (nodes, words) = flatten(&roots);
        let mut vocabulary = Self::from_tree(config.k, config.levels, &nodes, &words)?;
        let idf = idf_weights(&vocabulary, images);
        vocabulary.set_idf(idf);
        Ok(vocabulary)
    }
}

/// Lists the subtrees breadth first in DBoW2's layout, numbering the leaves as words.
fn flatten(roots: &[Subtree]) -> (Vec<TreeNode>, Vec<TreeWord>) {
    let mut nodes = Vec::new();
    let mut words = Vec::new();
    let mut queue: VecDeque<(&Subtree, u32)> = roots.iter().map(|t| (t, 0)).collect();
    while let Some((subtree, parent)) = queue.pop_front() {
        let id = nodes.len() as u32 + 1;
        nodes.push(TreeNode {
            id,
            parent,
            weight: 0.0,
            descriptor: subtree.centre,
        });
        if subtree.children.is_empty() {
            words.push(TreeWord {
                word: words.len() as u32,
                node: id,
            });
        }
        queue.extend(subtree.children.iter().map(|c| (c, id)));
    }
    (nodes, words)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `images` images of `per_image` descriptors drawn around 16 random prototypes with a few
    /// flipped bits each, so the data has real cluster structure.
    pub(crate) fn clustered_images(
        images: usize,
        per_image: usize,
        seed: u64,
    ) -> Vec<Vec<Descriptor>> {
        let mut rng = SplitMix64::new(seed);
        let mut random = || {
            let mut bytes = [0u8; 32];
            for chunk in bytes.chunks_exact_mut(8) {
                chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
            }
            bytes
        };
        let prototypes: Vec<[u8; 32]> = (0..16).map(|_| random()).collect();
        let mut rng = SplitMix64::new(seed ^ 0xABCD);
        (0..images)
            .map(|_| {
                (0..per_image)
                    .map(|_| {
                        let mut bytes = prototypes[rng.below(16)];
                        for _ in 0..8 {
                            let bit = rng.below(256);
                            bytes[bit / 8] ^= 1 << (bit % 8);
                        }
                        Descriptor::from_bytes(&bytes)
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn training_is_deterministic_and_respects_k_and_levels() -> Result<(), PlaceError> {
        let images = clustered_images(12, 60, 3);
        let config = TrainConfig {
            k: 4,
            levels: 3,
            seed: 7,
        };
        let a = Vocabulary::train(&images, &config)?;
        let b = Vocabulary::train(&images, &config)?;
        assert_eq!(a, b);
        assert!(a.words() > 16 && a.words() <= 64, "{} words", a.words());
        let (nodes, _) = a.tree();
        let mut children = vec![0usize; nodes.len() + 1];
        for node in &nodes {
            children[node.parent as usize] += 1;
        }
        assert!(children.iter().all(|&c| c <= 4));
        // The final assignment of every level is to the nearest final centre, so the descent
        // reproduces it: every word is reached by some training descriptor.
        let mut reached = vec![false; a.words()];
        for d in images.iter().flatten() {
            reached[a.word(d) as usize] = true;
        }
        assert!(reached.iter().all(|&r| r));
        assert!(a.idf().iter().all(|&w| (0.0..=12f64.ln()).contains(&w)));
        Ok(())
    }

    #[test]
    fn clusters_follow_the_prototypes() -> Result<(), PlaceError> {
        let images = clustered_images(20, 50, 11);
        let config = TrainConfig {
            k: 16,
            levels: 1,
            seed: 0,
        };
        let vocabulary = Vocabulary::train(&images, &config)?;
        // Descriptors a few bits apart (same prototype) land in the same word far more often
        // than chance.
        let all: Vec<Descriptor> = images.concat();
        let mut same = 0;
        let mut close = 0;
        for pair in all.windows(2) {
            if pair[0].distance(&pair[1]) < 40 {
                close += 1;
                same += usize::from(vocabulary.word(&pair[0]) == vocabulary.word(&pair[1]));
            }
        }
        assert!(close > 20 && same * 10 >= close * 9, "{same} of {close}");
        Ok(())
    }

    #[test]
    fn bad_parameters_and_data_are_rejected() {
        let images = clustered_images(3, 10, 1);
        let with = |k, levels| TrainConfig { k, levels, seed: 0 };
        assert!(matches!(
            Vocabulary::train(&images, &with(1, 2)),
            Err(PlaceError::InvalidParameter { name: "k", .. })
        ));
        assert!(matches!(
            Vocabulary::train(&images, &with(3, 0)),
            Err(PlaceError::InvalidParameter { name: "levels", .. })
        ));
        assert!(matches!(
            Vocabulary::train(&images[..1], &with(3, 2)),
            Err(PlaceError::NoTrainingData(_))
        ));
        assert!(matches!(
            Vocabulary::train(&[Vec::new(), Vec::new()], &with(3, 2)),
            Err(PlaceError::NoTrainingData(_))
        ));
    }

    #[test]
    fn identical_descriptors_make_a_single_word() -> Result<(), PlaceError> {
        let d = Descriptor::from_bytes(&[7; 32]);
        let images = vec![vec![d; 20], vec![d; 5], Vec::new()];
        let vocabulary = Vocabulary::train(&images, &TrainConfig::default())?;
        assert_eq!(vocabulary.words(), 1);
        assert!((vocabulary.idf()[0] - 1.5f64.ln()).abs() < 1e-15);
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn trained_vocabularies_round_trip_and_transform_deterministically(
            seed in any::<u64>(), k in 2usize..6, levels in 1usize..4,
        ) {
            let images = clustered_images(5, 30, seed);
            let config = TrainConfig { k, levels, seed };
            let vocabulary = Vocabulary::train(&images, &config).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let bytes = vocabulary.to_bytes();
            let back = Vocabulary::from_bytes(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&back, &vocabulary);
            prop_assert_eq!(back.to_bytes(), bytes);
            for image in &images {
                let v = vocabulary.transform(image);
                prop_assert_eq!(&v, &back.transform(image));
                prop_assert_eq!(&v, &vocabulary.transform(image));
                if !v.is_empty() {
                    // Each weight is off by less than one unit of 2⁻³¹ (fixed_weight).
                    prop_assert!((v.score(&v) - 1.0).abs() <= v.len() as f64 * 2f64.powi(-31));
                }
                for other in &images {
                    let s = v.score(&vocabulary.transform(other));
                    prop_assert!((0.0..=1.0).contains(&s));
                }
            }
        }
    }
}
