//! Helpers shared by the integration tests: the shared real data, a seeded Gaussian generator,
//! trajectory perturbations, scratch folders and small rendered sequences.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use platform::trajectory::{StampedPose, Trajectory};

/// `<manifest>/../../shared/data/<name>`, or `None` when absent: the test then skips, or fails
/// when `SLAM_DATA_REQUIRED=1` (see [`missing`]).
pub fn shared(name: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data")
        .join(name);
    if dir.is_dir() {
        Some(dir)
    } else {
        missing(&format!(
            "{} not found (the shared real data is absent outside CI)",
            dir.display()
        ));
        None
    }
}

/// The rule for a test whose real data is missing: it prints `SKIP: <what>` and the caller
/// returns, unless the environment has `SLAM_DATA_REQUIRED=1` (where the data must be there, as
/// in CI), which makes the test fail instead.
pub fn missing(what: &str) {
    let required = std::env::var("SLAM_DATA_REQUIRED").is_ok_and(|v| v == "1");
    assert!(!required, "SLAM_DATA_REQUIRED=1, but {what}");
    eprintln!("SKIP: {what}");
}

/// A fresh scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("platform-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Renders `frames` frames of the `room-static` preset (at `size` pixels, or the preset's
/// 640x480) into `out` with the `slam synth` binary: a TUM folder with depth and ground truth.
/// Panics with `slam`'s stderr when it fails.
pub fn room_static(out: &Path, frames: usize, size: Option<(u32, u32)>) -> PathBuf {
    let frames = frames.to_string();
    let mut args = vec!["synth".to_string(), "--preset".into(), "room-static".into()];
    args.extend(["--frames".to_string(), frames]);
    if let Some((w, h)) = size {
        args.extend([
            "--width".to_string(),
            w.to_string(),
            "--height".into(),
            h.to_string(),
        ]);
    }
    args.extend(["--out".to_string(), out.display().to_string()]);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(&args)
        .output()
        .expect("run slam synth");
    assert!(
        o.status.success(),
        "slam {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    out.to_path_buf()
}

/// Runs the `slam` binary with `args`.
pub fn slam(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam")
}

/// The stderr of a command, as text.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Writes a PNG file of `w` x `h` pixels (`data` as the encoder takes it: 16-bit samples
/// big-endian).
pub fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    enc.write_header().unwrap().write_image_data(data).unwrap();
}

/// Reads a shared ground-truth file.
pub fn ground_truth(dataset: &str) -> Option<Trajectory> {
    let dir = shared(dataset)?;
    Some(Trajectory::read_tum(&dir.join("groundtruth.txt")).unwrap())
}

/// A small seeded generator (xorshift64*) with Box-Muller Gaussian samples.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Applies `f` to every pose.
pub fn map_poses(
    t: &Trajectory,
    mut f: impl FnMut(usize, &StampedPose) -> StampedPose,
) -> Trajectory {
    Trajectory::from_poses(t.poses.iter().enumerate().map(|(i, p)| f(i, p)).collect())
}

/// The whole trajectory moved by a world transform `w` (and positions scaled by `s` first).
pub fn world_transform(t: &Trajectory, w: Isometry3<f64>, s: f64) -> Trajectory {
    map_poses(t, |_, p| {
        let mut pose = p.pose;
        pose.translation.vector *= s;
        StampedPose {
            stamp: p.stamp,
            pose: w * pose,
        }
    })
}

/// Positions with 3-D Gaussian noise of `sigma` per axis.
pub fn position_noise(t: &Trajectory, sigma: f64, seed: u64) -> Trajectory {
    let mut rng = Rng::new(seed);
    map_poses(t, |_, p| {
        let mut pose = p.pose;
        pose.translation.vector += Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * sigma;
        StampedPose {
            stamp: p.stamp,
            pose,
        }
    })
}

/// A rigid transform from a rotation vector and a translation.
pub fn iso(rotvec: [f64; 3], t: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(rotvec)),
    )
}
