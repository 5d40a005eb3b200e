//! TUM RGB-D folders without the file system: the input is `rgb.txt`, `depth.txt` and
//! `groundtruth.txt` separated by NUL bytes. The lists are parsed as `Dataset::open` parses
//! them, associated into frames, and the ground truth read as a TUM trajectory.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use platform::dataset::list::parse_file_list;
use platform::dataset::tum::frames_from_lists;
use platform::trajectory::Trajectory;
use slam_fuzz::{split_files, text};

fuzz_target!(|data: &[u8]| {
    let parts = split_files(data, 3);
    let dir = Path::new("seq");
    let rgb = parse_file_list(Path::new("seq/rgb.txt"), &text(parts[0]));
    let depth = parse_file_list(Path::new("seq/depth.txt"), &text(parts[1]));
    if let Ok(rgb) = &rgb {
        for e in &rgb.entries {
            assert!(e.stamp.is_finite() && !e.fields.is_empty(), "{e:?}");
        }
        let frames = frames_from_lists(dir, rgb, depth.as_ref().ok());
        assert_eq!(frames.len(), rgb.entries.len());
        assert!(frames.windows(2).all(|w| w[0].stamp <= w[1].stamp));
        if let Ok(depth) = &depth {
            let (a, b) = (rgb.stamps(), depth.stamps());
            let pairs = associate(&a, &b, 0.0, DEFAULT_MAX_DIFFERENCE);
            let mut used = (vec![false; a.len()], vec![false; b.len()]);
            for &(i, j) in &pairs {
                assert!((a[i] - b[j]).abs() < DEFAULT_MAX_DIFFERENCE);
                assert!(!used.0[i] && !used.1[j], "a stamp associated twice");
                used.0[i] = true;
                used.1[j] = true;
            }
            let with_depth = frames.iter().filter(|f| f.depth.is_some()).count();
            assert_eq!(with_depth, pairs.len());
        }
    }
    if let Ok((t, _)) = Trajectory::parse_tum(Path::new("seq/groundtruth.txt"), &text(parts[2])) {
        for p in &t.poses {
            assert!(p.stamp.is_finite());
            assert!(p.pose.translation.vector.iter().all(|v| v.is_finite()));
        }
    }
});
