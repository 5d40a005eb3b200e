//! Criterion benchmarks of the image core: pyramid build, FAST-9 on level 0 (threshold 20,
//! 3x3 non-maximum suppression, border 3: the same work as OpenCV's `cv2.FAST`), orientation
//! of the level-0 corners, and the whole multi-level extraction, at 640x480 and 320x240, on
//! real frames when `../shared/data` is present and on the built-in test pattern always.
//!
//! `benches/peers/opencv_features.py` times OpenCV on the same PGM files and compares.
//!
//! Run: `cargo bench --bench features` (then `python3 benches/peers/opencv_features.py`).

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use slam::slam_core::config::{ExtractorConfig, FastConfig, PyramidConfig};
use slam::slam_core::features::extractor::extractor_scratch_bytes;
use slam::slam_core::features::fast::{self, fast_scratch_bytes, FastCorner};
use slam::slam_core::features::orientation::intensity_centroid_angle;
use slam::slam_core::features::{Extractor, KeypointBuffer};
use slam::slam_core::image::{pyramid_storage_bytes, ImageView, Pyramid};

fn benches(c: &mut Criterion) {
    let images = common::images();
    let pcfg = PyramidConfig::default();
    let fcfg = FastConfig::default();
    for img in &images {
        let view = ImageView::packed(&img.pixels, img.width, img.height).expect("valid image");
        let pixels = (img.width * img.height) as u64;

        // Our corners, for the peer script's exactness check against cv2.FAST.
        let mut scratch = vec![0u8; fast_scratch_bytes(img.width)];
        let mut corners: Vec<FastCorner> = Vec::new();
        fast::detect(&view, &fcfg, &mut scratch, |k| corners.push(k)).expect("fast");
        let list: String = corners
            .iter()
            .map(|k| format!("{} {} {}\n", k.x, k.y, k.score))
            .collect();
        let _ = std::fs::write(
            common::out_dir().join(format!("{}.fast.txt", img.name)),
            list,
        );

        let mut g = c.benchmark_group(format!("features/{}", img.name));
        g.throughput(Throughput::Elements(pixels));
        g.sample_size(30);
        g.warm_up_time(Duration::from_millis(500));
        g.measurement_time(Duration::from_secs(2));

        let mut storage =
            vec![0u8; pyramid_storage_bytes(img.width, img.height, pcfg.levels, pcfg.scale)];
        g.bench_function("pyramid", |b| {
            b.iter(|| {
                let p = Pyramid::build(black_box(&view), &pcfg, &mut storage).expect("pyramid");
                black_box(p.levels());
            })
        });

        g.bench_function("fast", |b| {
            b.iter(|| {
                let mut n = 0u32;
                fast::detect(black_box(&view), &fcfg, &mut scratch, |k| {
                    n = n.wrapping_add(u32::from(k.score));
                })
                .expect("fast");
                black_box(n)
            })
        });

        let radius = ExtractorConfig::default().orientation_radius_px;
        let inside: Vec<&FastCorner> = corners
            .iter()
            .filter(|k| {
                let (x, y) = (usize::from(k.x), usize::from(k.y));
                x > radius && y > radius && x + radius < img.width && y + radius < img.height
            })
            .collect();
        g.bench_function(format!("orientation_{}_corners", inside.len()), |b| {
            b.iter(|| {
                let mut acc = 0i32;
                for k in &inside {
                    if let Some(a) =
                        intensity_centroid_angle(&view, usize::from(k.x), usize::from(k.y), radius)
                    {
                        acc = acc.wrapping_add(a.to_bits().into());
                    }
                }
                black_box(acc)
            })
        });

        let pyramid = Pyramid::build(&view, &pcfg, &mut storage).expect("pyramid");
        let ecfg = ExtractorConfig::default();
        let mut extractor: Box<Extractor> = Box::default();
        let mut out: Box<KeypointBuffer<1024>> = Box::default();
        let mut escratch = vec![0u8; extractor_scratch_bytes(img.width)];
        g.bench_function("extract_all_levels", |b| {
            b.iter(|| {
                let s = extractor
                    .extract(black_box(&pyramid), &ecfg, &mut escratch, &mut out)
                    .expect("extract");
                black_box(s.kept)
            })
        });
        g.finish();
    }
}

criterion_group!(features, benches);
criterion_main!(features);
