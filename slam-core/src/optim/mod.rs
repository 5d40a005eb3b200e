//! Optimisation over several keyframes: [`bundle`], a fixed-capacity sliding-window local
//! bundle adjuster for RGB-D keyframes (Levenberg-Marquardt with the points marginalised by the
//! Schur complement, Huber or credibility weights, no heap).

pub mod bundle;

pub use bundle::{
    BundleConfig, BundleReport, CredibilityConfig, LocalBundle, Observation, Termination, Weights,
};
