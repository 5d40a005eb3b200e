//! Criterion benchmark of the dynamic-point rejection's stages on synthetic correspondences
//! with exact ground truth: 400 points of a 3-D scene (1-5 m) seen from a keyframe and from a
//! pose 3 degrees and 10 cm away, 30% of them on objects that moved (20 cm in 3-D, 20 to 60 px
//! across the epipolar lines in the image), as in `slam-core/tests/dynamic_rejection.rs`.
//!
//! - `voting`: the triangle voting, with depth (3-D test) and without (2-D test);
//! - `fundamental`: RANSAC on F at a 1 px Sampson threshold and confidence 0.99, with 8-point
//!   samples drawn uniformly or one per cell of the 2 x 4 grid from the candidates the voting's
//!   scores rank best. Before timing, both run on 50 scenes and print their success rate (every
//!   static point an inlier but 5%, at most 5% of the movers) and their mean number of samples,
//!   so that the times compare at equal success.
//!
//! Run: `cargo bench --bench dynamic`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use fixed::types::U0F8;
use slam::slam_core::geometry::fundamental::ransac_fundamental_sampled;
use slam::slam_core::geometry::random::XorShift32;
use slam::slam_core::geometry::ransac::sample_distinct;
use slam::slam_core::geometry::{Point2, RansacConfig};
use slam::slam_core::image::DepthView;
use slam::slam_core::tracking::dynamic::voting::{vote, VotingConfig, VotingInput, VotingScratch};
use slam::slam_core::tracking::dynamic::{GridCandidates, GridSamplingConfig};
use slam::slam_core::PinholeCamera;

const W: usize = 640;
const H: usize = 480;
const N: usize = 400;

struct Scene {
    world: Vec<[f32; 3]>,
    keyframe_px: Vec<Point2>,
    current_px: Vec<Point2>,
    depth_mm: Vec<u16>,
    moving: Vec<bool>,
}

fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
}

fn scene(seed: u32) -> Scene {
    let cam = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
    let mut rng = XorShift32::new(seed);
    let (yaw, t) = (0.05f32, [0.1f32, 0.0, 0.03]);
    let (sn, cs) = yaw.sin_cos();
    let mut s = Scene {
        world: Vec::new(),
        keyframe_px: Vec::new(),
        current_px: Vec::new(),
        depth_mm: vec![0; W * H],
        moving: Vec::new(),
    };
    while s.world.len() < N {
        let moving = s.world.len() % 10 < 3;
        let z = uniform(&mut rng, 1.0, if moving { 3.0 } else { 5.0 });
        let p = [
            uniform(&mut rng, -0.55, 0.55) * z,
            uniform(&mut rng, -0.4, 0.4) * z,
            z,
        ];
        let m = if moving { [p[0] + 0.2, p[1], p[2]] } else { p };
        let q = [
            cs * m[0] + sn * m[2] + t[0],
            m[1] + t[1],
            -sn * m[0] + cs * m[2] + t[2],
        ];
        let (Some(a), Some(mut b)) = (cam.project(p), cam.project(q)) else {
            continue;
        };
        if moving {
            // Across the epipolar lines as well, for the RANSAC.
            b[1] += uniform(&mut rng, 20.0, 60.0);
        }
        let inside = |u: [f32; 2]| u[0] >= 2.0 && u[1] >= 2.0 && u[0] < 637.0 && u[1] < 477.0;
        if !inside(a) || !inside(b) {
            continue;
        }
        // A 3x3 patch: the voting takes depth only where the neighbours agree.
        let (x, y) = ((b[0] + 0.5) as usize, (b[1] + 0.5) as usize);
        for yy in y - 1..=y + 1 {
            for xx in x - 1..=x + 1 {
                s.depth_mm[yy * W + xx] = (q[2] * 1000.0).round() as u16;
            }
        }
        s.world.push(p);
        s.keyframe_px.push(Point2::from_f32(a[0], a[1]));
        s.current_px.push(Point2::from_f32(b[0], b[1]));
        s.moving.push(moving);
    }
    s
}

