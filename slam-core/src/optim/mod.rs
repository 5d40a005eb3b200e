//! Optimisation over several keyframes: [`bundle`], a fixed-capacity sliding-window local
//! bundle adjuster for RGB-D keyframes (Levenberg-Marquardt with the points marginalised by the
//! Schur complement, Huber or credibility weights, no heap), and [`pose_graph`], a
//! fixed-capacity SE(3) pose graph for loop closure.

pub mod bundle;
pub mod pose_graph;

pub use bundle::{
    BundleConfig, BundleReport, CredibilityConfig, LocalBundle, Observation, Termination, Weights,
};
