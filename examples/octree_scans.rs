//! The octree insertion measurement beside OctoMap's: turns frames of a TUM folder with
//! ground truth into scans (world points and sensor origin), writes them for the C++ peer
//! (`benches/peers/octomap_insert.cpp`), inserts the same points into our octree and prints
//! the same figures as the peer.
//!
//! ```text
//! cargo run --release --example octree_scans -- DIR SCANS.bin [FRAMES] [PIXEL_STEP] [RES] [RANGE] [OURS.bt] [--discretize]
//! ```
//!
//! Defaults: 30 frames, every pixel, 0.05 m, 8 m. `--discretize` inserts with
//! `Octree::insert_points_discretized` (one ray per distinct end cell, as OctoMap's
//! `discretize = true`; give the peer `--discretize` too). Output, one line:
//! `points=.. seconds=.. points_per_s=.. size=.. leaves=.. inner=.. memory_bytes=.. bytes_per_node=..`
//! where `size` counts known nodes (OctoMap's `size()`) and `memory_bytes` is the pool in use.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use slam::platform::cloud::frame_points;
use slam::platform::dataset::{Dataset, Layout};
use slam::platform::export::octomap_bt::write_bt;
use slam::platform::mapping::{depth_mm, nearest_pose};
use slam::slam_core::config::OctreeConfig;
use slam::slam_core::map::{update_set_storage_bytes, Octree, UpdateSet};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let discretize = all.iter().any(|s| s == "--discretize");
    let a: Vec<String> = all.into_iter().filter(|s| s != "--discretize").collect();
    if a.len() < 2 {
        return Err(
            "usage: octree_scans DIR SCANS.bin [FRAMES] [PIXEL_STEP] [RES] [RANGE] [OURS.bt] [--discretize]"
                .into(),
        );
    }
    let dir = PathBuf::from(&a[0]);
    let out = PathBuf::from(&a[1]);
    let frames: usize = a.get(2).map_or(Ok(30), |s| s.parse())?;
    let step: usize = a.get(3).map_or(Ok(1), |s| s.parse())?;
    let res: f32 = a.get(4).map_or(Ok(0.05), |s| s.parse())?;
    let range: f32 = a.get(5).map_or(Ok(8.0), |s| s.parse())?;
    let dataset = Dataset::open_as(&dir, Layout::Tum)?;
    let mut scans: Vec<([f32; 3], Vec<[f32; 3]>)> = Vec::new();
    let mut mm = Vec::new();
    for i in 0..frames.min(dataset.len()) {
        let Some(pose) = nearest_pose(&dataset.ground_truth, dataset.frames[i].stamp, 0.02) else {
            continue;
        };
        let f = dataset.load_frame(i, true)?;
        let Some(mut depth) = f.depth else { continue };
        // Millimetres, as slam map inserts them.
        depth_mm(&depth, &mut mm);
        depth.data = mm.iter().map(|&v| f32::from(v) / 1000.0).collect();
        let mut pts = Vec::new();
        frame_points(&dataset.camera, &f.gray, &depth, &pose, step, &mut pts);
        let t = pose.translation.vector;
        scans.push((
            [t.x as f32, t.y as f32, t.z as f32],
            pts.into_iter().map(|p| p.xyz).collect(),
        ));
    }
    let mut file = std::io::BufWriter::new(std::fs::File::create(&out)?);
    file.write_all(b"SCN1")?;
    file.write_all(&u32::try_from(scans.len())?.to_le_bytes())?;
    for (o, pts) in &scans {
        for c in o {
            file.write_all(&c.to_le_bytes())?;
        }
        file.write_all(&u32::try_from(pts.len())?.to_le_bytes())?;
        for p in pts {
            for c in p {
                file.write_all(&c.to_le_bytes())?;
            }
        }
    }
    file.flush()?;

    let cfg = OctreeConfig {
        resolution_m: res,
        max_range_m: range,
        ..OctreeConfig::default()
    };
    let mut pool = vec![0u8; 512 << 20];
    let mut tree = Octree::new(&mut pool, &cfg).map_err(|e| e.to_string())?;
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 19)];
    let mut set = UpdateSet::new(&mut set_buf).map_err(|e| e.to_string())?;
    let mut ends_buf = vec![0u8; update_set_storage_bytes(1 << 19)];
    let mut ends = UpdateSet::new(&mut ends_buf).map_err(|e| e.to_string())?;
    let points: usize = scans.iter().map(|s| s.1.len()).sum();
    let t0 = Instant::now();
    for (o, pts) in &scans {
        if discretize {
            tree.insert_points_discretized(*o, pts.iter().copied(), &mut ends, &mut set)
        } else {
            tree.insert_points(*o, pts.iter().copied(), &mut set)
        }
        .map_err(|e| e.to_string())?;
    }
    let sec = t0.elapsed().as_secs_f64();
    let s = tree.stats();
    println!(
        "points={points} seconds={sec:.4} points_per_s={:.0} size={} leaves={} inner={} memory_bytes={} bytes_per_node={:.3}",
        points as f64 / sec,
        s.nodes,
        s.leaves,
        s.nodes - s.leaves,
        s.pool_bytes_used,
        s.pool_bytes_used as f64 / s.nodes.max(1) as f64
    );
    if let Some(bt) = a.get(6) {
        tree.to_max_likelihood();
        write_bt(&tree, std::path::Path::new(bt))?;
    }
    Ok(())
}
