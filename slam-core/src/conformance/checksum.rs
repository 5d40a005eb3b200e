//! FNV-1a checksums over results, so that two builds (host and firmware) can be compared with
//! one number: of keypoints, and of a tracker's frame ([`FrameChecksums`]).

use crate::features::Keypoint;
use crate::image::FrameAccess;
use crate::tracking::Tracker;

/// An FNV-1a 32-bit hasher.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Fnv1a(u32);

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a {
    /// FNV-1a offset basis.
    pub const fn new() -> Self {
        Self(0x811C_9DC5)
    }

    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u32::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0193);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u32 {
        self.0
    }
}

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

/// FNV-1a checksums of the integer results of a tracker's last frame, so that two builds
/// (firmware and host) can be compared bit for bit without printing every value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameChecksums {
    /// Every pixel of every level of the frame's pyramid, row by row.
    pub pyramid: u32,
    /// The keypoints of the last detection (keyframe or relocalisation), as
    /// [`keypoint_checksum`].
    pub keypoints: u32,
    /// The flow's result for every point given to it: position bits and status.
    pub tracked: u32,
}

impl<const N: usize, const K: usize, const C: usize, F: FrameAccess> Tracker<'_, N, K, C, F> {
    /// Checksums of the last frame's pyramid, detected keypoints and flow results.
    pub fn checksums(&self) -> FrameChecksums {
        let mut pyramid = Fnv1a::new();
        let pyr = self.pyramid();
        for l in 0..pyr.levels() {
            if let Some(level) = pyr.level(l) {
                for y in 0..level.height() {
                    pyramid.write(level.row(y).unwrap_or(&[]));
                }
            }
        }
        let mut tracked = Fnv1a::new();
        for t in self.correspondences().flow_results() {
            tracked.write(&t.position.x.to_bits().to_le_bytes());
            tracked.write(&t.position.y.to_bits().to_le_bytes());
            tracked.write(&[t.status as u8]);
        }
        FrameChecksums {
            pyramid: pyramid.finish(),
            keypoints: keypoint_checksum(self.keypoints()),
            tracked: tracked.finish(),
        }
    }
}
