//! 7-Scenes files without the file system: the input is a `frame-XXXXXX.pose.txt`, a
//! `camera-intrinsics.txt` and a colour file name separated by NUL bytes, parsed as
//! `Dataset::open` parses them.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::dataset::sevenscenes::{parse_color_name, parse_intrinsics, parse_pose};
use slam_fuzz::{split_files, text};

fuzz_target!(|data: &[u8]| {
    let parts = split_files(data, 3);
    if let Ok(Some(pose)) = parse_pose(Path::new("frame-000000.pose.txt"), &text(parts[0])) {
        assert!(pose.translation.vector.iter().all(|v| v.is_finite()));
        assert!(pose.rotation.coords.iter().all(|v| v.is_finite()));
    }
    if let Ok(cam) = parse_intrinsics(
        Path::new("camera-intrinsics.txt"),
        &text(parts[1]),
        640,
        480,
    ) {
        assert!(cam.fx > 0.0 && cam.fy > 0.0);
    }
    let name = text(parts[2]);
    if let Some(i) = parse_color_name(&name) {
        assert!(name.contains(&format!("{i}")));
    }
});
