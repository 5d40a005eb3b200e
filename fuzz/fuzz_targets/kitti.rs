//! KITTI odometry files without the file system: the input is `times.txt`, `calib.txt` and
//! `poses.txt` separated by NUL bytes, parsed as `Dataset::open` parses them.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::dataset::kitti::{parse_calib, parse_poses, parse_times};
use slam_fuzz::{split_files, text};

fuzz_target!(|data: &[u8]| {
    let parts = split_files(data, 3);
    let times: Vec<f64> = parse_times(Path::new("times.txt"), &text(parts[0]))
        .unwrap_or_default()
        .into_iter()
        .map(|(t, _)| t)
        .collect();
    assert!(times.iter().all(|t| t.is_finite()));
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    if let Ok(cam) = parse_calib(Path::new("calib.txt"), &text(parts[1]), 1241, 376) {
        assert!(cam.fx > 0.0 && cam.fy > 0.0);
        assert_eq!((cam.width, cam.height), (1241, 376));
    }
    let mut warnings = Vec::new();
    if let Ok(t) = parse_poses(
        Path::new("poses.txt"),
        &text(parts[2]),
        &times,
        &mut warnings,
    ) {
        assert!(t.poses.len() <= times.len());
        for p in &t.poses {
            assert!(p.pose.translation.vector.iter().all(|v| v.is_finite()));
            assert!(p.pose.rotation.coords.iter().all(|v| v.is_finite()));
        }
    }
});
