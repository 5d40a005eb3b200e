//! # slam-core
//!
//! The `#![no_std]`, heap-free core of a visual SLAM library for low-power robot boards. Every
//! buffer is either bounded at compile time (a named capacity constant) or carved out of storage
//! that the caller owns, for example a `static` on firmware. Nothing here allocates, panics on
//! input or depends on the host: the same code runs on x86 and on Cortex-M/Cortex-A targets and
//! gives bit-identical integer results on all of them.
//!
//! ## Tracking in a dozen lines
//!
//! A firmware makes one [`TrackerResources`] (a `static`: every buffer, nothing on the heap),
//! one [`Tracker`] over it, and feeds it frames from its [`sensor::FrameSource`]; each frame
//! gives a [`FrameOutput`] with the pose, or none when tracking is lost. This is the embedded
//! profile ([`tracking::embedded`]: 320x240 frames read in place, 200 points):
//!
//! ```no_run
//! use slam_core::sensor::{memory::MemorySource, LendingFrameSource, NoClock};
//! use slam_core::tracking::embedded::{embedded_config, EmbeddedResources, EmbeddedTracker};
//! use slam_core::PinholeCamera;
//! # fn recording() -> &'static [u8] { &[] }
//! # fn resources() -> &'static mut EmbeddedResources {
//! #     Box::leak(Box::new(EmbeddedResources::new()))
//! # }
//!
//! // On firmware: `static mut RESOURCES: EmbeddedResources = EmbeddedResources::new();`,
//! // handed out once as `&'static mut` (cortex-m-rt's `#[entry]` does that for its statics).
//! let resources: &'static mut EmbeddedResources = resources();
//! let camera = PinholeCamera::new(262.5, 262.5, 159.5, 119.5);
//! let mut tracker = EmbeddedTracker::new(resources, embedded_config(), camera)?;
//! let mut frames = MemorySource::new(recording()).map_err(|_| slam_core::Error::SizeMismatch)?;
//! while let Ok(Some((info, frame))) = frames.lend_frame() {
//!     let out = tracker.process(frame, &mut NoClock)?;
//!     match out.world_from_camera {
//!         Some(pose) => { /* frame info.sequence: the camera is at pose.translation */ }
//!         None => { /* lost (out.state): no pose this frame, never a made-up one */ }
//!     }
//! }
//! # Ok::<(), slam_core::Error>(())
//! ```
//!
//! On a host the tracker copies frames instead ([`image::Copied`], the default) and its
//! resources hold a `Vec` of pixel storage in a `Box` ([`TrackerResources::with_pixels`]).
//!
//! ## Layers
//!
//! A frame flows top to bottom; each layer only uses the layers listed before it.
//!
//! 1. [`image`]: checked grayscale and depth views ([`ImageView`], [`DepthView`]), the
//!    [`Frame`] that pairs them, and the fixed-point image [`image::Pyramid`], which copies
//!    level 0 or reads it in place ([`image::Copied`], [`image::InPlace`]).
//! 2. [`features`]: integer FAST-9 corners with OpenCV's score and 3x3 non-maximum suppression
//!    ([`features::fast`]), intensity-centroid orientation ([`features::orientation`]), the
//!    Shi-Tomasi score ([`features::shi_tomasi`]), grid spreading with a feature cap
//!    ([`features::grid`]), extraction over every pyramid level ([`features::extractor`]),
//!    rotated BRIEF ([`features::brief`]) and descriptor matching ([`features::matcher`]).
//! 3. [`flow`]: pyramidal Lucas-Kanade in fixed point with a forward-backward check
//!    ([`flow::lk`]).
//! 4. [`tracking`]: the RGB-D tracker. Its state machine ([`tracking::tracker`]) runs the
//!    stages of an ordinary frame over a correspondence set (predict, flow, cull by
//!    orientation, gate, solve the pose), makes keyframes ([`tracking::keyframe`]) and
//!    relocalises when lost ([`tracking::relocalise`]). Without depth
//!    ([`tracking::MonocularConfig`]) the same tracker initialises from two views and
//!    triangulates its points ([`tracking::monocular`]).
//! 5. [`map`]: the occupancy octree ([`map::Octree`]) in a node pool the caller owns, with ray
//!    and depth-image insertion, queries and OctoMap's `.bt` node stream.
//!
//! Beside them:
//!
//! - [`geometry`]: what the layers compute with: pixels ([`geometry::Point2`]), the pinhole
//!   camera and lens distortion, SE(3) poses, the seeded generator of the RANSAC estimators,
//!   and the estimators themselves: homography, fundamental and essential matrix, two-view
//!   triangulation, P3P and PnP RANSAC with robust refinement.
//! - [`sensor`]: the hardware boundary, where frames come in: the [`sensor::FrameSource`]
//!   trait that a board port implements (and [`sensor::LendingFrameSource`] for frames lent in
//!   place), the board's [`sensor::Clock`], an in-memory source over recorded frames
//!   ([`sensor::memory`]) and an `embedded-hal` 1.0 driver for the ArduCAM Mini 2MP camera
//!   ([`sensor::arducam`]). It uses only [`image`].
//! - [`optim`]: local bundle adjustment over a window of keyframes ([`optim::LocalBundle`]:
//!   fixed capacity, Schur complement, Huber or credibility weights). It uses only [`geometry`].
//! - [`config`]: the parameters of the lower layers, each with its default and unit
//!   ([`TrackerConfig`] gathers the tracker's).
//!
//! Errors are values ([`Error`]); nothing in this crate panics on data it is given.
//!
//! ## Features
//!
//! - `defmt`: implements `defmt::Format` for every public type so that firmware can log them
//!   (`tests/defmt_coverage.rs` and the cross build with the feature check that none is left out).
//! - `conformance`: the harness that compares builds bit for bit (module `conformance`: checksums,
//!   the per-frame report, the smoke run and the synthetic test image). Not needed to track.
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod arch;
pub mod backend;
pub mod config;
#[cfg(any(test, feature = "conformance"))]
pub mod conformance;
pub mod error;
pub mod features;
pub mod flow;
pub mod geometry;
pub mod image;
pub mod map;
pub mod object;
pub mod optim;
pub mod sensor;
pub mod tracking;

#[cfg(feature = "defmt")]
mod defmt_impls;

pub use error::Error;
pub use geometry::camera::PinholeCamera;
pub use geometry::se3::Pose;
pub use geometry::Point2;
pub use image::{Copied, DepthView, Frame, ImageView, InPlace};
pub use map::Octree;
pub use sensor::{Clock, FrameSource, LendingFrameSource, NoClock};
pub use tracking::{FrameOutput, Tracker, TrackerConfig, TrackerResources, TrackingState};
