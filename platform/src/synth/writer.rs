//! Writing a synthetic sequence as a TUM RGB-D folder:
//!
//! ```text
//! DIR/rgb/STAMP.png      8-bit RGB
//! DIR/depth/STAMP.png    16-bit gray, metres * depth_factor (5000), 0 = no depth
//! DIR/mask/STAMP.png     8-bit gray, 255 where a moving object is seen
//! DIR/rgb.txt, depth.txt, mask.txt      TUM lists (`timestamp filename`)
//! DIR/groundtruth.txt    camera-to-world poses at the frames' stamps (TUM format)
//! DIR/camera.txt         intrinsics and depth factor (read by every dataset command)
//! DIR/scene.toml         the scene the sequence was made from
//! ```
//!
//! Frames are rendered and encoded by a few threads, each taking the next frame number; the
//! files do not depend on how many threads there are.
//!
//! The output folder must be empty (or missing): a new sequence is not mixed with the images of
//! an older one. With [`SynthOptions::force`], the files `slam synth` writes ([`SEQUENCE_FILES`]
//! and the `.png` files of [`IMAGE_FOLDERS`]) are deleted first, and nothing else. Every file is
//! written whole or not at all ([`crate::output`]); the lists, ground truth, camera and scene
//! files are renamed into place together once every frame is written, and a run that fails
//! removes the images it wrote, so a failed run leaves no sequence behind.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};

use crate::dataset::camera::CAMERA_FILE_NAME;
use crate::error::{Error, Result, Warning};
use crate::image::write_png;
use crate::output::Staged;
use crate::synth::preview::{contact_sheet, preview_frames, Tile};
use crate::synth::synthesizer::{FrameImages, Scratch, Synthesizer};
use crate::trajectory::{StampedPose, Trajectory};

/// What to write.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    /// Number of frames.
    pub frames: usize,
    /// Output folder (created when missing).
    pub out: PathBuf,
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Where to write the contact sheet, if anywhere.
    pub preview: Option<PathBuf>,
    /// Write into a folder that is not empty, after deleting the files an earlier `slam synth`
    /// wrote there (`--force`).
    pub force: bool,
}

/// The files `slam synth` writes at the top of its folder.
pub const SEQUENCE_FILES: [&str; 6] = [
    "rgb.txt",
    "depth.txt",
    "mask.txt",
    "groundtruth.txt",
    CAMERA_FILE_NAME,
    "scene.toml",
];

/// The folders of `slam synth`'s images.
pub const IMAGE_FOLDERS: [&str; 3] = ["rgb", "depth", "mask"];

/// Deletes what `slam synth` writes in `dir`: [`SEQUENCE_FILES`], the `.png` files of
/// [`IMAGE_FOLDERS`], and those folders when that empties them.
fn clear_sequence(dir: &Path) -> Result<()> {
    for name in SEQUENCE_FILES {
        let p = dir.join(name);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    for sub in IMAGE_FOLDERS {
        let d = dir.join(sub);
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "png") && p.is_file() {
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
        // Kept when something else is in it.
        let _ = std::fs::remove_dir(&d);
    }
    Ok(())
}

/// Checks the output folder before any rendering: creates it, refuses one that is not empty
/// unless `force` (which clears the earlier sequence, [`clear_sequence`]).
fn prepare_folder(dir: &Path, force: bool) -> Result<crate::output::Created> {
    let created = crate::output::prepare_dir(dir, "--out", &SEQUENCE_FILES)?;
    let mut entries: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if entries.is_empty() {
        return Ok(created);
    }
    if force {
        return clear_sequence(dir).map(|()| created);
    }
    entries.sort();
    let shown: Vec<&str> = entries.iter().take(3).map(String::as_str).collect();
    Err(Error::invalid(
        dir,
        format!(
            "--out: the folder is not empty ({} entries: {}{}); give a new or empty folder, or \
             --force to delete the images and lists an earlier slam synth wrote there",
            entries.len(),
            shown.join(", "),
            if entries.len() > shown.len() {
                ", ..."
            } else {
                ""
            }
        ),
    ))
}

/// What was written.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// Frames written.
    pub frames: usize,
    /// Seconds spent rendering and writing.
    pub seconds: f64,
    /// Fraction of depth pixels that hold a depth, over all frames.
    pub depth_valid: f64,
    /// Fraction of pixels marked as moving, over all frames.
    pub dynamic: f64,
    /// Warnings from setting up the scene.
    pub warnings: Vec<Warning>,
}

fn frame_name(stamp: f64) -> String {
    format!("{stamp:.6}.png")
}

fn write_frame(dir: &Path, stamp: f64, f: &FrameImages) -> Result<()> {
    let name = frame_name(stamp);
    write_png(
        &dir.join("rgb").join(&name),
        f.width,
        f.height,
        png::ColorType::Rgb,
        false,
        &f.rgb,
    )?;
    let be: Vec<u8> = f.depth.iter().flat_map(|d| d.to_be_bytes()).collect();
    write_png(
        &dir.join("depth").join(&name),
        f.width,
        f.height,
        png::ColorType::Grayscale,
        true,
        &be,
    )?;
    write_png(
        &dir.join("mask").join(&name),
        f.width,
        f.height,
        png::ColorType::Grayscale,
        false,
        &f.mask,
    )
}

