//! Dynamic-point rejection against exact ground truth: a general 3-D scene (depths 1-5 m) seen
//! from a keyframe and from a second pose, with a share of its points on an object that moved
//! rigidly in between. The triangle voting must find the moving points and keep the static
//! ones, in 3-D (with depth) and in 2-D (without); the grid-guided RANSAC on the fundamental
//! matrix must find the static scene's inliers, drawing fewer samples than uniform sampling
//! when the scores rank the movers last.

use fixed::types::U0F8;
use slam_core::geometry::fundamental::ransac_fundamental_sampled;
use slam_core::geometry::random::XorShift32;
use slam_core::geometry::ransac::sample_distinct;
use slam_core::geometry::{Point2, RansacConfig};
use slam_core::image::DepthView;
use slam_core::tracking::dynamic::voting::{vote, VotingConfig, VotingInput, VotingScratch};
use slam_core::tracking::dynamic::{GridCandidates, GridSamplingConfig};
use slam_core::PinholeCamera;

const W: usize = 640;
const H: usize = 480;

fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
}

fn camera() -> PinholeCamera {
    PinholeCamera::new(500.0, 500.0, 320.0, 240.0)
}

/// Current camera: rotated by `yaw` about y, then moved by `t`: p' = R p + t.
fn to_current(p: [f32; 3], yaw: f32, t: [f32; 3]) -> [f32; 3] {
    let (s, c) = yaw.sin_cos();
    [
        c * p[0] + s * p[2] + t[0],
        p[1] + t[1],
        -s * p[0] + c * p[2] + t[2],
    ]
}

struct Scene {
    world: Vec<[f32; 3]>,
    keyframe_px: Vec<Point2>,
    current_px: Vec<Point2>,
    /// Depth now, millimetres, 0 where there is none.
    depth_mm: Vec<u16>,
    moving: Vec<bool>,
}

/// `n` points, every `every`-th one (from 0) on an object 1 to 3 m away moved by `shift`
/// metres between the views (none when `every` is 0), the others 1 to 5 m away; the camera
/// turns by `yaw` and moves by `t`.
fn scene(seed: u32, n: usize, every: usize, shift: [f32; 3], yaw: f32, t: [f32; 3]) -> Scene {
    let cam = camera();
    let mut rng = XorShift32::new(seed);
    let mut s = Scene {
        world: Vec::new(),
        keyframe_px: Vec::new(),
        current_px: Vec::new(),
        depth_mm: vec![0; W * H],
        moving: Vec::new(),
    };
    while s.world.len() < n {
        let moving = every > 0 && s.world.len().is_multiple_of(every);
        let z = uniform(&mut rng, 1.0, if moving { 3.0 } else { 5.0 });
        let p = [
            uniform(&mut rng, -0.55, 0.55) * z,
            uniform(&mut rng, -0.4, 0.4) * z,
            z,
        ];
        let moved = if moving {
            [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]
        } else {
            p
        };
        let q = to_current(moved, yaw, t);
        let (Some(a), Some(b)) = (cam.project(p), cam.project(q)) else {
            continue;
        };
        let inside = |u: [f32; 2]| u[0] >= 2.0 && u[1] >= 2.0 && u[0] < 637.0 && u[1] < 477.0;
        if !inside(a) || !inside(b) {
            continue;
        }
        // Tracked with 0.3 px of noise; depth now at the nearest pixel, with Kinect-like noise
        // (1 mm + 0.2% of the depth).
        let b = [
            b[0] + uniform(&mut rng, -0.3, 0.3),
            b[1] + uniform(&mut rng, -0.3, 0.3),
        ];
        // A 3x3 patch of one depth: the voting takes depth only where the neighbours agree.
        let (x, y) = ((b[0] + 0.5) as usize, (b[1] + 0.5) as usize);
        let noise = uniform(&mut rng, -1.0, 1.0) * (0.001 + 0.002 * q[2]);
        let mm = ((q[2] + noise) * 1000.0).round() as u16;
        for yy in y - 1..=y + 1 {
            for xx in x - 1..=x + 1 {
                s.depth_mm[yy * W + xx] = mm;
            }
        }
        s.world.push(p);
        s.keyframe_px.push(Point2::from_f32(a[0], a[1]));
        s.current_px.push(Point2::from_f32(b[0], b[1]));
        s.moving.push(moving);
    }
    s
}

