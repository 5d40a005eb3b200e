//! Cross-check against evo (`pip install evo`) on perturbed copies of the real ground truth:
//! `evo_ape tum GT EST -a --t_max_diff 0.02` (SE(3)), `-as` (Sim(3)) and `evo_rpe` must agree
//! with ours to 1e-6 when both pair the same stamps. Skipped with a message when `evo_ape` is
//! not on PATH.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{iso, map_poses, world_transform, Rng};
use nalgebra::{UnitQuaternion, Vector3};
use platform::eval::{ate, rpe, AteOptions, RpeOptions, Stats};
use platform::trajectory::{StampedPose, Trajectory};

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

/// Runs an evo command with `--save_results` and returns the `stats.json` it saved.
fn evo_stats(program: &str, args: &[&str], dir: &Path) -> serde_json::Value {
    let zip = dir.join(format!(
        "{program}-{}.zip",
        args.join("_").replace(['/', ' '], "")
    ));
    let out = Command::new(program)
        .args(args)
        .args(["--no_warnings", "--save_results"])
        .arg(&zip)
        .output()
        .expect("run evo");
    assert!(
        out.status.success(),
        "{program} {args:?} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let json = Command::new("python3")
        .args([
            "-c",
            "import zipfile,sys; sys.stdout.write(zipfile.ZipFile(sys.argv[1]).read('stats.json').decode())",
        ])
        .arg(&zip)
        .output()
        .expect("run python3");
    serde_json::from_slice(&json.stdout).expect("evo stats.json")
}

fn compare(what: &str, ours: &Stats, evo: &serde_json::Value) {
    let mut worst = 0.0f64;
    for (key, value) in [
        ("rmse", ours.rmse),
        ("mean", ours.mean),
        ("median", ours.median),
        ("std", ours.std),
        ("min", ours.min),
        ("max", ours.max),
    ] {
        let theirs = evo[key].as_f64().expect("evo stat");
        let diff = (value - theirs).abs();
        worst = worst.max(diff);
        assert!(diff < 1e-6, "{what} {key}: ours {value} evo {theirs}");
    }
    eprintln!(
        "{what}: rmse ours {:.9} evo {:.9}, largest difference {worst:.3e}",
        ours.rmse,
        evo["rmse"].as_f64().unwrap_or(f64::NAN)
    );
}

/// Noisy positions and orientations after a world transform and scale.
fn perturbed(gt: &Trajectory, scale: f64, seed: u64) -> Trajectory {
    let w = iso([0.2, -0.4, 0.9], [1.5, -3.0, 0.25]);
    let mut rng = Rng::new(seed);
    let moved = world_transform(gt, w, scale);
    map_poses(&moved, |_, p| {
        let mut pose = p.pose;
        pose.translation.vector += Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * 0.01;
        let r = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * 0.002;
        pose.rotation *= UnitQuaternion::from_scaled_axis(r);
        StampedPose {
            stamp: p.stamp,
            pose,
        }
    })
}

fn write(dir: &Path, name: &str, t: &Trajectory) -> (PathBuf, Trajectory) {
    let path = dir.join(name);
    t.write_tum(&path).unwrap();
    // Evaluate what was written (9 decimals), as evo reads it.
    (path.clone(), Trajectory::read_tum(&path).unwrap())
}

#[test]
fn ape_and_rpe_agree_with_evo() {
    if !on_path("evo_ape") || !on_path("evo_rpe") || !on_path("python3") {
        eprintln!("SKIP: evo_ape/evo_rpe not on PATH (pip install evo to run this cross-check)");
        return;
    }
    for (k, name) in ["tum_fr1_xyz_text", "tum_fr3_walking_xyz_frames"]
        .into_iter()
        .enumerate()
    {
        let Some(gt) = common::ground_truth(name) else {
            continue;
        };
        let dir = common::scratch(&format!("evo-{k}"));
        let (gt_path, gt) = write(&dir, "gt.txt", &gt);
        let g = gt_path.to_str().unwrap();

        let (est_path, est) = write(&dir, "est.txt", &perturbed(&gt, 1.0, 11 + k as u64));
        let e = est_path.to_str().unwrap();
        let ours = ate(&gt, &est, &AteOptions::default()).unwrap();
        let evo = evo_stats(
            "evo_ape",
            &["tum", g, e, "-a", "--t_max_diff", "0.02"],
            &dir,
        );
        compare(&format!("{name} ATE SE(3)"), &ours.stats, &evo);

        let (sim_path, sim) = write(&dir, "sim.txt", &perturbed(&gt, 0.4, 21 + k as u64));
        let s = sim_path.to_str().unwrap();
        let sim3 = AteOptions {
            with_scale: true,
            ..AteOptions::default()
        };
        let ours = ate(&gt, &sim, &sim3).unwrap();
        let evo = evo_stats(
            "evo_ape",
            &["tum", g, s, "-as", "--t_max_diff", "0.02"],
            &dir,
        );
        compare(&format!("{name} ATE Sim(3)"), &ours.stats, &evo);

        // The default convention is evo's --all_pairs: every (i, i + delta), the pair ending
        // on the last pose included, with a 5 cm jump of that pose that both must see.
        let mut jumped = est.clone();
        if let Some(last) = jumped.poses.last_mut() {
            last.pose.translation.vector.x += 0.05;
        }
        let (jump_path, est) = write(&dir, "jump.txt", &jumped);
        let t = jump_path.to_str().unwrap();
        let ours = rpe(&gt, &est, &RpeOptions::default()).unwrap();
        assert!(ours.trans.max > 0.04, "{name}: {}", ours.trans.max);
        let args = [
            "tum",
            g,
            t,
            "--delta",
            "1",
            "--delta_unit",
            "f",
            "--all_pairs",
        ];
        let evo = evo_stats(
            "evo_rpe",
            &[&args[..], &["-r", "trans_part"]].concat(),
            &dir,
        );
        compare(&format!("{name} RPE trans"), &ours.trans, &evo);
        let evo = evo_stats("evo_rpe", &[&args[..], &["-r", "angle_deg"]].concat(), &dir);
        compare(
            &format!("{name} RPE rot [deg]"),
            &ours.rot.scaled(180.0 / std::f64::consts::PI),
            &evo,
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
