//! Synthetic RGB-D sequences with exact ground truth, written as TUM RGB-D folders
//! (`slam synth`).
//!
//! A [`scene`] file (TOML; three presets are built in) describes a room, its furniture, posters
//! and moving objects, the camera and the depth sensor; a [`Synthesizer`] sets it up for an image
//! size and a seed. [`render`] ray-casts it analytically along the camera [`trajectory`];
//! [`depth`] turns true depths into Kinect-like measurements; [`writer`] writes `rgb/`, `depth/`,
//! `mask/`, the lists, `groundtruth.txt` and `camera.txt`; [`preview`] draws a contact sheet.
//! The `block` preset ([`block`]) is the object-tracking case instead: a still camera, a
//! textured block moving in front of it, an occluder; it writes an OTB folder.
//! Everything is a function of the scene, the seed and the frame index, so the output does not
//! depend on the number of threads.

pub mod block;
pub mod depth;
pub mod noise;
pub mod preview;
pub mod render;
pub mod scene;
mod synthesizer;
pub mod texture;
pub mod trajectory;
pub mod writer;

/// Largest image side `slam synth` renders, pixels: the tracker's
/// [`slam_core::config::MAX_IMAGE_DIM`], so that every sequence it writes can be run.
pub const MAX_SIDE: u32 = slam_core::config::MAX_IMAGE_DIM as u32;

pub use synthesizer::{intrinsics, FrameImages, Scratch, Synthesizer};
pub use writer::{write_sequence, SynthOptions, SynthSummary};
