//! Criterion benchmark of the occupancy octree at 5 cm on the synthetic `room-static`
//! sequence at 640x480 (rendered once, in memory, seed 1; ground-truth poses):
//!
//! - `insert/depth_640x480`: one depth image (every pixel, the core's `insert_depth`) into
//!   an empty tree (throughput in points);
//! - `query/point`: point states at 10,000 random places in the room, in a tree of 10 frames;
//! - `query/ray_cast`: 1,000 ray casts from the camera positions in random directions,
//!   stopping at the first occupied cell (unknown cells ignored), 8 m at most.
//!
//! The OctoMap peer (`benches/peers/octomap_insert.cpp`) inserts the same points; `.ci/run`
//! and `examples/octree_scans.rs` print both side by side.
//!
//! Run: `cargo bench --bench octree`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use slam::platform::pose::pose_from_isometry;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::config::OctreeConfig;
use slam::slam_core::geometry::camera::PinholeCamera;
use slam::slam_core::image::DepthView;
use slam::slam_core::map::{update_set_storage_bytes, Occupancy, Octree, RayCast, UpdateSet};

const W: usize = 640;
const H: usize = 480;

fn bench(c: &mut Criterion) {
    let scene = Scene::preset("room-static").expect("preset");
    let synth = Synthesizer::new(scene, Some(W as u32), Some(H as u32), 1, None).expect("scene");
    let cam = &synth.camera;
    let camera = PinholeCamera::new(cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let factor = cam.depth_factor.round() as u16;
    let mut scratch = Scratch::default();
    let frames: Vec<_> = (0..10)
        .map(|k| {
            let i = k * 30;
            (
                synth.frame(i, &mut scratch).depth,
                pose_from_isometry(&synth.pose(i)),
            )
        })
        .collect();
    let cfg = OctreeConfig::default();
    let mut pool = vec![0u8; 64 << 20];
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 19)];
    let mut set = UpdateSet::new(&mut set_buf).expect("set");
    let mut tree = Octree::new(&mut pool, &cfg).expect("tree");
    let (depth, pose) = &frames[0];
    let view = DepthView::new(depth, W, H, W, factor, None).expect("depth");
    let points = (0..H)
        .flat_map(|y| (0..W).map(move |x| (x, y)))
        .filter(|&(x, y)| view.raw(x, y).is_some())
        .count();

    let mut g = c.benchmark_group("octree/insert");
    g.throughput(Throughput::Elements(points as u64));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(6));
    g.bench_function("depth_640x480", |b| {
        b.iter(|| {
            tree.clear();
            let r = tree
                .insert_depth(&view, &camera, pose, 1, &mut set)
                .expect("insert");
            black_box(r.occupied_updates)
        })
    });
    let mut ends_buf = vec![0u8; update_set_storage_bytes(1 << 19)];
    let mut ends = UpdateSet::new(&mut ends_buf).expect("set");
    g.bench_function("depth_640x480_discretized", |b| {
        b.iter(|| {
            tree.clear();
            let r = tree
                .insert_depth_discretized(&view, &camera, pose, 1, &mut ends, &mut set)
                .expect("insert");
            black_box(r.occupied_updates)
        })
    });
    g.finish();

    tree.clear();
    for (depth, pose) in &frames {
        let v = DepthView::new(depth, W, H, W, factor, None).expect("depth");
        tree.insert_depth(&v, &camera, pose, 1, &mut set)
            .expect("insert");
    }
    let room = synth.world.room;
    let mut seed = 1u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let queries: Vec<[f32; 3]> = (0..10_000)
        .map(|_| [rnd() * room[0], rnd() * room[1], rnd() * room[2]])
        .collect();
    let rays: Vec<([f32; 3], [f32; 3])> = (0..1000)
        .map(|i| {
            let t = frames[i % frames.len()].1.translation;
            ([t.x, t.y, t.z], [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5])
        })
        .collect();
    let mut g = c.benchmark_group("octree/query");
    g.sample_size(20);
    g.measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function("point", |b| {
        b.iter(|| {
            queries
                .iter()
                .filter(|p| tree.state(**p) == Occupancy::Occupied)
                .count()
        })
    });
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("ray_cast", |b| {
        b.iter(|| {
            rays.iter()
                .filter(|(o, d)| {
                    matches!(
                        black_box(tree.cast_ray(*o, *d, 8.0, true)),
                        RayCast::Occupied { .. }
                    )
                })
                .count()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
