//! An OTB/TLP sequence folder: `img/` of JPEG or PNG frames in name order, with
//! `groundtruth_rect.txt` beside it.
//!
//! When every frame's name (without extension) is a number, frame `k` is the file numbered
//! `first + k`, and a number missing between the first and the last is a missing frame (an
//! entry without a file). Otherwise the frames are the files in name order.

use std::path::{Path, PathBuf};

use slam_core::object::ObjectBox;

use crate::error::{Error, Result};
use crate::object::rects::read_rects;

/// The ground-truth file's name.
pub const GROUNDTRUTH: &str = "groundtruth_rect.txt";

/// A sequence folder.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder.
    pub dir: PathBuf,
    /// One entry a frame: its file, or `None` for a frame missing from the numbering.
    pub frames: Vec<Option<PathBuf>>,
    /// The ground truth, when `groundtruth_rect.txt` is there: one entry a row.
    pub groundtruth: Option<Vec<Option<ObjectBox>>>,
}

fn is_frame(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
}

impl Sequence {
    /// Opens `dir`: lists `dir/img/` and reads `dir/groundtruth_rect.txt` when present.
    pub fn open(dir: &Path) -> Result<Self> {
        let img = dir.join("img");
        let entries = std::fs::read_dir(&img).map_err(|e| Error::io(&img, e))?;
        let mut files = Vec::new();
        for e in entries {
            let e = e.map_err(|e| Error::io(&img, e))?;
            let p = e.path();
            if p.is_file() && is_frame(&p) {
                files.push(p);
            }
        }
        if files.is_empty() {
            return Err(Error::invalid(
                &img,
                "no frames (expected .jpg, .jpeg or .png files)",
            ));
        }
        files.sort();
        let numbers: Option<Vec<u64>> = files
            .iter()
            .map(|p| p.file_stem()?.to_str()?.parse::<u64>().ok())
            .collect();
        let frames = match numbers {
            Some(nums) => {
                let (first, last) = (
                    nums.iter().copied().min().unwrap_or(0),
                    nums.iter().copied().max().unwrap_or(0),
                );
                let len = usize::try_from(last - first + 1)
                    .map_err(|_| Error::invalid(&img, "frame numbers too far apart"))?;
                if len > 10 * files.len() + 1000 {
                    return Err(Error::invalid(
                        &img,
                        format!("frame numbers {first} to {last} for {} files: expected consecutive numbers", files.len()),
                    ));
                }
                let mut frames = vec![None; len];
                for (n, p) in nums.iter().zip(&files) {
                    let k = usize::try_from(n - first).unwrap_or(usize::MAX);
                    match frames.get_mut(k) {
                        Some(slot @ None) => *slot = Some(p.clone()),
                        _ => {
                            return Err(Error::invalid(
                                p,
                                format!("frame number {n} appears twice in {}", img.display()),
                            ))
                        }
                    }
                }
                frames
            }
            None => files.into_iter().map(Some).collect(),
        };
        let gt = dir.join(GROUNDTRUTH);
        let groundtruth = if gt.is_file() {
            Some(read_rects(&gt)?)
        } else {
            None
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            frames,
            groundtruth,
        })
    }

    /// The frame numbers missing from the numbering (positions from 0).
    pub fn missing(&self) -> Vec<usize> {
        self.frames
            .iter()
            .enumerate()
            .filter(|(_, f)| f.is_none())
            .map(|(i, _)| i)
            .collect()
    }
}