fn voting_scores(s: &Scene, with_depth: bool, scratch: &mut VotingScratch<N>) -> Vec<U0F8> {
    let cam = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
    let depth = DepthView::new(&s.depth_mm, W, H, W, 1000, None).expect("depth");
    let input = VotingInput {
        keyframe_px: &s.keyframe_px,
        world: &s.world,
        current_px: &s.current_px,
        depth: with_depth.then_some(&depth),
        camera: &cam,
        keyframe_centre: [0.0; 3],
        depth_range_m: (0.1, 8.0),
    };
    let mut scores = vec![U0F8::ZERO; N];
    let mut status = vec![true; N];
    vote(
        &input,
        &VotingConfig::default(),
        scratch,
        &mut scores,
        &mut status,
    );
    scores
}

fn cfg() -> RansacConfig {
    RansacConfig {
        threshold_px: 1.0,
        max_iterations: 2000,
        confidence: 0.99,
        seed: 3,
    }
}

/// Runs RANSAC on F over `s`, grid-guided by `scores` or uniform; returns (success, samples).
fn fundamental(s: &Scene, grid: Option<&GridCandidates<N>>) -> (bool, u32) {
    let mut inliers = vec![false; N];
    let run = match grid {
        Some(g) => ransac_fundamental_sampled(
            &s.keyframe_px,
            &s.current_px,
            &cfg(),
            |rng| g.sample(rng),
            |_, mask| g.inlier_ratio(mask),
            &mut inliers,
        ),
        None => ransac_fundamental_sampled(
            &s.keyframe_px,
            &s.current_px,
            &cfg(),
            |rng| sample_distinct::<8>(rng, N),
            |count, _| count as f32 / N as f32,
            &mut inliers,
        ),
    };
    let Ok(Some(r)) = run else {
        return (false, cfg().max_iterations);
    };
    let (mut st, mut mv) = (0, 0);
    for (&m, &i) in s.moving.iter().zip(&inliers) {
        if i {
            if m {
                mv += 1;
            } else {
                st += 1;
            }
        }
    }
    let statics = s.moving.iter().filter(|&&m| !m).count();
    (
        st * 100 >= statics * 95 && mv * 20 <= N - statics,
        r.iterations,
    )
}

fn candidates(s: &Scene, scores: &[U0F8]) -> GridCandidates<N> {
    let mut g = GridCandidates::<N>::new();
    g.build(
        &s.current_px,
        &s.current_px,
        scores,
        (W, H),
        &GridSamplingConfig::default(),
    );
    g
}

fn bench(c: &mut Criterion) {
    let mut scratch = Box::new(VotingScratch::<N>::new());
    // Success and samples over 50 scenes, printed beside the times.
    let (mut gs, mut gi, mut us, mut ui) = (0, 0u64, 0, 0u64);
    for seed in 1..=50 {
        let s = scene(seed);
        let g = candidates(&s, &voting_scores(&s, true, &mut scratch));
        let (ok, it) = fundamental(&s, Some(&g));
        gs += usize::from(ok);
        gi += u64::from(it);
        let (ok, it) = fundamental(&s, None);
        us += usize::from(ok);
        ui += u64::from(it);
    }
    eprintln!(
        "fundamental over 50 scenes: grid-guided {gs}/50 succeeded, {:.1} samples; uniform {us}/50, {:.1} samples",
        gi as f64 / 50.0,
        ui as f64 / 50.0
    );
    let s = scene(7);
    let scores = voting_scores(&s, true, &mut scratch);
    let mut group = c.benchmark_group("dynamic");
    group.measurement_time(Duration::from_secs(3));
    group.bench_function("voting 3-D, 400 points", |b| {
        b.iter(|| black_box(voting_scores(&s, true, &mut scratch)))
    });
    group.bench_function("voting 2-D, 400 points", |b| {
        b.iter(|| black_box(voting_scores(&s, false, &mut scratch)))
    });
    group.bench_function("fundamental grid-guided, 400 points", |b| {
        b.iter(|| black_box(fundamental(&s, Some(&candidates(&s, &scores)))))
    });
    group.bench_function("fundamental uniform, 400 points", |b| {
        b.iter(|| black_box(fundamental(&s, None)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
