//! The object tracker's line per frame, the same on every build: the object firmware prints
//! it over semihosting, its host reference prints it with `println!` and compares the two
//! ([`ObjectReport`] implements `Display`; nothing here allocates).
//!
//! ```text
//! frame=3 state=Tracking box=101.25,72.5,60.125,48 angle=0.0123457 corners=48 tracked=49 \
//!   fit=47,0.3125 redetections=0 sums=0x1234abcd
//! ```
//!
//! `box` is `x,y,w,h` (pixels), each `f32` printed in its shortest exact form (so equal text
//! is equal bits), or `none` when the object has no box this frame; `angle` is the in-plane
//! rotation since the start (radians, 7 decimals); `corners` the corners held, `tracked`
//! those tracked into the frame; `fit` the similarity's inliers and RMS error (shortest exact
//! form), or `none`; `sums` is [`object_corner_checksum`] of the corners held.

use core::fmt;

use crate::conformance::checksum::Fnv1a;
use crate::object::{ObjectOutput, ObjectState, TrackedCorner};

/// FNV-1a checksum over `(id, x, y)` of every corner, in order, each as its little-endian
/// bits (positions are fixed-point, so the checksum is of integers).
pub fn object_corner_checksum(corners: &[TrackedCorner]) -> u32 {
    let mut h = Fnv1a::new();
    for c in corners {
        h.write(&c.id.to_le_bytes());
        h.write(&c.position.x.to_bits().to_le_bytes());
        h.write(&c.position.y.to_bits().to_le_bytes());
    }
    h.finish()
}

/// The name of a state in the report.
pub fn object_state_name(state: ObjectState) -> &'static str {
    match state {
        ObjectState::Idle => "Idle",
        ObjectState::Tracking => "Tracking",
        ObjectState::Redetected => "Redetected",
        ObjectState::Lost => "Lost",
    }
}

/// One object's output after a frame, and the checksum of its corners, formatted as one line.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObjectReport<'a> {
    /// Frame number in the sequence (from 0).
    pub index: usize,
    /// What the tracker said about the object.
    pub output: &'a ObjectOutput,
    /// [`object_corner_checksum`] of the object's corners.
    pub corners_sum: u32,
}

impl fmt::Display for ObjectReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = self.output;
        write!(
            f,
            "frame={} state={} box=",
            self.index,
            object_state_name(o.state)
        )?;
        match &o.bbox {
            Some(b) => write!(f, "{},{},{},{}", b.x, b.y, b.width, b.height)?,
            None => f.write_str("none")?,
        }
        write!(
            f,
            " angle={:.7} corners={} tracked={} fit=",
            o.angle_rad, o.corners, o.tracked
        )?;
        match &o.fit {
            Some(fit) => write!(f, "{},{}", fit.inliers, fit.rms_px)?,
            None => f.write_str("none")?,
        }
        write!(
            f,
            " redetections={} sums=0x{:08x}",
            o.redetections, self.corners_sum
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;
    use crate::object::ObjectBox;

    #[test]
    fn a_line_names_every_field_and_the_checksum_sees_every_corner() {
        let out = ObjectOutput {
            state: ObjectState::Tracking,
            bbox: Some(ObjectBox::new(1.5, 2.0, 30.25, 40.0)),
            angle_rad: 0.5,
            corners: 2,
            tracked: 3,
            fit: None,
            redetections: 1,
        };
        let a = [
            TrackedCorner {
                id: 0,
                position: Point2::from_f32(1.0, 2.0),
                junction: false,
            },
            TrackedCorner {
                id: 1,
                position: Point2::from_f32(3.0, 4.0),
                junction: false,
            },
        ];
        let mut b = a;
        b[1].position = Point2::from_f32(3.0, 4.0 + 1.0 / 65536.0);
        assert_ne!(object_corner_checksum(&a), object_corner_checksum(&b));
        assert_ne!(object_corner_checksum(&a), object_corner_checksum(&a[..1]));
        let line = ObjectReport {
            index: 7,
            output: &out,
            corners_sum: 0xabc,
        }
        .to_string();
        assert_eq!(
            line,
            "frame=7 state=Tracking box=1.5,2,30.25,40 angle=0.5000000 corners=2 tracked=3 fit=none redetections=1 sums=0x00000abc"
        );
    }
}
