//! Optical flow: pyramidal Lucas-Kanade in fixed point.

pub mod lk;

pub use lk::{track_point, track_points, TrackStatus, TrackedPoint};
