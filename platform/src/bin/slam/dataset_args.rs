//! The dataset folder of a command (`DIR`, `--dataset DIR` or `--tum DIR`) and its `--camera`,
//! shared by `slam info`, `slam run` and `slam map`.

use std::path::PathBuf;

use clap::Args;

use platform::dataset::{Dataset, Layout, OpenOptions};
use platform::error::{Error, Result};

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
    /// Opens the chosen folder with `--camera` (see [`Dataset::open_with`]).
    pub fn open(&self) -> Result<Dataset> {
        let (dir, layout) = match (&self.tum, self.dataset.as_ref().or(self.dir.as_ref())) {
            (Some(dir), _) => (dir, Some(Layout::Tum)),
            (None, Some(dir)) => (dir, None),
            (None, None) => {
                return Err(Error::data(
                    "no dataset folder given: pass DIR, --dataset DIR or --tum DIR",
                ))
            }
        };
        let options = OpenOptions {
            layout,
            camera: self.camera.clone(),
        };
        Dataset::open_with(dir, &options)
    }
}
