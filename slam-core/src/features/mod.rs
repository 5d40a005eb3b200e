//! Keypoints: FAST-9 corners, their orientation, the Shi-Tomasi score, grid spreading and
//! extraction over every pyramid level.

pub mod brief;
pub mod extractor;
pub mod fast;
pub mod grid;
pub mod orientation;
pub mod shi_tomasi;
pub mod smoke;

pub use extractor::{ExtractStats, Extractor};

use fixed::types::{I16F16, I4F12};

use crate::checksum::Fnv1a;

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

/// FNV-1a checksum over `(x, y, level, score, angle)` of every keypoint, in order, each field
/// as its little-endian bits. Host and firmware compare results with it.
pub fn keypoint_checksum(keypoints: &[Keypoint]) -> u32 {
    let mut h = Fnv1a::new();
    for k in keypoints {
        h.write(&k.x.to_bits().to_le_bytes());
        h.write(&k.y.to_bits().to_le_bytes());
        h.write(&[k.level, k.score]);
        h.write(&k.angle.to_bits().to_le_bytes());
    }
    h.finish()
}
