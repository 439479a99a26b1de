//! Criterion benchmarks of the geometry kernels: the paper's camera (1266 x 711 pixels, 0.72 m
//! above the floor) and footprint-sized polygons (0.99 x 0.55 m) scattered over a 5 x 5 m floor.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use gtslam_bench::SplitMix64;
use gtslam_geometry::{
    footprint, overlap_area, overlap_areas, simple_overlap_area, Distortion, FloorCamera,
    Intrinsics, Lens, LensModel, ProjectionMode, RemapTable,
};
use nalgebra::{Matrix3, Matrix4, Point2};

const WIDTH: u32 = 1266;
const HEIGHT: u32 = 711;

/// A down-looking camera 0.72 m above the floor, tilted 3° forward, f = 1140 px.
fn camera() -> FloorCamera {
    let k = Matrix3::new(1140.0, 0.0, 633.0, 0.0, 1140.0, 355.5, 0.0, 0.0, 1.0);
    let pitch = std::f64::consts::FRAC_PI_2 - 3f64.to_radians();
    let (s, c) = pitch.sin_cos();
    let t_rc = Matrix4::new(
        c, 0.0, s, 0.05, //
        0.0, 1.0, 0.0, 0.0, //
        -s, 0.0, c, 0.72, //
        0.0, 0.0, 0.0, 1.0,
    );
    FloorCamera::new(&k, &t_rc).expect("valid benchmark camera")
}

/// A 0.99 x 0.55 m rectangle centred at (x, y), rotated by `theta`, counter-clockwise.
fn rectangle(x: f64, y: f64, theta: f64) -> [Point2<f64>; 4] {
    let (s, c) = theta.sin_cos();
    [
        (-0.495, -0.275),
        (0.495, -0.275),
        (0.495, 0.275),
        (-0.495, 0.275),
    ]
    .map(|(u, v)| Point2::new(x + c * u - s * v, y + s * u + c * v))
}

/// `count` rectangles at random positions and headings on a 5 x 5 m floor.
fn scattered(count: usize, seed: u64) -> Vec<[Point2<f64>; 4]> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            let (x, y) = (5.0 * rng.uniform(), 5.0 * rng.uniform());
            rectangle(x, y, std::f64::consts::TAU * rng.uniform())
        })
        .collect()
}

/// `count` pixels uniformly over the image.
fn random_pixels(count: usize, seed: u64) -> Vec<Point2<f64>> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            Point2::new(
                f64::from(WIDTH) * rng.uniform(),
                f64::from(HEIGHT) * rng.uniform(),
            )
        })
        .collect()
}

fn bench_projection(c: &mut Criterion) {
    let camera = camera();
    let pixels = random_pixels(1000, 7);
    let mut group = c.benchmark_group("ground_points");
    for (name, mode) in [
        ("exact_1000", ProjectionMode::Exact),
        ("paper_1000", ProjectionMode::Paper),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| camera.ground_points(black_box(&pixels), mode));
        });
    }
    group.finish();
    c.bench_function("footprint_1266x711", |b| {
        b.iter(|| footprint(black_box(&camera), WIDTH, HEIGHT, ProjectionMode::Exact));
    });
}

fn bench_overlap(c: &mut Criterion) {
    let a = rectangle(2.5, 2.5, 0.3);
    let b = rectangle(2.9, 2.7, 1.1);
    c.bench_function("overlap_area_footprints", |bench| {
        bench.iter(|| overlap_area(black_box(&a), black_box(&b)));
    });
    let map = scattered(10_000, 11);
    let hits = overlap_areas(&a, &map).map_or(0, |v| v.iter().filter(|x| **x > 0.0).count());
    assert!(
        hits > 50,
        "benchmark map should overlap the footprint ({hits} hits)"
    );
    c.bench_function("overlap_areas_1_vs_10000", |bench| {
        bench.iter(|| overlap_areas(black_box(&a), black_box(&map)));
    });
}

/// 1000 keypoints of a wide lens (k1 = -0.3, k2 = 0.1) undistorted, and the exact overlap of two
/// 64-vertex outlines (the shape of a distorted image's footprint, here a wavy ring).
fn bench_lens(c: &mut Criterion) {
    let k = Matrix3::new(918.6, 0.0, 633.8, 0.0, 919.9, 353.1, 0.0, 0.0, 1.0);
    let distortion = Distortion::new(LensModel::Pinhole, &[-0.3, 0.1, 0.0005, -0.0003])
        .expect("valid coefficients");
    let lens = Lens::new(Intrinsics::new(&k).expect("valid K"), distortion).expect("no skew");
    let pixels = random_pixels(1000, 5);
    c.bench_function("undistort_pixels_1000", |b| {
        b.iter(|| lens.undistort_pixels(black_box(&pixels)));
    });
    let outline = |dx: f64| -> Vec<Point2<f64>> {
        (0..64)
            .map(|i| {
                let t = f64::from(i) / 64.0 * std::f64::consts::TAU;
                let r = 0.5 - 0.05 * (4.0 * t).cos();
                Point2::new(dx + r * t.cos(), r * t.sin())
            })
            .collect()
    };
    let (a, b) = (outline(0.0), outline(0.3));
    c.bench_function("simple_overlap_area_64x64", |bench| {
        bench.iter(|| simple_overlap_area(black_box(&a), black_box(&b)));
    });
}

/// The wide lens's rectification of a 1266 x 711 gray image: one image over and over (in the
/// cache) and 16 images in turn (as a camera delivers them, from memory).
fn bench_remap(c: &mut Criterion) {
    let k = Matrix3::new(918.6, 0.0, 633.8, 0.0, 919.9, 353.1, 0.0, 0.0, 1.0);
    let distortion = Distortion::new(LensModel::Pinhole, &[-0.3, 0.1, 0.0005, -0.0003])
        .expect("valid coefficients");
    let lens = Lens::new(Intrinsics::new(&k).expect("valid K"), distortion).expect("no skew");
    let (w, h) = (WIDTH as usize, HEIGHT as usize);
    let ideal: Vec<Point2<f64>> = (0..w * h)
        .map(|i| Point2::new((i % w) as f64, (i / w) as f64))
        .collect();
    let observed = lens
        .distort_pixels(&ideal)
        .expect("the lens maps every ideal pixel");
    let map_u: Vec<f32> = observed.iter().map(|p| p.x as f32).collect();
    let map_v: Vec<f32> = observed.iter().map(|p| p.y as f32).collect();
    let table = RemapTable::new(&map_u, &map_v, w, h, w, h).expect("valid map");
    let mut rng = SplitMix64::new(3);
    let images: Vec<Vec<u8>> = (0..16)
        .map(|_| (0..w * h).map(|_| (256.0 * rng.uniform()) as u8).collect())
        .collect();
    let mut output = vec![0; w * h];
    let mut group = c.benchmark_group("remap_1266x711");
    group.bench_function("cached_image", |b| {
        b.iter(|| table.remap(black_box(&images[0]), &mut output));
    });
    let mut next = 0;
    group.bench_function("images_in_turn", |b| {
        b.iter(|| {
            next = (next + 1) % images.len();
            table.remap(black_box(&images[next]), &mut output)
        });
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_projection,
    bench_overlap,
    bench_lens,
    bench_remap
);
criterion_main!(benches);
