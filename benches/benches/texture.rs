//! Criterion benchmarks of the texture kernels on the paper's image size (1266 x 711).
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use gtslam_bench::SplitMix64;
use gtslam_texture::{
    histograms, jih_score, kl_divergence, kld_score, HistogramAccumulator, DEFAULT_EPS,
};
use ndarray::{Array2, Array3, Axis, Slice};

const HEIGHT: usize = 711;
const WIDTH: usize = 1266;

/// A float uniform in [-1, 1), from the top 24 bits of one draw.
fn signed(rng: &mut SplitMix64) -> f32 {
    (rng.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
}

/// A floor-like texture: octaves of bilinearly upsampled noise (cells of 1 to 64 pixels, amplitude
/// ∝ cell^¼), shared across channels with a per-channel tint, mean ~120, clipped to u8.
fn texture(height: usize, width: usize, channels: usize, seed: u64) -> Array3<u8> {
    let mut rng = SplitMix64::new(seed);
    let mut field = Array3::<f32>::zeros((height, width, channels));
    for octave in 0..7 {
        let cell = 1usize << octave;
        let amplitude = (cell as f32).powf(0.25);
        let (gh, gw) = (height / cell + 2, width / cell + 2);
        let grid = Array2::from_shape_simple_fn((gh, gw), || signed(&mut rng));
        let tint: Vec<f32> = (0..channels)
            .map(|_| 1.0 + 0.2 * signed(&mut rng))
            .collect();
        for ((y, x, c), v) in field.indexed_iter_mut() {
            let (fy, fx) = (y as f32 / cell as f32, x as f32 / cell as f32);
            let (y0, x0) = (fy as usize, fx as usize);
            let (ty, tx) = (fy - y0 as f32, fx - x0 as f32);
            let top = grid[[y0, x0]] * (1.0 - tx) + grid[[y0, x0 + 1]] * tx;
            let bottom = grid[[y0 + 1, x0]] * (1.0 - tx) + grid[[y0 + 1, x0 + 1]] * tx;
            *v += amplitude * tint[c] * (top * (1.0 - ty) + bottom * ty);
        }
    }
    field.mapv(|v| (120.0 + 12.0 * v).clamp(0.0, 255.0) as u8)
}

fn bench_histograms(c: &mut Criterion) {
    let image = texture(HEIGHT, WIDTH, 3, 1);
    let mut group = c.benchmark_group("histograms");
    group.bench_function("contiguous_1266x711x3", |b| {
        b.iter(|| histograms(black_box(image.view())));
    });
    let flipped = image.slice_axis(Axis(1), Slice::new(0, None, -1));
    group.bench_function("reversed_columns_1266x711x3", |b| {
        b.iter(|| histograms(black_box(flipped)));
    });
    let channel = image.slice_axis(Axis(2), Slice::from(1..2));
    group.bench_function("channel_slice_1266x711", |b| {
        b.iter(|| histograms(black_box(channel)));
    });
    group.bench_function("accumulator_add_1266x711x3", |b| {
        let mut acc = HistogramAccumulator::new();
        b.iter(|| acc.add(black_box(image.view())));
    });
    group.finish();
}

fn bench_kld(c: &mut Criterion) {
    let image = texture(HEIGHT, WIDTH, 3, 2);
    let mut acc = HistogramAccumulator::new();
    for seed in 3..6 {
        acc.add(texture(HEIGHT / 2, WIDTH / 2, 3, seed).view())
            .expect("valid image");
    }
    let baseline = acc.distribution().expect("non-empty accumulator");
    let p = histograms(image.view()).expect("valid image");
    let (p0, q0) = (p.row(0).to_vec(), baseline.row(0).to_vec());
    let mut group = c.benchmark_group("kld");
    group.bench_function("kl_divergence_256", |b| {
        b.iter(|| kl_divergence(black_box(&p0), black_box(&q0), DEFAULT_EPS, true));
    });
    group.bench_function("kld_score_1266x711x3", |b| {
        b.iter(|| kld_score(black_box(image.view()), baseline.view(), DEFAULT_EPS, true));
    });
    group.finish();
}

fn bench_jih(c: &mut Criterion) {
    let a = texture(HEIGHT, WIDTH, 1, 7).index_axis_move(Axis(2), 0);
    let b = texture(HEIGHT, WIDTH, 1, 8).index_axis_move(Axis(2), 0);
    let mut group = c.benchmark_group("jih");
    for bins in [256, 10] {
        group.bench_function(format!("jih_score_{bins}_1266x711"), |bench| {
            bench.iter(|| jih_score(black_box(a.view()), black_box(b.view()), bins));
        });
    }
    group.finish();
}

criterion_group!(benches, bench_histograms, bench_kld, bench_jih);
criterion_main!(benches);
