//! TUM RGB-D folders: `rgb.txt`, optional `depth.txt` (associated to the colour images as
//! `associate.py` does, within 0.02 s) and optional `groundtruth.txt`, read with the rules of
//! [`crate::dataset::list`] (`rgb.txt` and `depth.txt` as frame lists: `timestamp filename`
//! lines in time order).
//!
//! The camera is the one given (`--camera`), else the folder's `camera.txt` when present, else
//! the `fr1`/`fr2`/`fr3` preset when the folder name or the list's comments name the sequence
//! (`freiburg1_xyz`, `tum_fr3_...`), else `ros-default`, with a warning.

use std::path::Path;

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::dataset::camera::{Camera, TUM_DEPTH_FACTOR};
use crate::dataset::list::{read_frame_list, FileList};
use crate::dataset::{choose_camera, Dataset, FrameRef, Layout};
use crate::error::{Error, Result, Warning};
use crate::trajectory::Trajectory;

/// Opens a TUM RGB-D folder; `camera` (`--camera`: a preset name or a camera file) is used
/// instead of the folder's own (see [`Dataset::open_with`]).
pub fn open(dir: &Path, camera: Option<&str>) -> Result<Dataset> {
    let rgb_path = dir.join("rgb.txt");
    let rgb = read_frame_list(&rgb_path)?;
    let mut warnings = rgb.warnings.clone();
    if rgb.entries.is_empty() {
        return Err(Error::invalid(
            &rgb_path,
            "no image listed (expected lines `timestamp filename`)",
        ));
    }

    let depth_path = dir.join("depth.txt");
    let depth = if depth_path.is_file() {
        let d = read_frame_list(&depth_path)?;
        warnings.extend(d.warnings.iter().cloned());
        Some(d)
    } else {
        None
    };

    let frames = frames_from_lists(dir, &rgb, depth.as_ref());

    let gt_path = dir.join("groundtruth.txt");
    let ground_truth = if gt_path.is_file() {
        let (t, w) = Trajectory::read_tum_with_warnings(&gt_path)?;
        warnings.extend(w);
        t
    } else {
        Trajectory::default()
    };

    let (camera, camera_source) = choose_camera(
        dir,
        camera,
        TUM_DEPTH_FACTOR,
        &mut warnings,
        |warnings| {
            Ok(match guess_preset(dir, &rgb) {
                Some(name) => (
                    Camera::preset(name).expect("known preset"),
                    format!("preset {name} (from the sequence name)"),
                ),
                None => {
                    warnings.push(Warning::file(
                        dir,
                        "no camera.txt and no freiburg1/2/3 in the sequence name: using the ros-default camera (pass --camera to choose)",
                    ));
                    (
                        Camera::preset("ros-default").expect("known preset"),
                        "preset ros-default (fallback)".to_string(),
                    )
                }
            })
        },
    )?;

    Ok(Dataset {
        layout: Layout::Tum,
        root: dir.to_path_buf(),
        camera,
        camera_source,
        frames,
        ground_truth,
        depth_invalid: None,
        warnings,
    })
}

/// The frames of a TUM folder `dir` from its parsed `rgb.txt` and `depth.txt`: one a colour
/// image, in time order, each with the depth image associated to it (as `associate.py` does,
/// within 0.02 s) when there is one. File names are joined to `dir`, not looked at.
pub fn frames_from_lists(dir: &Path, rgb: &FileList, depth: Option<&FileList>) -> Vec<FrameRef> {
    let (rgb_path, depth_path) = (dir.join("rgb.txt"), dir.join("depth.txt"));
    // A data line has a timestamp and at least one more field (`parse_file_list`).
    let file = |fields: &[String]| dir.join(fields.first().map_or("", String::as_str));
    let mut frames: Vec<FrameRef> = rgb
        .entries
        .iter()
        .map(|e| FrameRef {
            stamp: e.stamp,
            image: file(&e.fields),
            depth: None,
            listed: Some((rgb_path.clone(), e.line)),
            depth_listed: None,
        })
        .collect();
    if let Some(d) = depth {
        for (i, j) in associate(&rgb.stamps(), &d.stamps(), 0.0, DEFAULT_MAX_DIFFERENCE) {
            if let (Some(f), Some(e)) = (frames.get_mut(i), d.entries.get(j)) {
                f.depth = Some(file(&e.fields));
                f.depth_listed = Some((depth_path.clone(), e.line));
            }
        }
    }
    frames.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
    frames
}

/// `fr1`, `fr2` or `fr3` when the folder name or the list's comment lines name the sequence.
fn guess_preset(dir: &Path, rgb: &FileList) -> Option<&'static str> {
    let name = dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_lowercase()))
        .or_else(|| dir.file_name().map(|n| n.to_string_lossy().to_lowercase()))
        .unwrap_or_default();
    let mut texts = vec![name];
    texts.extend(rgb.comments.iter().map(|c| c.to_lowercase()));
    for text in &texts {
        for (key, preset) in [
            ("freiburg1", "fr1"),
            ("freiburg2", "fr2"),
            ("freiburg3", "fr3"),
            ("fr1", "fr1"),
            ("fr2", "fr2"),
            ("fr3", "fr3"),
        ] {
            if text.contains(key) {
                return Some(preset);
            }
        }
    }
    None
}
