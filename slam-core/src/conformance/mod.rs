//! The conformance harness (feature `conformance`): what firmware and host run to prove they
//! compute the same thing, bit for bit, and the deterministic inputs they run it on. It is
//! not part of the tracking API.
//!
//! - [`checksum`]: FNV-1a checksums of keypoints and of a tracker's frame
//!   ([`checksum::FrameChecksums`], [`crate::tracking::Tracker::checksums`]).
//! - [`report`]: the one line per frame that the firmware prints and the host reference
//!   compares ([`report::FrameReport`]).
//! - [`object`]: the same for the object tracker ([`object::ObjectReport`]).
//! - [`backend`]: the back end's lines per keyframe and of the final map
//!   ([`backend::BackendKeyframeReport`], [`backend::MapReport`]).
//! - [`summary`]: the median and largest instruction counts of a run's `summary` line.
//! - [`smoke`]: the detector smoke run on the built-in test image.
//! - [`test_pattern`]: that deterministic synthetic image.
//! - [`arch_check`]: [`crate::arch`]'s instructions against their portable twins, on the
//!   target.

pub mod arch_check;
pub mod backend;
pub mod checksum;
pub mod object;
pub mod report;
pub mod smoke;
pub mod summary;
pub mod test_pattern;

pub use backend::{map_checksum, BackendKeyframeReport, MapKeyframeLine, MapReport};
pub use checksum::{keypoint_checksum, Fnv1a, FrameChecksums};
pub use object::{object_corner_checksum, ObjectReport};
pub use report::FrameReport;
pub use summary::median_max;
