//! RANSAC fundamental matrix against ground truth: a general 3-D scene (depths 1-6 m) seen
//! from two poses, with pixel noise and a known set of gross outliers.

use slam_core::geometry::fundamental::{fit_eight_point, ransac_fundamental};
use slam_core::geometry::random::XorShift32;
use slam_core::geometry::{Point2, RansacConfig};

/// A pixel of the fits' fixed-point type.
fn pt(p: (f32, f32)) -> Point2 {
    Point2::from_f32(p.0, p.1)
}

fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
}

fn project(p: [f32; 3]) -> (f32, f32) {
    (500.0 * p[0] / p[2] + 320.0, 500.0 * p[1] / p[2] + 240.0)
}

/// Second camera: rotated by `yaw` about y and moved by `t`: p2 = R p1 + t.
fn second(p: [f32; 3], yaw: f32, t: [f32; 3]) -> [f32; 3] {
    let (s, c) = yaw.sin_cos();
    [
        c * p[0] + s * p[2] + t[0],
        p[1] + t[1],
        -s * p[0] + c * p[2] + t[2],
    ]
}

#[test]
fn ransac_recovers_the_epipolar_geometry() {
    let mut rng = XorShift32::new(11);
    for trial in 0..8u32 {
        let (yaw, t) = (0.05 + 0.02 * trial as f32, [0.3, 0.02 * trial as f32, 0.1]);
        let (mut src, mut dst, mut truth) = (Vec::new(), Vec::new(), Vec::new());
        while src.len() < 300 {
            let z = uniform(&mut rng, 1.0, 6.0);
            let p = [
                uniform(&mut rng, -0.6, 0.6) * z,
                uniform(&mut rng, -0.45, 0.45) * z,
                z,
            ];
            let q = second(p, yaw, t);
            if q[2] < 0.5 {
                continue;
            }
            let a = project(p);
            let outlier = src.len() % 10 < 3;
            let b = if outlier {
                (uniform(&mut rng, 0.0, 640.0), uniform(&mut rng, 0.0, 480.0))
            } else {
                let b = project(q);
                (
                    b.0 + uniform(&mut rng, -0.3, 0.3),
                    b.1 + uniform(&mut rng, -0.3, 0.3),
                )
            };
            src.push(pt(a));
            dst.push(pt(b));
            truth.push(!outlier);
        }
        let mut mask = vec![false; src.len()];
        let cfg = RansacConfig {
            threshold_px: 1.0,
            max_iterations: 500,
            seed: trial + 1,
            ..RansacConfig::default()
        };
        let (f, count) = ransac_fundamental(&src, &dst, &cfg, &mut mask)
            .unwrap()
            .unwrap();
        // Every true correspondence fits; an outlier can fit only if it happens to lie near
        // its epipolar line (a fundamental matrix constrains one direction only).
        let missed = mask.iter().zip(&truth).filter(|(m, t)| **t && !**m).count();
        assert!(missed <= 3, "trial {trial}: {missed} inliers missed");
        let accepted_outliers = mask.iter().zip(&truth).filter(|(m, t)| !**t && **m).count();
        assert!(
            accepted_outliers <= 12,
            "trial {trial}: {accepted_outliers} outliers accepted"
        );
        assert!(count >= 207, "trial {trial}: {count} inliers");
        // Noise-free correspondences of fresh points satisfy the model within 0.5 px.
        for _ in 0..20 {
            let z = uniform(&mut rng, 1.0, 6.0);
            let p = [
                uniform(&mut rng, -0.5, 0.5) * z,
                uniform(&mut rng, -0.4, 0.4) * z,
                z,
            ];
            let d = f.sampson(project(p), project(second(p, yaw, t))).unwrap();
            assert!(d < 0.5, "trial {trial}: fresh point off by {d} px");
        }
    }
}

#[test]
fn degenerate_and_short_inputs() {
    let pts: Vec<Point2> = (0..6).map(|i| pt((i as f32, 2.0 * i as f32))).collect();
    assert!(fit_eight_point(&pts, &pts, |_| true).is_none());
    let mut mask = vec![false; 6];
    assert!(
        ransac_fundamental(&pts, &pts, &RansacConfig::default(), &mut mask)
            .unwrap()
            .is_none()
    );
    let mut short = vec![false; 2];
    assert!(ransac_fundamental(&pts, &pts, &RansacConfig::default(), &mut short).is_err());
}
