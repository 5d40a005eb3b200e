//! Host platform crate (std): everything that touches files, the terminal or the heap.
//!
//! - [`backend`]: the core's back end on the host (`slam run --backend`): the keyframe map's
//!   storage and the refined trajectory.
//! - [`dataset`]: TUM RGB-D, KITTI odometry and 7-Scenes folders, with a lazy frame iterator,
//!   TUM list parsing and `associate.py`-exact association, cameras.
//! - [`image`]: PNG/JPEG decoding to 8-bit gray (OpenCV's BT.601 luma) and depth in metres.
//! - [`trajectory`]: TUM trajectory files in and out.
//! - [`eval`]: ATE (Horn/Umeyama, SE(3) or Sim(3)) and RPE as the TUM benchmark defines them,
//!   drift per distance over KITTI segments, RPD over consecutive poses (AGH Eq. 10),
//!   consecutive-pose increments with jumps, gaps and pose jumps (AirSim study), and the frame
//!   latency and stage shares of a `slam run` stats.csv (FPL, AGH Eq. 12).
//! - [`export`]: the SVG plot of an evaluation (`slam eval --plot`), OctoMap `.bt` files and
//!   PLY clouds (`slam map`).
//! - [`mapping`]: `slam map`, the occupancy octree and dense cloud of a dataset; [`cloud`]:
//!   the dense cloud and its voxel filter.
//! - [`output`]: output files written whole or not at all (temporary name, then rename), and
//!   output paths checked before the work.
//! - [`object`]: object tracking on OTB/TLP sequences (`slam track-object`): box files, the
//!   OTB metrics, the run of the core's object tracker.
//! - [`pose`]: the core's poses as host isometries and back.
//! - [`profile`]: the tracker profiles of `slam run --profile` (the host's full tracker, or the
//!   firmware's embedded one on frames scaled to 320x240).
//! - [`synth`]: synthetic TUM RGB-D sequences with exact ground truth (`slam synth`).
//!
//! Errors ([`Error`]) name the file, the line and what was expected; problems that can be worked
//! around are returned as [`Warning`]s.
#![deny(missing_docs)]

pub mod backend;
pub mod cloud;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod export;
pub mod image;
pub mod mapping;
pub mod object;
pub mod output;
pub mod pose;
pub mod profile;
pub mod rejection;
pub mod run;
pub mod sweep;
pub mod synth;
pub mod trajectory;

pub use error::{Error, Result, Warning};
