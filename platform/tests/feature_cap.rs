//! `slam run --features N`: the keyframe feature cap reaches the tracker (no keyframe detects
//! more, the first one exactly N on a textured room), and a cap past the tracker's capacity is
//! refused with a message that names the flag and the limit.

mod common;

use platform::dataset::Dataset;
use platform::run::{run_dataset, RunOptions, HOST_MAX_POINTS};

#[test]
fn the_feature_cap_reaches_the_keyframes() {
    let dir = common::scratch("feature-cap");
    let seq = common::room_static(&dir.join("seq"), 30, None);
    let dataset = Dataset::open(&seq).unwrap();
    let run = |cap: Option<usize>| {
        let options = RunOptions {
            max_features: cap,
            backend: None,
            ..RunOptions::default()
        };
        run_dataset(&dataset, &options, &mut |_, _| {}).unwrap()
    };
    let default = run(None);
    let capped = run(Some(150));
    // The default cap (500) is met on the first keyframe of the textured room, so 150 is too.
    assert_eq!(default.frames[0].output.counts.detected, 500);
    assert_eq!(capped.frames[0].output.counts.detected, 150);
    for (i, f) in capped.frames.iter().enumerate() {
        assert!(
            f.output.counts.detected <= 150 && f.output.counts.to_track <= 150,
            "frame {i}: {:?}",
            f.output.counts
        );
    }
    assert!(capped
        .frames
        .iter()
        .all(|f| f.output.world_from_camera.is_some()));

    let too_many = RunOptions {
        max_features: Some(HOST_MAX_POINTS + 1),
        ..RunOptions::default()
    };
    let e = run_dataset(&dataset, &too_many, &mut |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("--features 1001") && e.contains("1000"), "{e}");
    let o = common::slam(&[
        "run",
        "--dataset",
        &seq.display().to_string(),
        "--features",
        "0",
        "--out",
        &dir.join("out").display().to_string(),
    ]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("--features 0"),
        "{}",
        common::stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
