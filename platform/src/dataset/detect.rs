//! Telling a dataset folder's layout from the files in it.

use std::path::Path;

use crate::error::{Error, Result};

/// The dataset layouts the crate reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Layout {
    /// TUM RGB-D: `rgb.txt`, optional `depth.txt` and `groundtruth.txt`.
    Tum,
    /// KITTI odometry: `image_0/`, `times.txt`, `calib.txt`, poses.
    Kitti,
    /// 7-Scenes / 3DMatch: `frame-XXXXXX.color.png|jpg`, `.depth.png`, `.pose.txt`.
    SevenScenes,
}

/// Detects the layout of `dir`: `rgb.txt` means TUM, `image_0/` with `times.txt` means KITTI,
/// `frame-*.color.png|jpg` files mean 7-Scenes.
pub fn detect_layout(dir: &Path) -> Result<Layout> {
    if !dir.is_dir() {
        return Err(Error::invalid(
            dir,
            "not a folder (expected a dataset folder)",
        ));
    }
    if dir.join("rgb.txt").is_file() {
        return Ok(Layout::Tum);
    }
    if dir.join("image_0").is_dir() && dir.join("times.txt").is_file() {
        return Ok(Layout::Kitti);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut seq_dirs = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if crate::dataset::sevenscenes::parse_color_name(&name).is_some() {
            return Ok(Layout::SevenScenes);
        }
        if name.starts_with("seq-") && entry.path().is_dir() {
            seq_dirs.push(name.to_string());
        }
    }
    let hint = if seq_dirs.is_empty() {
        String::new()
    } else {
        seq_dirs.sort();
        format!(
            " (7-Scenes sequences are in sub-folders: open one of {})",
            seq_dirs.join(", ")
        )
    };
    Err(Error::invalid(
        dir,
        format!(
            "no dataset found: expected rgb.txt (TUM RGB-D), image_0/ with times.txt (KITTI) or \
             frame-XXXXXX.color.png|jpg files (7-Scenes){hint}"
        ),
    ))
}
