//! Place recognition: vocabulary transform, database add, and query time against database size
//! (100 to 100 000 stored frames) with a k = 9, L = 5 vocabulary, with and without the
//! transform of the query's descriptors (`query` and `query_bow`), and the exact Hamming 2-NN
//! matcher with the ratio test (`match/ratio_1000x1000`).
//!
//! Inputs are "random but clustered" ORB-like descriptors: 8 192 random 256-bit prototypes, and
//! each descriptor is a uniformly drawn prototype with 24 random bits flipped (ORB matches lie
//! about 20-60 bits apart, unrelated descriptors about 128). Every frame, stored or queried,
//! holds 1 000 descriptors (about 990 distinct words); the 100 000-frame database holds 99
//! million postings (1.2 GB). The vocabulary is trained once on 100 frames (100 000
//! descriptors). Frames share no place structure (every frame draws from all prototypes), so
//! posting lists are as long as they get: a pessimistic stand-in for a real floor.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::Arc;
use std::thread;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use gtslam_bench::SplitMix64;
use gtslam_place::{
    ratio_matches, Descriptor, PlaceDatabase, QueryConfig, TrainConfig, Vocabulary,
};

const PROTOTYPES: usize = 8192;
const FLIPPED_BITS: usize = 24;
const FRAME_DESCRIPTORS: usize = 1000;

fn prototypes() -> Vec<[u8; 32]> {
    let mut rng = SplitMix64::new(1);
    (0..PROTOTYPES)
        .map(|_| {
            let mut bytes = [0u8; 32];
            for chunk in bytes.chunks_exact_mut(8) {
                chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
            }
            bytes
        })
        .collect()
}

/// Frame `index`: descriptors drawn around the prototypes.
fn frame(prototypes: &[[u8; 32]], index: u64) -> Vec<Descriptor> {
    let mut rng = SplitMix64::new(index.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xFEED);
    (0..FRAME_DESCRIPTORS)
        .map(|_| {
            let mut bytes = prototypes[rng.below(prototypes.len())];
            for _ in 0..FLIPPED_BITS {
                let bit = rng.below(256);
                bytes[bit / 8] ^= 1 << (bit % 8);
            }
            Descriptor::from_bytes(&bytes)
        })
        .collect()
}

fn vocabulary(prototypes: &[[u8; 32]]) -> Arc<Vocabulary> {
    let training: Vec<Vec<Descriptor>> =
        (0..100).map(|i| frame(prototypes, 1_000_000 + i)).collect();
    let config = TrainConfig {
        k: 9,
        levels: 5,
        seed: 0,
    };
    match Vocabulary::train(&training, &config) {
        Ok(v) => Arc::new(v),
        Err(e) => panic!("training failed: {e}"),
    }
}

/// A database of frames `0..frames`, transformed on all cores.
fn database(vocabulary: &Arc<Vocabulary>, prototypes: &[[u8; 32]], frames: usize) -> PlaceDatabase {
    let threads = thread::available_parallelism().map_or(1, usize::from);
    let per_thread = frames.div_ceil(threads);
    let vectors: Vec<_> = thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    let start = t * per_thread;
                    (start..frames.min(start + per_thread))
                        .map(|i| vocabulary.transform(&frame(prototypes, i as u64)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut db = PlaceDatabase::new(Arc::clone(vocabulary));
    for v in &vectors {
        if let Err(e) = db.add_bow(v) {
            panic!("add failed: {e}");
        }
    }
    db
}

fn bench_place(c: &mut Criterion) {
    let prototypes = prototypes();
    let vocabulary = vocabulary(&prototypes);
    // Frame 7 is stored too: the authors add a frame before querying with it.
    let query = frame(&prototypes, 7);
    let vector = vocabulary.transform(&query);

    let mut group = c.benchmark_group("place");
    group.bench_function("transform", |b| {
        b.iter(|| vocabulary.transform(black_box(&query)));
    });
    let config = QueryConfig::default();
    for frames in [100, 1000, 10_000, 100_000] {
        let mut db = database(&vocabulary, &prototypes, frames);
        group.bench_with_input(BenchmarkId::new("query", frames), &frames, |b, _| {
            b.iter(|| db.query(black_box(&query), &config));
        });
        // The index alone: a frame that is added and then queried is transformed once.
        group.bench_with_input(BenchmarkId::new("query_bow", frames), &frames, |b, _| {
            b.iter(|| db.query_bow(black_box(&vector), &config));
        });
        if frames == 10_000 {
            // Adding costs a transform plus one push per word, whatever the size.
            group.bench_function("add_to_10000", |b| {
                b.iter(|| db.add(black_box(&query)));
            });
        }
    }
    group.finish();

    // The matcher of odometry and loop verification: 1 000 x 1 000 exact Hamming 2-NN (its
    // cost does not depend on the content).
    let other = frame(&prototypes, 8);
    let mut matching = c.benchmark_group("match");
    matching.bench_function("ratio_1000x1000", |b| {
        b.iter(|| ratio_matches(black_box(&query), black_box(&other), 0.5));
    });
    matching.finish();

    let mut training = c.benchmark_group("place_train");
    training.sample_size(10);
    let images: Vec<Vec<Descriptor>> = (0..20).map(|i| frame(&prototypes, 2_000_000 + i)).collect();
    training.bench_function("train_k9_l5_20x1000", |b| {
        b.iter(|| Vocabulary::train(black_box(&images), &TrainConfig::default()));
    });
    training.finish();
}

criterion_group!(benches, bench_place);
criterion_main!(benches);
