//! RANSAC homography against ground truth: points on a plane seen from two camera poses
//! (exact homography), with pixel noise and a known set of gross outliers.

use slam_core::geometry::homography::{fit_dlt, fit_dlt_pairs};
use slam_core::geometry::random::XorShift32;
use slam_core::geometry::{ransac_homography, Homography, Point2, RansacConfig};

/// Pixels of the fits' fixed-point type.
fn pts(p: &[(f32, f32)]) -> Vec<Point2> {
    p.iter().map(|&(x, y)| Point2::from_f32(x, y)).collect()
}

fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
}

/// The homography induced by the plane z = 3 m between a camera at the origin and one
/// rotated by `yaw` and moved by `t`, with fx = fy = 500, cx = 320, cy = 240:
/// H = K (R + t n^T / d) K^-1.
fn plane_homography(yaw: f32, t: [f32; 3]) -> Homography {
    let (s, c) = yaw.sin_cos();
    let r = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]];
    let d = 3.0;
    let mut m = r;
    for (i, row) in m.iter_mut().enumerate() {
        row[2] += t[i] / d; // n = (0, 0, 1)
    }
    let k = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]];
    let kinv = [
        [1.0 / 500.0, 0.0, -320.0 / 500.0],
        [0.0, 1.0 / 500.0, -240.0 / 500.0],
        [0.0, 0.0, 1.0],
    ];
    let mul = |a: [[f32; 3]; 3], b: [[f32; 3]; 3]| {
        let mut o = [[0f32; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                o[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        o
    };
    let h = mul(mul(k, m), kinv);
    let mut out = h;
    for row in out.iter_mut() {
        for v in row.iter_mut() {
            *v /= h[2][2];
        }
    }
    Homography(out)
}

#[test]
fn exact_fit_from_four_points() {
    let h = plane_homography(0.1, [0.2, -0.05, 0.1]);
    let src = [(50.0, 60.0), (600.0, 40.0), (580.0, 450.0), (30.0, 420.0)];
    let dst: Vec<(f32, f32)> = src.iter().map(|&p| h.apply(p).unwrap()).collect();
    let fit = fit_dlt(&pts(&src), &pts(&dst), |_| true).unwrap();
    for &p in &[(320.0, 240.0), (100.0, 400.0), (500.0, 100.0)] {
        let (a, b) = (h.apply(p).unwrap(), fit.apply(p).unwrap());
        assert!(
            (a.0 - b.0).abs() < 1e-2 && (a.1 - b.1).abs() < 1e-2,
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn ransac_separates_outliers_and_recovers_the_model() {
    let mut rng = XorShift32::new(7);
    for trial in 0..10u32 {
        let h = plane_homography(0.02 * trial as f32, [0.1, 0.03 * trial as f32, -0.05]);
        let n = 300;
        let mut src = Vec::new();
        let mut dst = Vec::new();
        let mut truth = Vec::new();
        for i in 0..n {
            let p = (uniform(&mut rng, 0.0, 640.0), uniform(&mut rng, 0.0, 480.0));
            let outlier = i % 10 < 3; // 30 %
            let q = if outlier {
                (uniform(&mut rng, 0.0, 640.0), uniform(&mut rng, 0.0, 480.0))
            } else {
                let q = h.apply(p).unwrap();
                (
                    q.0 + uniform(&mut rng, -0.5, 0.5),
                    q.1 + uniform(&mut rng, -0.5, 0.5),
                )
            };
            src.push(p);
            dst.push(q);
            truth.push(!outlier);
        }
        let mut mask = vec![false; n];
        let cfg = RansacConfig {
            seed: trial + 1,
            ..RansacConfig::default()
        };
        let (fit, count) = ransac_homography(&pts(&src), &pts(&dst), &cfg, &mut mask)
            .unwrap()
            .unwrap();
        let true_inliers = truth.iter().filter(|&&t| t).count();
        let agree = mask.iter().zip(&truth).filter(|(m, t)| m == t).count();
        assert!(agree >= n - 3, "trial {trial}: mask agrees on {agree}/{n}");
        assert!(
            count >= true_inliers - 3,
            "trial {trial}: {count} of {true_inliers}"
        );
        for &p in &[(320.0, 240.0), (50.0, 50.0), (600.0, 430.0)] {
            let (a, b) = (h.apply(p).unwrap(), fit.apply(p).unwrap());
            let e = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
            assert!(e < 0.5, "trial {trial}: model error {e} px at {p:?}");
        }
    }
}

#[test]
fn degenerate_and_short_inputs_give_no_model() {
    let line = pts(&(0..20)
        .map(|i| (i as f32 * 10.0, i as f32 * 5.0))
        .collect::<Vec<_>>());
    let mut mask = vec![false; 20];
    let r = ransac_homography(&line, &line, &RansacConfig::default(), &mut mask).unwrap();
    assert!(r.is_none(), "collinear points have no homography");
    assert!(
        ransac_homography(&line[..3], &line[..3], &RansacConfig::default(), &mut mask)
            .unwrap()
            .is_none()
    );
    let mut short = vec![false; 2];
    assert!(ransac_homography(&line, &line, &RansacConfig::default(), &mut short).is_err());
}

/// A fit from a selection of a larger set (the `use_point` filter, as the RANSAC refit uses)
/// and a fit from the same pairs passed alone must agree, and each must map its own 4 points
/// onto their partners (within 0.5 px: a near-collinear sample loses a few hundredths of a
/// pixel to f32, the miscompile cost hundreds). rustc 1.95.0 (LLVM 22.1.2) at opt-level 3 once broke the first when
/// it was inlined (docs/decisions.md, "A miscompiled homography fit"); this checks it on 200
/// samples of a 300-point set.
#[test]
fn subset_fits_match_their_own_points() {
    let mut rng = XorShift32::new(11);
    let h = plane_homography(0.05, [0.1, 0.02, -0.05]);
    let src: Vec<(f32, f32)> = (0..300)
        .map(|_| (uniform(&mut rng, 0.0, 640.0), uniform(&mut rng, 0.0, 480.0)))
        .collect();
    let dst: Vec<(f32, f32)> = src.iter().map(|&p| h.apply(p).unwrap()).collect();
    let (sp, dp) = (pts(&src), pts(&dst));
    let mut checked = 0;
    for _ in 0..200 {
        let idx: Vec<usize> = (0..4).map(|_| rng.below(300) as usize).collect();
        let mut sorted = idx.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() < 4 {
            continue;
        }
        let selected = fit_dlt(&sp, &dp, |i| idx.contains(&i));
        let alone = fit_dlt_pairs(sorted.iter().map(|&i| {
            let ([x, y], [u, v]) = (sp[i].to_f32(), dp[i].to_f32());
            ((x, y), (u, v))
        }));
        let (Some(a), Some(b)) = (selected, alone) else {
            continue;
        };
        checked += 1;
        for &i in &sorted {
            let [x, y] = sp[i].to_f32();
            let [u, v] = dp[i].to_f32();
            for (name, fit) in [("selected", a), ("alone", b)] {
                let p = fit.apply((x, y)).unwrap();
                let e = ((p.0 - u).powi(2) + (p.1 - v).powi(2)).sqrt();
                assert!(e < 0.5, "{name} fit of {sorted:?}: point {i} off by {e} px");
            }
        }
    }
    assert!(checked > 150, "only {checked} samples were fitted");
}
