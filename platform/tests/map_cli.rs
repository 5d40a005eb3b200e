//! `slam map` on a small synthetic sequence: with ground-truth poses and with the tracker,
//! its files read back, and the tracked map against the ground-truth one.

mod common;

use std::process::Command;

use platform::export::octomap_bt::read_bt;
use platform::export::ply::read_ply;
use platform::trajectory::Trajectory;
use slam_core::config::OctreeConfig;
use slam_core::map::Occupancy;

fn slam(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn slam_map_with_ground_truth_and_tracked_poses() {
    let dir = common::scratch("map-cli");
    let seq = dir.join("room");
    let seq_s = seq.to_str().unwrap();
    common::room_static(&seq, 60, Some((320, 240)));
    let bt = dir.join("gt.bt");
    let ply = dir.join("gt.ply");
    let (ok, out, err) = slam(&[
        "map",
        "--tum",
        seq_s,
        "--out",
        bt.to_str().unwrap(),
        "--cloud",
        ply.to_str().unwrap(),
        "--gt-poses",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["frames_inserted"], 60);
    assert_eq!(v["refused_updates"], 0);
    assert_eq!(v["cloud"]["keyframes"], 6);
    let points = v["points_inserted"].as_u64().unwrap();
    assert!(points > 60 * 320 * 200, "{points}");
    let reduction = v["reduction_percent"]["memory_vs_raw_cloud"]
        .as_f64()
        .unwrap();
    assert!(reduction > 90.0, "{reduction}");
    let cloud = read_ply(&ply).expect("ply");
    assert_eq!(
        cloud.len() as u64,
        v["cloud"]["filtered_points"].as_u64().unwrap()
    );
    assert_eq!(
        std::fs::metadata(&bt).unwrap().len(),
        v["octree"]["bt_bytes"].as_u64().unwrap()
    );
    let mut pool = vec![0u8; 64 << 20];
    let gt_map = read_bt(&bt, &mut pool, &OctreeConfig::default()).expect("bt");
    assert_eq!(
        gt_map.stats().nodes as u64,
        v["octree"]["ml_nodes"].as_u64().unwrap()
    );
    // Every cloud point (a surface seen by a keyframe) lies in or next to an occupied cell,
    // and the camera centres are in free space.
    let near_occupied = |p: [f32; 3]| {
        let r = 0.05;
        (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| {
                    let q = [
                        p[0] + dx as f32 * r,
                        p[1] + dy as f32 * r,
                        p[2] + dz as f32 * r,
                    ];
                    gt_map.state(q) == Occupancy::Occupied
                })
            })
        })
    };
    let on_surface = cloud.iter().filter(|p| near_occupied(p.xyz)).count();
    assert!(
        on_surface * 100 >= cloud.len() * 97,
        "{on_surface} of {}",
        cloud.len()
    );
    let gt = Trajectory::read_tum(&seq.join("groundtruth.txt")).expect("gt");
    for p in gt.poses.iter().step_by(10) {
        let t = p.pose.translation.vector;
        let c = [t.x as f32, t.y as f32, t.z as f32];
        assert_eq!(gt_map.state(c), Occupancy::Free, "camera at {c:?}");
    }

    // Tracked poses: the tracker's world is its first camera; mapped into the ground-truth
    // world by the first ground-truth pose, its occupied cells lie on the ground-truth map.
    let tracked = dir.join("tracked.bt");
    let (ok, out, err) = slam(&[
        "map",
        "--tum",
        seq_s,
        "--out",
        tracked.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert!(v["frames_inserted"].as_u64().unwrap() >= 55, "{v}");
    assert!(v["poses"].as_str().unwrap().starts_with("tracker"));
    let mut pool2 = vec![0u8; 64 << 20];
    let tr_map = read_bt(&tracked, &mut pool2, &OctreeConfig::default()).expect("bt");
    let gt0 = gt.poses[0].pose;
    let (mut occupied, mut agree) = (0usize, 0usize);
    for l in tr_map.leaves(16) {
        if l.state != Occupancy::Occupied {
            continue;
        }
        occupied += 1;
        let c = tr_map.centre(l.key, l.depth);
        let w = gt0 * nalgebra::Point3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2]));
        if near_occupied([w.x as f32, w.y as f32, w.z as f32]) {
            agree += 1;
        }
    }
    assert!(occupied > 1000, "{occupied}");
    assert!(agree * 100 >= occupied * 90, "{agree} of {occupied}");
}

#[test]
fn slam_map_without_ground_truth_refuses_gt_poses() {
    let dir = common::scratch("map-cli-nogt");
    let seq = dir.join("room");
    common::room_static(&seq, 3, Some((64, 48)));
    std::fs::remove_file(seq.join("groundtruth.txt")).unwrap();
    let (ok, _, err) = slam(&[
        "map",
        "--tum",
        seq.to_str().unwrap(),
        "--out",
        dir.join("m.bt").to_str().unwrap(),
        "--gt-poses",
    ]);
    assert!(!ok);
    assert!(err.contains("no ground truth"), "{err}");
}
