//! One line of text per frame, the same on every build: the firmware prints it over
//! semihosting, the host reference prints it with `println!`, and the comparison between the
//! two parses it back ([`FrameReport`] implements `Display`; nothing here allocates).
//!
//! ```text
//! frame=3 state=Tracking keyframe=0 pose=t:0.0123457,-0.0010000,0.2000000;r:0.0010000,... \
//!   counts=0,180,176,175,175,173,172,172,170 sums=0x1234abcd,0x...,0x...
//! ```
//!
//! `pose` is the camera-to-world translation in metres and rotation vector in radians (7
//! decimals), or `none` when the frame has no pose; `counts` are [`StageCounts`] in field
//! order (detected, to_track, tracked, after_orientation, after_prior, after_voting,
//! after_epipolar, after_homography, pnp_inliers);
//! `sums` are [`FrameChecksums`] (pyramid, keypoints, tracked).

use core::fmt;

use crate::conformance::checksum::FrameChecksums;
use crate::geometry::se3::log_so3;
use crate::tracking::{FrameOutput, StageCounts};

/// A frame's output and checksums, formatted as one line.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameReport<'a> {
    /// Frame number in the sequence (from 0).
    pub index: usize,
    /// What the tracker said.
    pub output: &'a FrameOutput,
    /// Checksums of the frame's integer results.
    pub checksums: FrameChecksums,
}

impl fmt::Display for FrameReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = self.output;
        write!(
            f,
            "frame={} state={} keyframe={} pose=",
            self.index,
            o.state.name(),
            u8::from(o.keyframe)
        )?;
        match &o.world_from_camera {
            Some(p) => {
                let t = p.translation;
                let r = log_so3(&p.rotation);
                write!(
                    f,
                    "t:{:.7},{:.7},{:.7};r:{:.7},{:.7},{:.7}",
                    t.x, t.y, t.z, r.x, r.y, r.z
                )?;
            }
            None => f.write_str("none")?,
        }
        let StageCounts {
            detected,
            to_track,
            tracked,
            after_orientation,
            after_prior,
            after_voting,
            after_epipolar,
            fundamental_iterations: _,
            after_homography,
            pnp_inliers,
            // Monocular only: the RGB-D firmware's reports leave them out.
            candidates: _,
            triangulated: _,
        } = o.counts;
        let c = self.checksums;
        write!(
            f,
            " counts={detected},{to_track},{tracked},{after_orientation},{after_prior},{after_voting},{after_epipolar},{after_homography},{pnp_inliers} sums=0x{:08x},0x{:08x},0x{:08x}",
            c.pyramid, c.keypoints, c.tracked
        )
    }
}