/// Runs the voting on `s` (with its depth when `with_depth`); returns (moving points removed,
/// moving points, static points removed, static points).
fn run_voting(s: &Scene, with_depth: bool) -> (usize, usize, usize, usize) {
    let cam = camera();
    let depth = DepthView::new(&s.depth_mm, W, H, W, 1000, None).unwrap();
    let input = VotingInput {
        keyframe_px: &s.keyframe_px,
        world: &s.world,
        current_px: &s.current_px,
        depth: with_depth.then_some(&depth),
        camera: &cam,
        keyframe_centre: [0.0; 3],
        depth_range_m: (0.1, 8.0),
    };
    let mut scratch = VotingScratch::<512>::new();
    let mut scores = vec![U0F8::ZERO; s.world.len()];
    let mut status = vec![true; s.world.len()];
    let summary = vote(
        &input,
        &VotingConfig::default(),
        &mut scratch,
        &mut scores,
        &mut status,
    );
    if with_depth {
        assert!(summary.tested_3d > summary.tested_2d, "{summary:?}");
    } else {
        assert_eq!(summary.tested_3d, 0);
    }
    let mut c = (0, 0, 0, 0);
    for (&m, &kept) in s.moving.iter().zip(&status) {
        if m {
            c.0 += usize::from(!kept);
            c.1 += 1;
        } else {
            c.2 += usize::from(!kept);
            c.3 += 1;
        }
    }
    assert_eq!(summary.removed, c.0 + c.2);
    c
}

#[test]
fn voting_in_3d_finds_an_object_that_moved_20_cm() {
    let (mut removed, mut moving) = (0, 0);
    for seed in 1..=5 {
        // A quarter of the points on an object moved 20 cm sideways; the camera turned 3
        // degrees and moved 10 cm. Triangles whose far points' depth noise hides 20 cm are not
        // tested, so a seed's recall varies with how many movers have near partners.
        let s = scene(seed, 300, 4, [0.2, 0.0, 0.05], 0.05, [0.1, 0.0, 0.03]);
        let (mr, m, sr, st) = run_voting(&s, true);
        println!("seed {seed}: {mr} of {m} moving, {sr} of {st} static points removed");
        assert!(
            mr * 2 >= m,
            "seed {seed}: {mr} of {m} moving points removed"
        );
        assert!(
            sr * 50 <= st,
            "seed {seed}: {sr} of {st} static points removed"
        );
        removed += mr;
        moving += m;
    }
    assert!(
        removed * 10 >= moving * 8,
        "{removed} of {moving} moving points removed"
    );
}

#[test]
fn voting_in_2d_finds_an_object_that_moved_in_the_image() {
    for seed in 1..=5 {
        // Without depth: the object moved 15 cm sideways (15 to 75 px), the camera turned 1.7
        // degrees and moved 1 cm.
        let s = scene(seed, 300, 5, [0.15, 0.05, 0.0], 0.03, [0.01, 0.0, 0.0]);
        let (mr, m, sr, st) = run_voting(&s, false);
        // The ratio test is the weaker one: at least 70% of the movers.
        assert!(
            mr * 10 >= m * 7,
            "seed {seed}: {mr} of {m} moving points removed"
        );
        assert!(
            sr * 20 <= st,
            "seed {seed}: {sr} of {st} static points removed"
        );
    }
}

#[test]
fn voting_keeps_a_static_scene() {
    for seed in 1..=5 {
        // In 3-D under a large motion (3 degrees, 10 cm), in 2-D under the small motion the
        // ratio test is made for (1.7 degrees, 1 cm).
        let big = scene(seed, 300, 0, [0.0; 3], 0.05, [0.1, 0.0, 0.03]);
        let small = scene(seed, 300, 0, [0.0; 3], 0.03, [0.01, 0.0, 0.0]);
        for (s, with_depth) in [(&big, true), (&small, false)] {
            let (_, m, sr, st) = run_voting(s, with_depth);
            assert_eq!(m, 0);
            assert!(
                sr * 100 <= st,
                "seed {seed}, depth {with_depth}: {sr} of {st} removed"
            );
        }
    }
}

