//! Keypoints: FAST-9 corners, their orientation, the Shi-Tomasi score, grid spreading and
//! extraction over every pyramid level.

pub mod brief;
pub mod extractor;
pub mod fast;
pub mod grid;
pub mod matcher;
pub mod orientation;
pub mod shi_tomasi;

pub use extractor::{ExtractStats, Extractor};

use fixed::types::{I16F16, I4F12};

/// An oriented keypoint in level-0 pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Keypoint {
    /// Column in level-0 pixels (pixel centres at integers).
    pub x: I16F16,
    /// Row in level-0 pixels.
    pub y: I16F16,
    /// Intensity-centroid angle in radians, `(-pi, pi]`, from +x towards +y.
    pub angle: I4F12,
    /// Pyramid level the corner was found on.
    pub level: u8,
    /// FAST score on that level.
    pub score: u8,
}

/// A fixed-capacity keypoint list.
pub type KeypointBuffer<const N: usize> = heapless::Vec<Keypoint, N>;
