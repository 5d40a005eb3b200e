//! Geometry: image points, small linear algebra and robust estimators.

pub mod homography;
pub mod linalg;
pub mod point;

pub use homography::{ransac_homography, Homography, RansacConfig};
pub use point::Point2;
