//! Command-line pieces shared by the `slam` subcommands: choosing a dataset folder and camera,
//! and printing warnings.

use std::path::PathBuf;

use clap::Args;

use crate::dataset::camera::Camera;
use crate::dataset::{Dataset, Layout};
use crate::error::{Error, Result, Warning};

/// The dataset folder of a command: `DIR`, `--dataset DIR` (layout detected) or `--tum DIR`
/// (read as TUM RGB-D), with an optional `--camera` override.
#[derive(Debug, Clone, Args)]
pub struct DatasetArgs {
    /// Dataset folder (TUM RGB-D, KITTI odometry or 7-Scenes; the layout is detected).
    #[arg(value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Dataset folder, as an option (same as the positional DIR).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["dir", "tum"])]
    pub dataset: Option<PathBuf>,
    /// TUM RGB-D folder (read as TUM whatever else it holds).
    #[arg(long, value_name = "DIR", conflicts_with = "dir")]
    pub tum: Option<PathBuf>,
    /// Camera: a preset (fr1, fr2, fr3, ros-default) or a camera file; default: the folder's
    /// camera.txt, else the dataset's own calibration.
    #[arg(long, value_name = "PRESET|FILE")]
    pub camera: Option<String>,
}

impl DatasetArgs {
    /// Opens the chosen folder and applies `--camera`.
    pub fn open(&self) -> Result<Dataset> {
        let dataset = match (&self.tum, self.dataset.as_ref().or(self.dir.as_ref())) {
            (Some(dir), _) => Dataset::open_as(dir, Layout::Tum)?,
            (None, Some(dir)) => Dataset::open(dir)?,
            (None, None) => {
                return Err(Error::data(
                    "no dataset folder given: pass DIR, --dataset DIR or --tum DIR",
                ))
            }
        };
        Ok(match &self.camera {
            None => dataset,
            Some(spec) => {
                let mut camera = Camera::from_preset_or_file(spec)?;
                if Camera::preset(spec).is_some() {
                    // Presets carry TUM's factor; keep the dataset's own depth scale.
                    camera.depth_factor = dataset.camera.depth_factor;
                }
                dataset.with_camera(camera, format!("--camera {spec}"))
            }
        })
    }
}

/// Prints warnings to stderr, at most `limit` of them and a count of the rest.
pub fn print_warnings(warnings: &[Warning], limit: usize) {
    for w in warnings.iter().take(limit) {
        eprintln!("warning: {w}");
    }
    if warnings.len() > limit {
        eprintln!("warning: ... and {} more warnings", warnings.len() - limit);
    }
}