/// RANSAC on F over `s` with 8-point samples from `sample`; returns (static inliers, moving
/// inliers, samples drawn).
fn fundamental(
    s: &Scene,
    cfg: &RansacConfig,
    sample: impl FnMut(&mut XorShift32) -> Option<[usize; 8]>,
    ratio: impl Fn(usize, &[bool]) -> f32,
) -> (usize, usize, u32) {
    let mut inliers = vec![false; s.world.len()];
    let r = ransac_fundamental_sampled(
        &s.keyframe_px,
        &s.current_px,
        cfg,
        sample,
        ratio,
        &mut inliers,
    )
    .unwrap()
    .expect("a model");
    let mut c = (0, 0, r.iterations);
    for (&m, &i) in s.moving.iter().zip(&inliers) {
        if i {
            if m {
                c.1 += 1;
            } else {
                c.0 += 1;
            }
        }
    }
    assert_eq!(c.0 + c.1, r.inliers);
    c
}

#[test]
fn grid_guided_ransac_needs_fewer_samples_than_uniform_at_equal_success() {
    let cfg = RansacConfig {
        threshold_px: 1.0,
        max_iterations: 2000,
        confidence: 0.99,
        seed: 3,
    };
    let (mut grid_total, mut uniform_total) = (0u32, 0u32);
    for seed in 1..=8 {
        // 40% of the points moved 20 to 60 px across the epipolar lines (which run along x,
        // the direction of the camera's motion): uniform 8-point samples are all static with
        // probability 0.6^8 = 1.7%.
        let s = scene(seed, 300, 0, [0.0; 3], 0.06, [0.25, 0.02, 0.05]);
        let mut s = s;
        let mut rng = XorShift32::new(seed + 100);
        for i in 0..s.world.len() {
            if i % 5 < 2 {
                s.moving[i] = true;
                let dy = uniform(&mut rng, 20.0, 60.0);
                let p = s.current_px[i].to_f32();
                s.current_px[i] = Point2::from_f32(p[0], (p[1] + dy).min(479.0));
            }
        }
        let static_points = s.moving.iter().filter(|&&m| !m).count();
        // Scores as the voting would give them: the movers high, with some overlap.
        let scores: Vec<U0F8> = s
            .moving
            .iter()
            .map(|&m| {
                let base = if m { 150.0 } else { 20.0 };
                U0F8::from_bits((base + uniform(&mut rng, -20.0, 80.0)) as u8)
            })
            .collect();
        let mut grid = GridCandidates::<512>::new();
        grid.build(
            &s.current_px,
            &s.current_px,
            &scores,
            (W, H),
            &GridSamplingConfig::default(),
        );
        let n = s.world.len();
        let (gs, gm, gi) = fundamental(
            &s,
            &cfg,
            |rng| grid.sample(rng),
            |_, mask| grid.inlier_ratio(mask),
        );
        let (us, um, ui) = fundamental(
            &s,
            &cfg,
            |rng| sample_distinct::<8>(rng, n),
            |count, _| count as f32 / n as f32,
        );
        // Both succeed: nearly every static point an inlier, few movers (a mover can lie on
        // its epipolar line by chance).
        for (name, st, mv) in [("grid", gs, gm), ("uniform", us, um)] {
            assert!(
                st * 100 >= static_points * 95,
                "{name} seed {seed}: {st} of {static_points}"
            );
            assert!(
                mv * 20 <= n - static_points,
                "{name} seed {seed}: {mv} movers in"
            );
        }
        grid_total += gi;
        uniform_total += ui;
    }
    assert!(
        grid_total * 4 <= uniform_total,
        "grid {grid_total} samples against uniform {uniform_total}"
    );
}