fn list(what: &str, synth: &Synthesizer, frames: usize, folder: &str) -> String {
    let mut s = String::new();
    let name = synth
        .scene
        .file
        .name
        .clone()
        .unwrap_or_else(|| "scene".into());
    let _ = writeln!(s, "# {what}");
    let _ = writeln!(
        s,
        "# synthetic sequence '{name}' (slam synth, seed {})",
        synth.seed
    );
    let _ = writeln!(s, "# timestamp filename");
    for i in 0..frames {
        let t = synth.stamp(i);
        let _ = writeln!(s, "{t:.6} {folder}/{}", frame_name(t));
    }
    s
}

/// Renders `options.frames` frames of `synth` into `options.out`; `progress` is called with the
/// number of frames done after each frame (from the calling thread).
///
/// The folder is created when missing and must be empty unless `options.force`; a failure
/// leaves none of the sequence's files (see the module documentation).
pub fn write_sequence(
    synth: &Synthesizer,
    options: &SynthOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<SynthSummary> {
    let dir = &options.out;
    if options.frames == 0 {
        return Err(Error::data("--frames 0: expected an integer of at least 1"));
    }
    let preview_folders = crate::output::prepare_optional(options.preview.as_deref(), "--preview")?;
    let folders = prepare_folder(dir, options.force)?;
    let result = write_files(synth, options, progress);
    if result.is_err() {
        // No half sequence: the images this run wrote go too (the folder was empty), and the
        // folders created for it when they are empty.
        let _ = clear_sequence(dir);
    } else {
        folders.keep();
        preview_folders.keep();
    }
    result
}

fn write_files(
    synth: &Synthesizer,
    options: &SynthOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<SynthSummary> {
    let dir = &options.out;
    for sub in IMAGE_FOLDERS {
        let p = dir.join(sub);
        std::fs::create_dir_all(&p).map_err(|e| Error::io(&p, e))?;
    }
    let start = std::time::Instant::now();
    let mut warnings = synth.warnings.clone();
    warnings.extend(synth.trajectory_warnings(options.frames));

    let wanted = if options.preview.is_some() {
        preview_frames(options.frames)
    } else {
        Vec::new()
    };
    let tiles: Mutex<Vec<(usize, Tile)>> = Mutex::new(Vec::new());
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    let (tx, rx) = mpsc::channel::<(u64, u64)>();
    let threads = options.threads.clamp(1, 64).min(options.frames);
    let (valid, dynamic) = std::thread::scope(|s| {
        for _ in 0..threads {
            let tx = tx.clone();
            let (next, stop, first_error, tiles, wanted) =
                (&next, &stop, &first_error, &tiles, &wanted);
            s.spawn(move || {
                let mut scratch = Scratch::default();
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= options.frames {
                        break;
                    }
                    let f = synth.frame(i, &mut scratch);
                    if wanted.contains(&i) {
                        let tile = Tile::of(&f, &synth.scene.file.depth);
                        tiles
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .push((i, tile));
                    }
                    if let Err(e) = write_frame(dir, synth.stamp(i), &f) {
                        stop.store(true, Ordering::Relaxed);
                        first_error
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .get_or_insert(e);
                        break;
                    }
                    let valid = f.depth.iter().filter(|&&d| d > 0).count() as u64;
                    let dynamic = f.mask.iter().filter(|&&m| m > 0).count() as u64;
                    let _ = tx.send((valid, dynamic));
                }
            });
        }
        drop(tx);
        let mut done = 0;
        let (mut valid, mut dynamic) = (0u64, 0u64);
        for (v, d) in rx {
            done += 1;
            valid += v;
            dynamic += d;
            progress(done);
        }
        (valid, dynamic)
    });
    if let Some(e) = first_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let frames = options.frames;

    let mut staged = Staged::new();
    let mut write = |name: &str, text: String| staged.write(&dir.join(name), text.as_bytes());
    write("rgb.txt", list("color images", synth, frames, "rgb"))?;
    write("depth.txt", list("depth maps", synth, frames, "depth"))?;
    write(
        "mask.txt",
        list(
            "masks of moving objects (255 = moving)",
            synth,
            frames,
            "mask",
        ),
    )?;
    let gt = Trajectory::from_poses(
        (0..frames)
            .map(|i| StampedPose {
                stamp: synth.stamp(i),
                pose: synth.pose(i),
            })
            .collect(),
    );
    write("groundtruth.txt", gt.to_tum_string())?;
    write(CAMERA_FILE_NAME, synth.camera.to_file_string())?;
    let c = &synth.camera;
    write(
        "scene.toml",
        format!(
            "# The scene of this sequence, as given to slam synth (seed {}, image {}x{}).\n{}",
            synth.seed, c.width, c.height, synth.scene.text
        ),
    )?;
    if let Some(p) = &options.preview {
        let mut t = tiles.into_inner().unwrap_or_else(|p| p.into_inner());
        t.sort_by_key(|(i, _)| *i);
        let tiles: Vec<Tile> = t.into_iter().map(|(_, t)| t).collect();
        contact_sheet(&tiles, synth.world.has_dynamic(), p)?;
    }
    staged.commit()?;
    let seconds = start.elapsed().as_secs_f64();
    let pixels = (frames * c.width as usize * c.height as usize) as f64;
    Ok(SynthSummary {
        frames,
        seconds,
        depth_valid: valid as f64 / pixels,
        dynamic: dynamic as f64 / pixels,
        warnings,
    })
}
