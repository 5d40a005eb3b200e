//! Embeds the recording the firmware tracks, rendered first on the host by `run.sh` with our
//! synthetic renderer (at the repository root: `cargo run --release --example
//! firmware_recording -- DIR FRAMES 640x480`), from the folder in `FW_RECORDING_DIR` (default
//! `target/recording` in this folder). Written to `$OUT_DIR/recording.rs`: the recording as a
//! `static` in the `.recording` section (see `link.x`) and the camera intrinsics from
//! `camera.txt`. A missing or malformed recording becomes a `compile_error!`; the file is only
//! rewritten when its text changes. `link.x` is the linker script.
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

/// `recording.rs`: the recording's size, the `static` that embeds it and the camera.
fn source(dir: &Path) -> Result<String, String> {
    let rec = dir.join("recording.slmr");
    let len = std::fs::metadata(&rec)
        .map_err(|e| format!("{}: {e}", rec.display()))?
        .len();
    let k = numbers(&dir.join("camera.txt"), 4)?;
    Ok(format!(
        "/// Bytes of the embedded recording.\npub const RECORDING_BYTES: usize = {len};\n\
         /// The recording (see slam_core::sensor::memory).\n\
         #[link_section = \".recording\"]\n\
         pub static RECORDING: [u8; RECORDING_BYTES] = *include_bytes!({:?});\n\
         /// Pinhole intrinsics `fx fy cx cy` of the recording's camera.\n\
         pub const CAMERA: [f32; 4] = [{:?}, {:?}, {:?}, {:?}];\n",
        rec.display().to_string(),
        k[0],
        k[1],
        k[2],
        k[3]
    ))
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    println!("cargo:rerun-if-changed=link.x");
    // The linker finds `-Tlink.x` (.cargo/config.toml) in this folder.
    println!("cargo:rustc-link-search={}", manifest.display());
    println!("cargo:rerun-if-env-changed=FW_RECORDING_DIR");
    let dir = std::env::var_os("FW_RECORDING_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("target/recording"));
    for f in ["recording.slmr", "camera.txt"] {
        println!("cargo:rerun-if-changed={}", dir.join(f).display());
    }
    let text = source(&dir).unwrap_or_else(|what| {
        let msg = format!(
            "firmware-a53 build: {what}\n  render it with run.sh, or by hand at the repository root:\n  \
             cargo run --release --example firmware_recording -- {} 10 640x480",
            dir.display()
        );
        format!("compile_error!({msg:?});\n")
    });
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("set by cargo")).join("recording.rs");
    if std::fs::read_to_string(&out).ok().as_deref() == Some(text.as_str()) {
        return;
    }
    if let Err(e) = std::fs::write(&out, text) {
        eprintln!("firmware-a53 build: {}: {e}", out.display());
        std::process::exit(1);
    }
}
