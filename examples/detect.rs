//! Detects oriented FAST keypoints on the built-in 640x480 test image (or on a raw 8-bit
//! grayscale file given as `detect FILE WIDTH HEIGHT`) and prints a per-level summary and the
//! strongest keypoints.

use slam::slam_core::config::{ExtractorConfig, PyramidConfig};
use slam::slam_core::conformance::{keypoint_checksum, test_pattern};
use slam::slam_core::features::extractor::extractor_scratch_bytes;
use slam::slam_core::features::{Extractor, KeypointBuffer};
use slam::slam_core::image::{pyramid_storage_bytes, ImageView, ImageViewMut, Pyramid};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (image, w, h, source) = match args.as_slice() {
        [file, w, h] => {
            let (Ok(w), Ok(h)) = (w.parse::<usize>(), h.parse::<usize>()) else {
                eprintln!("usage: detect [FILE WIDTH HEIGHT]: WIDTH and HEIGHT must be integers");
                std::process::exit(2);
            };
            match std::fs::read(file) {
                Ok(bytes) => (bytes, w, h, file.clone()),
                Err(e) => {
                    eprintln!("{file}: cannot read: {e}");
                    std::process::exit(1);
                }
            }
        }
        [] => {
            let (w, h) = (640, 480);
            let mut img = vec![0u8; w * h];
            let mut view = ImageViewMut::packed(&mut img, w, h).expect("640x480 is valid");
            test_pattern::render(&mut view, 1);
            (img, w, h, "built-in test pattern (seed 1)".to_string())
        }
        _ => {
            eprintln!("usage: detect [FILE WIDTH HEIGHT]");
            std::process::exit(2);
        }
    };
    let view = match ImageView::packed(&image, w, h) {
        Ok(v) => v,
        Err(e) => {
            eprintln!(
                "{source}: {e} (expected {w}x{h} = {} bytes of 8-bit gray)",
                w * h
            );
            std::process::exit(1);
        }
    };
    let pcfg = PyramidConfig::default();
    let storage_bytes = pyramid_storage_bytes(w, h, pcfg.levels, pcfg.scale);
    let mut storage = vec![0u8; storage_bytes];
    let pyramid = match Pyramid::build(&view, &pcfg, &mut storage) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{source}: {e}");
            std::process::exit(1);
        }
    };
    let cfg = ExtractorConfig::default();
    let mut scratch = vec![0u8; extractor_scratch_bytes(w)];
    let mut extractor: Box<Extractor> = Box::default();
    let mut out: Box<KeypointBuffer<1024>> = Box::default();
    let stats = match extractor.extract(&pyramid, &cfg, &mut scratch, &mut out) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{source}: {e}");
            std::process::exit(1);
        }
    };
    println!("image: {source}, {w}x{h}");
    println!(
        "pyramid: {} levels at scale {} ({} bytes of storage)",
        pcfg.levels, pcfg.scale, storage_bytes
    );
    println!("level  size       detected  kept");
    for l in 0..pyramid.levels() {
        let (lw, lh) = pyramid.level_size(l).unwrap_or((0, 0));
        println!(
            "{l:>5}  {:<9}  {:>8}  {:>4}",
            format!("{lw}x{lh}"),
            stats.detected_per_level[l],
            stats.kept_per_level[l]
        );
    }
    println!(
        "detected {} corners, kept {} (cap {}), dropped {} by the cap and {} by a full buffer",
        stats.detected, stats.kept, cfg.max_features, stats.dropped_cap, stats.dropped_buffer_full
    );
    println!("checksum 0x{:08x}", keypoint_checksum(&out));
    println!("strongest keypoints (level-0 pixels):");
    println!("       x        y  level  score  angle_deg");
    let mut best: Vec<_> = out.iter().collect();
    best.sort_by_key(|k| std::cmp::Reverse(k.score));
    for k in best.iter().take(10) {
        println!(
            "{:>8.2} {:>8.2}  {:>5}  {:>5}  {:>9.1}",
            k.x.to_num::<f64>(),
            k.y.to_num::<f64>(),
            k.level,
            k.score,
            k.angle.to_num::<f64>().to_degrees()
        );
    }
}
