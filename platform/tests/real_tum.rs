//! The real TUM list files in `../shared/data`: parsing and association.

mod common;

use std::collections::HashSet;

use platform::dataset::associate::associate;
use platform::dataset::list::read_file_list;
use platform::dataset::{Dataset, Layout};
use platform::trajectory::Trajectory;

/// An independent reference for `associate.py`: every pair checked, no window, a plain sort of
/// (difference, a, b) and a greedy pass with hash sets.
fn brute_force(first: &[f64], second: &[f64], offset: f64, max_diff: f64) -> Vec<(f64, f64)> {
    let mut candidates = Vec::new();
    for &a in first {
        for &b in second {
            let d = (a - (b + offset)).abs();
            if d < max_diff {
                candidates.push((d, a, b));
            }
        }
    }
    candidates.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let (mut used_a, mut used_b) = (HashSet::new(), HashSet::new());
    let mut out = Vec::new();
    for (_, a, b) in candidates {
        if !used_a.contains(&a.to_bits()) && !used_b.contains(&b.to_bits()) {
            used_a.insert(a.to_bits());
            used_b.insert(b.to_bits());
            out.push((a, b));
        }
    }
    out.sort_by(|x, y| x.partial_cmp(y).unwrap());
    out
}

fn check_association(first: &[f64], second: &[f64], offset: f64, max_diff: f64) -> usize {
    let ours: Vec<(f64, f64)> = associate(first, second, offset, max_diff)
        .into_iter()
        .map(|(i, j)| (first[i], second[j]))
        .collect();
    let reference = brute_force(first, second, offset, max_diff);
    assert_eq!(ours, reference, "offset {offset} max_diff {max_diff}");
    ours.len()
}

#[test]
fn fr1_xyz_lists_parse_with_their_unhashed_headers() {
    let Some(dir) = common::shared("tum_fr1_xyz_text") else {
        return;
    };
    let rgb = read_file_list(&dir.join("rgb.txt")).unwrap();
    let depth = read_file_list(&dir.join("depth.txt")).unwrap();
    assert_eq!(rgb.entries.len(), 798);
    assert_eq!(depth.entries.len(), 798);
    assert_eq!(rgb.entries[0].stamp, 1305031102.175304);
    assert_eq!(rgb.entries[0].fields, vec!["rgb/1305031102.175304.png"]);
    assert_eq!(rgb.entries[0].line, 4);
    assert_eq!(depth.entries[0].stamp, 1305031102.160407);
    // The header line `timestamp filename` has no `#`: skipped with a warning naming line 3.
    assert_eq!(rgb.warnings.len(), 1);
    assert_eq!(rgb.warnings[0].line, Some(3));
    assert!(rgb.comments[1].contains("freiburg1_xyz"));

    let (gt, warnings) = Trajectory::read_tum_with_warnings(&dir.join("groundtruth.txt")).unwrap();
    assert_eq!(gt.len(), 3000);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    let first = gt.poses[0];
    assert_eq!(first.stamp, 1305031098.6659);
    let t = first.pose.translation.vector;
    assert_eq!((t.x, t.y, t.z), (1.3563, 0.6305, 1.6380));
    let q = first.pose.rotation.quaternion();
    let n = (0.6132f64.powi(2) + 0.5962f64.powi(2) + 0.3311f64.powi(2) + 0.3986f64.powi(2)).sqrt();
    assert!((q.i - 0.6132 / n).abs() < 1e-12 && (q.w + 0.3986 / n).abs() < 1e-12);
    assert_eq!(gt.poses[2999].stamp, 1305031128.7555);
}

#[test]
fn fr1_xyz_association_matches_a_brute_force_reference() {
    let Some(dir) = common::shared("tum_fr1_xyz_text") else {
        return;
    };
    let rgb = read_file_list(&dir.join("rgb.txt")).unwrap().stamps();
    let depth = read_file_list(&dir.join("depth.txt")).unwrap().stamps();
    let gt = Trajectory::read_tum(&dir.join("groundtruth.txt"))
        .unwrap()
        .stamps();
    let n = check_association(&rgb, &depth, 0.0, 0.02);
    assert_eq!(n, 792);
    assert_eq!(check_association(&rgb, &gt, 0.0, 0.02), 796);
    // 776 as counted by a Python port of associate.py on the same files.
    assert_eq!(check_association(&rgb, &depth, 0.013, 0.02), 776);
    for (offset, max_diff) in [
        (0.0, 0.005),
        (0.0, 0.05),
        (0.013, 0.02),
        (-0.3, 0.01),
        (0.0, 1.0),
    ] {
        check_association(&rgb, &depth, offset, max_diff);
    }
    check_association(&depth, &gt, 0.0, 0.02);
}

#[test]
fn tum_folders_open_with_frames_depth_and_camera() {
    let Some(dir) = common::shared("tum_fr1_xyz_text") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.layout, Layout::Tum);
    assert_eq!(d.len(), 798);
    assert_eq!(d.frames.iter().filter(|f| f.depth.is_some()).count(), 792);
    assert_eq!(d.camera.fx, 517.3);
    assert_eq!(d.camera.distortion[4], 1.1633);
    assert!(d.frames[0].image.ends_with("rgb/1305031102.175304.png"));
    // The images are not shipped: reading one is an error naming the file, not a panic.
    let e = d.frames().next().unwrap().unwrap_err().to_string();
    assert!(e.contains("1305031102.175304.png"), "{e}");
}
