//! ATE and RPE of perturbed copies of real ground truth (TUM fr1_xyz and fr3_walking_xyz) whose
//! error is known in advance.

mod common;

use common::{iso, map_poses, position_noise, world_transform};
use nalgebra::{UnitQuaternion, Vector3};
use platform::eval::{
    ate, evaluate, rpe, AteOptions, DeltaUnit, EvalOptions, RpeConvention, RpeOptions,
};
use platform::trajectory::{StampedPose, Trajectory};

const SEQUENCES: [&str; 2] = ["tum_fr1_xyz_text", "tum_fr3_walking_xyz_frames"];

fn each_ground_truth(mut f: impl FnMut(&str, &Trajectory)) {
    for name in SEQUENCES {
        if let Some(gt) = common::ground_truth(name) {
            f(name, &gt);
        }
    }
}

#[test]
fn constant_offset_and_rotation_vanish_after_se3_alignment() {
    each_ground_truth(|name, gt| {
        let w = iso([0.2, -0.4, 0.9], [1.5, -3.0, 0.25]);
        let est = world_transform(gt, w, 1.0);
        let r = ate(gt, &est, &AteOptions::default()).unwrap();
        assert_eq!(r.stats.count, gt.len(), "{name}");
        assert!(r.stats.rmse < 1e-9, "{name}: {}", r.stats.rmse);
        // The alignment undoes the known rotation: it is w's inverse.
        let expected = w.rotation.inverse().to_rotation_matrix();
        assert!(r.alignment.rotation.angle_to(&expected) < 1e-9, "{name}");
        let rp = rpe(gt, &est, &RpeOptions::default()).unwrap();
        assert!(rp.trans.max < 1e-9 && rp.rot.max < 1e-7, "{name}");

        let shift = iso([0.0; 3], [0.3, 0.1, -2.0]);
        let r = ate(gt, &world_transform(gt, shift, 1.0), &AteOptions::default()).unwrap();
        assert!(r.stats.rmse < 1e-9, "{name}");
        assert!((r.alignment.translation - Vector3::new(-0.3, -0.1, 2.0)).norm() < 1e-9);
    });
}

#[test]
fn sim3_scale_is_recovered_only_with_scale() {
    each_ground_truth(|name, gt| {
        let est = world_transform(gt, iso([0.0, 0.5, 0.1], [0.2, 0.0, 1.0]), 0.4);
        let sim3 = AteOptions {
            with_scale: true,
            ..AteOptions::default()
        };
        let r = ate(gt, &est, &sim3).unwrap();
        assert!(r.stats.rmse < 1e-9, "{name}: {}", r.stats.rmse);
        assert!((r.alignment.scale - 2.5).abs() < 1e-9, "{name}");
        let se3 = ate(gt, &est, &AteOptions::default()).unwrap();
        assert!(se3.stats.rmse > 0.01, "{name}: {}", se3.stats.rmse);
        // The Sim(3) scale carries over to the RPE when evaluating with scale.
        let report = evaluate(
            gt,
            &est,
            &EvalOptions {
                ate: sim3,
                ..EvalOptions::default()
            },
        )
        .unwrap();
        assert!(report.rpe.trans.max < 1e-9, "{name}");
    });
}

#[test]
fn gaussian_position_noise_gives_rmse_sigma_sqrt3() {
    each_ground_truth(|name, gt| {
        let sigma = 0.01;
        let est = position_noise(gt, sigma, 7);
        let r = ate(gt, &est, &AteOptions::default()).unwrap();
        let expected = sigma * 3f64.sqrt();
        assert!(
            (r.stats.rmse / expected - 1.0).abs() < 0.03,
            "{name}: rmse {} vs {expected}",
            r.stats.rmse
        );
        // The mean of a 3-D Gaussian's norm is 2 sigma sqrt(2 / pi).
        let mean = 2.0 * sigma * (2.0 / std::f64::consts::PI).sqrt();
        assert!((r.stats.mean / mean - 1.0).abs() < 0.03, "{name}");
        assert!(r.stats.min < r.stats.median && r.stats.median < r.stats.max);
    });
}

