//! Facade crate of the workspace: re-exports the no_std core and the host platform so that the
//! top-level `examples/`, `tests/` and `benches/` can reach both under one name.
//!
//! - [`slam_core`]: the `#![no_std]`, heap-free SLAM core (images, features, tracking, maps).
//! - [`platform`]: the std host side (datasets, evaluation, synthetic sequences, the `slam` tool).

pub use platform;
pub use slam_core;
