//! `slam run` and `slam map` refuse what they cannot do, with a message naming the flag or the
//! file and what was expected: out-of-range flags, folders that cannot be tracked, frames whose
//! depth and colour images differ in size.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn slam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A small synthetic TUM sequence (160x120, with depth and ground truth) in `dir/name`.
fn synth(dir: &Path, name: &str, frames: usize) -> PathBuf {
    let seq = dir.join(name);
    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        &frames.to_string(),
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        seq.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    seq
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn map_count_and_pool_flags_out_of_range_are_errors_naming_the_flag() {
    let dir = common::scratch("bad-map-flags");
    let seq = synth(&dir, "room", 3);
    let bt = dir.join("m.bt");
    let map = |extra: &[&str]| {
        let mut a = vec!["map", "--tum", s(&seq), "--out", s(&bt), "--gt-poses"];
        a.extend_from_slice(extra);
        slam(&a)
    };
    for (flag, value, expected) in [
        (
            "--pool-mib",
            "0",
            "expected a size in MiB from 1 to 1048576, found 0",
        ),
        (
            "--pool-mib",
            "17592186044416",
            "expected a size in MiB from 1 to 1048576, found 17592186044416",
        ),
        (
            "--pool-mib",
            "17592186044417",
            "expected a size in MiB from 1 to 1048576, found 17592186044417",
        ),
        (
            "--frame-step",
            "0",
            "expected an integer of at least 1, found 0",
        ),
        (
            "--keyframe-every",
            "0",
            "expected an integer of at least 1, found 0",
        ),
    ] {
        let o = map(&[flag, value]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(
            err.contains(&format!("invalid value '{value}' for '{flag} "))
                && err.contains(expected),
            "{flag} {value}: {err}"
        );
        assert!(!bt.exists(), "{flag} {value}: wrote {}", bt.display());
    }

    // The largest pool accepted is more than this machine can give: an error, not an abort.
    let overcommit = std::fs::read_to_string("/proc/sys/vm/overcommit_memory").unwrap_or_default();
    if overcommit.trim() == "1" {
        eprintln!("SKIP: vm.overcommit_memory = 1: every allocation succeeds");
    } else {
        let o = map(&["--pool-mib", "1000000"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(
                "error: the octree pool (--pool-mib): cannot allocate 1048576000000 bytes (1000000 MiB)"
            ) && err.contains("give a smaller size"),
            "{err}"
        );
    }

    // In range, the map is made.
    let o = map(&[
        "--pool-mib",
        "1",
        "--frame-step",
        "2",
        "--keyframe-every",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(bt.is_file());
}
