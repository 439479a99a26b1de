//! Criterion benchmarks of the robust SE(2) estimator on 1 000 matches, 40 % of them false,
//! and on 250 matches of an aliased floor (the true step, an alias a quarter turn away, junk).
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use gtslam_bench::SplitMix64;
use gtslam_estimate::{estimate_rigid_transform, EstimateConfig, Init, Loss, RansacConfig};
use nalgebra::{Isometry2, Point2, Vector2};

const MATCHES: usize = 1000;
const OUTLIER_FRACTION: f64 = 0.4;

/// A point uniform over a 0.6 m × 0.35 m camera footprint.
fn point(rng: &mut SplitMix64) -> Point2<f64> {
    Point2::new(0.6 * rng.uniform() - 0.3, 0.35 * rng.uniform() - 0.175)
}

/// Roughly Gaussian noise of standard deviation `sigma` (sum of 4 uniforms).
fn noise(rng: &mut SplitMix64, sigma: f64) -> f64 {
    let s: f64 = (0..4).map(|_| rng.uniform() - 0.5).sum();
    s * sigma * 3f64.sqrt()
}

/// Matches between successive floor frames: the true motion with 0.2 mm noise, and false
/// matches placed uniformly over the footprint.
fn matches(seed: u64) -> (Vec<Point2<f64>>, Vec<Point2<f64>>, Isometry2<f64>) {
    let mut rng = SplitMix64::new(seed);
    let truth = Isometry2::new(Vector2::new(0.12, -0.05), 0.4);
    let outliers = (OUTLIER_FRACTION * MATCHES as f64) as usize;
    let points_b: Vec<_> = (0..MATCHES).map(|_| point(&mut rng)).collect();
    let points_a = points_b
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if i < outliers {
                truth * point(&mut rng)
            } else {
                truth * p + Vector2::new(noise(&mut rng, 2e-4), noise(&mut rng, 2e-4))
            }
        })
        .collect();
    (points_a, points_b, truth)
}

fn bench_estimate(c: &mut Criterion) {
    let (points_a, points_b, truth) = matches(7);
    let mut group = c.benchmark_group("estimate_1000_matches_40pct_outliers");
    let losses = [
        ("huber", Loss::Huber { c: 1.345 }),
        ("cauchy", Loss::Cauchy { c: 1.0 }),
        ("geman_mcclure", Loss::GemanMcClure { c: 0.354 }),
    ];
    for (init_name, init) in [
        ("ransac", Init::Ransac),
        ("kabsch", Init::Kabsch),
        ("identity", Init::Identity),
    ] {
        for (loss_name, loss) in losses {
            // The default profile's tight σ; the paper's σ = 1 m is benchmarked below.
            let config = EstimateConfig {
                loss,
                sigma: 0.005,
                init,
                ..EstimateConfig::default()
            };
            // The robust starts must recover the motion; from the identity, Geman–McClure with
            // a tight σ may stall in a wrong basin (why the default start is RANSAC).
            let error = estimate_rigid_transform(&points_a, &points_b, &config)
                .map(|e| (e.pose.translation.vector - truth.translation.vector).norm());
            let robust_start = init != Init::Identity;
            assert!(
                matches!(error, Ok(e) if !robust_start || e < 1e-4),
                "{init_name}/{loss_name}: {error:?}"
            );
            group.bench_function(format!("{init_name}/{loss_name}/sigma_5mm"), |b| {
                b.iter(|| {
                    estimate_rigid_transform(black_box(&points_a), black_box(&points_b), &config)
                });
            });
        }
    }
    let paper = EstimateConfig {
        init: Init::Identity,
        ..EstimateConfig::default()
    };
    group.bench_function("identity/geman_mcclure/paper_sigma_1m", |b| {
        b.iter(|| estimate_rigid_transform(black_box(&points_a), black_box(&points_b), &paper));
    });
    group.finish();
}

/// 250 matches between successive frames of a floor that repeats: 90 of the true step, 60 of an
/// alias (a tile's print a quarter turn away), 100 false; 0.2 mm noise.
fn aliased_matches() -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
    let mut rng = SplitMix64::new(9);
    let truth = Isometry2::new(Vector2::new(0.33, -0.01), 0.02);
    let alias = truth * Isometry2::new(Vector2::new(0.05, 0.02), std::f64::consts::FRAC_PI_2);
    let points_b: Vec<_> = (0..250).map(|_| point(&mut rng)).collect();
    let points_a = points_b
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let jitter = Vector2::new(noise(&mut rng, 2e-4), noise(&mut rng, 2e-4));
            match i {
                0..90 => truth * p + jitter,
                90..150 => alias * p + jitter,
                _ => truth * point(&mut rng),
            }
        })
        .collect();
    (points_a, points_b)
}

fn bench_runner_up(c: &mut Criterion) {
    let (points_a, points_b) = aliased_matches();
    let mut group = c.benchmark_group("estimate_250_matches_aliased");
    for ratio in [0.0, 0.5] {
        let config = EstimateConfig {
            loss: Loss::Cauchy { c: 1.0 },
            sigma: 0.005,
            ransac: RansacConfig {
                runner_up_ratio: ratio,
                ..RansacConfig::default()
            },
            ..EstimateConfig::default()
        };
        let estimate = estimate_rigid_transform(&points_a, &points_b, &config);
        assert!(
            matches!(&estimate, Ok(e) if e.inliers >= 90 && e.runner_up_inliers >= 60),
            "{estimate:?}"
        );
        group.bench_function(format!("ransac/cauchy/runner_up_ratio_{ratio}"), |b| {
            b.iter(|| {
                estimate_rigid_transform(black_box(&points_a), black_box(&points_b), &config)
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_estimate, bench_runner_up);
criterion_main!(benches);
