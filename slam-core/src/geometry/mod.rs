//! Geometry: image points and, later, cameras, poses and robust estimators.

pub mod point;

pub use point::Point2;
