//! Optimisation over several keyframes, in fixed-capacity storage (no heap):
//!
//! - [`bundle`]: the sliding-window local bundle adjuster for RGB-D keyframes
//!   (Levenberg-Marquardt with the points marginalised by the Schur complement, Huber or the
//!   AGH study's credibility weights);
//! - [`pose_graph`]: the SE(3) pose graph of loop closure (Levenberg-Marquardt, block-Jacobi
//!   preconditioned conjugate gradients).

pub mod bundle;
#[cfg(test)]
mod dense;
pub mod pose_graph;

pub use bundle::{
    BundleConfig, BundleReport, CredibilityConfig, LocalBundle, Observation, Termination, Weights,
};
