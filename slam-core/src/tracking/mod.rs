//! Tracking: the culling steps applied to tracked points (and, to come, keyframes and the
//! tracker state machine).

pub mod cull;
pub mod keyframe;
pub mod tracker;
