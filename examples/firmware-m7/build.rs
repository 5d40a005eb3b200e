//! Embeds the recordings the two firmware binaries process, both rendered first on the host
//! by `run.sh` with our synthetic renderer (at the repository root):
//!
//! - `firmware-m7` (the RGB-D tracker): `cargo run --release --example firmware_recording --
//!   DIR`, the folder in `FW_RECORDING_DIR` (default `target/recording` in this folder);
//!   written to `$OUT_DIR/recording.rs`: the recording as a `static` in the `.recording`
//!   section (placed in the board's PSRAM by `memory.x`, as a camera's frames would arrive in
//!   external RAM) and the camera intrinsics from `camera.txt`;
//! - `object-m7` (the object tracker): `cargo run --release --example
//!   object_firmware_recording -- DIR`, the folder in `FW_OBJECT_RECORDING_DIR` (default
//!   `target/object-recording`); written to `$OUT_DIR/object_recording.rs`: the recording in
//!   `.recording` and the initial box from `init_box.txt`.
//!
//! A recording that is missing or malformed becomes a `compile_error!` in its file, so that
//! each binary builds with only its own recording rendered (`cargo build --bin NAME`). A file
//! is only rewritten when its text changes.
use std::path::{Path, PathBuf};

/// The numbers of a text file (separated by white space or commas), when there are `n`.
fn numbers(path: &Path, n: usize) -> Result<Vec<f32>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: Vec<f32> = text
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
        .map(|v| v.parse::<f32>())
        .collect::<Result<_, _>>()
        .unwrap_or_default();
    if v.len() != n {
        return Err(format!(
            "{}:1: expected {n} numbers, found {:?}",
            path.display(),
            text.trim()
        ));
    }
    Ok(v)
}

/// The recording's size in bytes, and the `static` that embeds it.
fn recording(rec: &Path) -> Result<String, String> {
    let len = std::fs::metadata(rec)
        .map_err(|e| format!("{}: {e}", rec.display()))?
        .len();
    Ok(format!(
        "/// Bytes of the embedded recording.\npub const RECORDING_BYTES: usize = {len};\n\
         /// The recording (see slam_core::sensor::memory), in external RAM.\n\
         #[link_section = \".recording\"]\n\
         pub static RECORDING: [u8; RECORDING_BYTES] = *include_bytes!({:?});\n",
        rec.display().to_string()
    ))
}

/// `recording.rs` of the tracker firmware.
fn tracker_source(dir: &Path) -> Result<String, String> {
    let k = numbers(&dir.join("camera.txt"), 4)?;
    Ok(format!(
        "{}/// Pinhole intrinsics `fx fy cx cy` of the recording's camera.\n\
         pub const CAMERA: [f32; 4] = [{:?}, {:?}, {:?}, {:?}];\n",
        recording(&dir.join("recording.slmr"))?,
        k[0],
        k[1],
        k[2],
        k[3]
    ))
}

/// `object_recording.rs` of the object firmware.
fn object_source(dir: &Path) -> Result<String, String> {
    let b = numbers(&dir.join("init_box.txt"), 4)?;
    Ok(format!(
        "{}/// Frame 0's box `x, y, w, h`, on which the tracker is started.\n\
         pub const INIT_BOX: [f32; 4] = [{:?}, {:?}, {:?}, {:?}];\n",
        recording(&dir.join("recording.slmr"))?,
        b[0],
        b[1],
        b[2],
        b[3]
    ))
}

/// Writes `$OUT_DIR/name` from `source` for the recording in `dir` (made by `example`).
fn generate(
    name: &str,
    dir: &Path,
    files: &[&str],
    example: &str,
    source: fn(&Path) -> Result<String, String>,
) {
    for f in files {
        println!("cargo:rerun-if-changed={}", dir.join(f).display());
    }
    let text = source(dir).unwrap_or_else(|what| {
        let msg = format!(
            "firmware-m7 build: {what}\n  render it with run.sh, or by hand at the repository root:\n  \
             cargo run --release --example {example} -- {}",
            dir.display()
        );
        format!("compile_error!({msg:?});\n")
    });
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("set by cargo")).join(name);
    if std::fs::read_to_string(&out).ok().as_deref() == Some(text.as_str()) {
        return;
    }
    if let Err(e) = std::fs::write(&out, text) {
        eprintln!("firmware-m7 build: {}: {e}", out.display());
        std::process::exit(1);
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let dir = |var: &str, default: &str| {
        println!("cargo:rerun-if-env-changed={var}");
        std::env::var_os(var)
            .map(PathBuf::from)
            .unwrap_or_else(|| manifest.join(default))
    };
    generate(
        "recording.rs",
        &dir("FW_RECORDING_DIR", "target/recording"),
        &["recording.slmr", "camera.txt"],
        "firmware_recording",
        tracker_source,
    );
    generate(
        "object_recording.rs",
        &dir("FW_OBJECT_RECORDING_DIR", "target/object-recording"),
        &["recording.slmr", "init_box.txt"],
        "object_firmware_recording",
        object_source,
    );
}