/// The estimate made of the ground truth's own increments, each followed by the constant
/// error `d`: `P_0 = Q_0`, `P_k+1 = P_k (Q_k^-1 Q_k+1) d`.
fn with_constant_relative_error(gt: &Trajectory, d: nalgebra::Isometry3<f64>) -> Trajectory {
    let mut prev = gt.poses[0].pose;
    map_poses(gt, |k, p| {
        if k > 0 {
            let inc = gt.poses[k - 1].pose.inverse() * p.pose;
            prev = prev * inc * d;
        }
        StampedPose {
            stamp: p.stamp,
            pose: prev,
        }
    })
}

#[test]
fn constant_relative_error_is_the_rpe() {
    each_ground_truth(|name, gt| {
        let d = iso([0.02, -0.04, 0.01], [0.003, 0.0, -0.004]);
        let est = with_constant_relative_error(gt, d);
        let r = rpe(gt, &est, &RpeOptions::default()).unwrap();
        // Every pair (i, i + 1), the one ending at the last pose included (the paper and evo;
        // evaluate_rpe.py drops that one, see the tum-script convention below).
        assert_eq!(r.pairs.len(), gt.len() - 1, "{name}");
        let angle: f64 = Vector3::new(0.02f64, -0.04, 0.01).norm();
        assert!(
            (r.trans.rmse - 0.005).abs() < 1e-9,
            "{name}: {}",
            r.trans.rmse
        );
        assert!((r.trans.mean - 0.005).abs() < 1e-9, "{name}");
        assert!(r.trans.std < 1e-9, "{name}");
        assert!((r.rot.rmse - angle).abs() < 1e-9, "{name}: {}", r.rot.rmse);
        assert!((r.rot.mean - angle).abs() < 1e-9, "{name}");

        // The script's literal product has the same angles but other translations.
        let literal = rpe(
            gt,
            &est,
            &RpeOptions {
                convention: RpeConvention::TumScript,
                ..RpeOptions::default()
            },
        )
        .unwrap();
        assert_eq!(literal.pairs.len(), gt.len() - 2, "{name}");
        assert!((literal.rot.rmse - angle).abs() < 1e-9, "{name}");
        assert!(
            (literal.trans.rmse - 0.005).abs() > 1e-7,
            "{name}: {}",
            literal.trans.rmse
        );
    });
}

#[test]
fn rpe_delta_in_seconds_pairs_poses_one_second_apart() {
    let Some(gt) = common::ground_truth("tum_fr1_xyz_text") else {
        return;
    };
    let est = world_transform(&gt, iso([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 1.0);
    let options = RpeOptions {
        delta: 1.0,
        unit: DeltaUnit::Seconds,
        ..RpeOptions::default()
    };
    let r = rpe(&gt, &est, &options).unwrap();
    for p in &r.pairs {
        // The closest pose to one second later; fr1's ground truth has gaps of up to 0.11 s.
        let dt = p.est_stamps.1 - p.est_stamps.0;
        assert!((dt - 1.0).abs() < 0.06, "{dt}");
    }
    assert!(
        r.pairs.len() > 2800 && r.pairs.len() < 2920,
        "{}",
        r.pairs.len()
    );
    assert!(r.trans.max < 1e-9);
}

#[test]
fn subsampled_and_shifted_estimates_associate_one_to_one() {
    // fr1's ground-truth stamps are at least 0.0077 s apart, so a 0.001 s shift is unambiguous.
    let Some(gt) = common::ground_truth("tum_fr1_xyz_text") else {
        return;
    };
    let est = Trajectory::from_poses(
        gt.poses
            .iter()
            .step_by(3)
            .map(|p| StampedPose {
                stamp: p.stamp + 0.001,
                pose: p.pose,
            })
            .collect(),
    );
    let r = ate(&gt, &est, &AteOptions::default()).unwrap();
    assert_eq!(r.stats.count, est.len());
    assert!(r
        .pairs
        .iter()
        .all(|p| (p.est_stamp - p.gt_stamp - 0.001).abs() < 1e-6));
    let off = ate(
        &gt,
        &est,
        &AteOptions {
            offset: -0.001,
            max_difference: 0.0005,
            ..AteOptions::default()
        },
    )
    .unwrap();
    assert_eq!(off.stats.count, est.len());
    let q = UnitQuaternion::from_rotation_matrix(&off.alignment.rotation);
    let angle = 2.0 * q.imag().norm();
    assert!(angle < 1e-9, "{angle} {}", off.stats.rmse);
}
