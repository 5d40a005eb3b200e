//! Tracks FAST corners between consecutive real KITTI 07 frames with our pyramidal
//! Lucas-Kanade and writes the start points and results, so that
//! `benches/peers/opencv_lk.py` can track the same start points with
//! `cv2.calcOpticalFlowPyrLK` and compare.
//!
//!     cargo run --release --example lk_kitti [-- DATASET_DIR [PAIRS]]
//!
//! Defaults: `../shared/data/kitti07`, 20 pairs. Output: `target/lk-kitti/pair_NNN.txt`, one
//! line per start point: `x0 y0 x1 y1 status` (status 1 when tracked). Start points are the
//! 500 strongest level-0 FAST corners (threshold 20) of the first frame of each pair, at least
//! 12 pixels from the border.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use slam::platform::dataset::Dataset;
use slam::slam_core::config::{FastConfig, LkConfig, PyramidConfig};
use slam::slam_core::features::fast::{self, fast_scratch_bytes};
use slam::slam_core::flow::{track_points, TrackStatus, TrackedPoint};
use slam::slam_core::geometry::Point2;
use slam::slam_core::image::{pyramid_storage_bytes, ImageView, Pyramid};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args.first().map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/data/kitti07"
        ))
    });
    let pairs: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let ds = match Dataset::open(&dir) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("{}: {e}", dir.display());
            std::process::exit(1);
        }
    };
    let out_dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/target/lk-kitti"));
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!("{}: cannot create: {e}", out_dir.display());
        std::process::exit(1);
    }
    let pcfg = PyramidConfig::default();
    let lk = LkConfig::default();
    let mut total = (0usize, 0usize);
    let mut lk_seconds = 0.0;
    for i in 0..pairs.min(ds.len().saturating_sub(1)) {
        let (a, b) = match (ds.load_frame(i, false), ds.load_frame(i + 1, false)) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
        let (w, h) = (a.gray.width as usize, a.gray.height as usize);
        let va = ImageView::packed(&a.gray.data, w, h).expect("decoded frame size");
        let vb = ImageView::packed(&b.gray.data, w, h).expect("decoded frame size");
        let mut scratch = vec![0u8; fast_scratch_bytes(w)];
        let mut corners = Vec::new();
        fast::detect(&va, &FastConfig::default(), &mut scratch, |c| {
            corners.push(c)
        })
        .expect("fast");
        corners.retain(|c| {
            let (x, y) = (usize::from(c.x), usize::from(c.y));
            x >= 12 && y >= 12 && x + 12 < w && y + 12 < h
        });
        corners.sort_by_key(|c| std::cmp::Reverse(c.score));
        corners.truncate(500);
        let pts: Vec<Point2> = corners
            .iter()
            .map(|c| Point2::from_f32(f32::from(c.x), f32::from(c.y)))
            .collect();
        let bytes = pyramid_storage_bytes(w, h, pcfg.levels, pcfg.scale);
        let (mut sa, mut sb) = (vec![0u8; bytes], vec![0u8; bytes]);
        let pa = Pyramid::build(&va, &pcfg, &mut sa).expect("pyramid");
        let pb = Pyramid::build(&vb, &pcfg, &mut sb).expect("pyramid");
        let mut out = vec![
            TrackedPoint {
                position: Point2::default(),
                status: TrackStatus::OutOfImage
            };
            pts.len()
        ];
        let t0 = Instant::now();
        let n = track_points(&pa, &pb, &lk, &pts, None, &mut out).expect("lk");
        lk_seconds += t0.elapsed().as_secs_f64();
        total.0 += n;
        total.1 += pts.len();
        let path = out_dir.join(format!("pair_{i:03}.txt"));
        let mut f = std::fs::File::create(&path).expect("output file");
        for (p, t) in pts.iter().zip(&out) {
            writeln!(
                f,
                "{} {} {:.4} {:.4} {}",
                p.x.to_num::<f32>(),
                p.y.to_num::<f32>(),
                t.position.x.to_num::<f32>(),
                t.position.y.to_num::<f32>(),
                u8::from(t.status == TrackStatus::Tracked)
            )
            .expect("write");
        }
    }
    println!(
        "tracked {} of {} points over {} pairs; our LK {:.2} ms per pair ({} levels, scale {}, window {}x{})",
        total.0,
        total.1,
        pairs,
        1e3 * lk_seconds / pairs.max(1) as f64,
        pcfg.levels,
        pcfg.scale,
        2 * lk.window_radius + 1,
        2 * lk.window_radius + 1
    );
    println!("results in {}", out_dir.display());
}
