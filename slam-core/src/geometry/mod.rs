//! Geometry: image points, small linear algebra and robust estimators.

pub mod camera;
pub mod essential;
pub mod fundamental;
pub mod homography;
pub mod linalg;
pub mod p3p;
pub mod pnp;
pub mod point;
pub mod random;
pub mod ransac;
pub mod se3;
pub mod triangulate;

pub use homography::{ransac_homography, Homography, RansacConfig};
pub use point::Point2;
