//! The hardware boundary: where frames enter the library.
//!
//! A board port implements one trait, [`FrameSource`]: it writes the next grayscale frame (and,
//! for RGB-D sensors, its depth) into buffers that the caller owns and says what it wrote in a
//! [`FrameInfo`]. The caller wraps the buffers as a [`Frame`] ([`FrameInfo::frame`]) and hands
//! it to the tracker ([`crate::tracking::Tracker`]). A source whose frames stay in memory for
//! as long as the tracker may read them (a recording in flash, a ring of DMA buffers) also
//! implements [`LendingFrameSource`] and lends them without a copy, for a tracker that reads
//! frames in place. Nothing here allocates; a source keeps at most a small fixed scratch
//! buffer on the stack.
//!
//! The board's other service to the tracker, its [`Clock`], is here too.
//!
//! Two sources come with the core:
//!
//! - [`memory::MemorySource`]: frames recorded back to back in a byte slice (for example an
//!   `include_bytes!` in flash), for firmware tests under QEMU and for replaying recordings.
//! - [`arducam::ArduCamMini2mp`]: a driver for the ArduCAM Mini 2MP (OV2640 sensor behind the
//!   ArduChip frame FIFO) written only against the `embedded-hal` 1.0 traits
//!   `SpiDevice`, `I2c` and `DelayNs`, so it runs on any HAL that implements them.
//!
//! ```
//! use slam_core::sensor::{memory::MemorySource, FrameSource};
//!
//! // Two 2x2 gray frames, no depth, 33 ms apart, without a header.
//! let frames = [10u8, 20, 30, 40, 11, 21, 31, 41];
//! let mut source = MemorySource::raw(&frames, 2, 2, None, 33_000_000).unwrap();
//! let mut gray = [0u8; 4];
//! let mut n = 0;
//! while let Some(info) = source.next_frame(&mut gray, None).unwrap() {
//!     let view = info.gray_view(&gray).unwrap();
//!     assert_eq!(view.get(1, 1), Some(40 + n));
//!     n += 1;
//! }
//! assert_eq!(n, 2);
//! ```

pub mod arducam;
pub mod clock;
pub mod memory;

pub use clock::{Clock, NoClock};

use crate::image::{DepthView, Frame, ImageView};
use crate::Error;

/// How the raw depth values of a frame convert to metres (see [`DepthView`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DepthFormat {
    /// Raw units per metre (5000 for TUM RGB-D, 1000 for most ROS drivers). Never 0.
    pub units_per_metre: u16,
    /// A raw value that also means "no depth", besides 0 (65535 in 7-Scenes).
    pub invalid: Option<u16>,
}

/// What a source wrote for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameInfo {
    /// Width in pixels; the gray buffer holds `width * height` packed bytes, row by row.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Number of the frame in this source's stream, 0 for the first.
    pub sequence: u32,
    /// When the frame was taken, in nanoseconds since an origin the source defines, if the
    /// source knows (a recording does; a camera without a clock leaves it to the caller).
    pub timestamp_ns: Option<u64>,
    /// The depth format when the source also wrote `width * height` depth values.
    pub depth: Option<DepthFormat>,
}

impl FrameInfo {
    /// Number of pixels, `width * height` (saturating).
    pub const fn pixels(&self) -> usize {
        self.width.saturating_mul(self.height)
    }

    /// The gray frame in `gray` (the buffer given to [`FrameSource::next_frame`]) as a packed
    /// view. Fails when `gray` is shorter than [`Self::pixels`].
    pub fn gray_view<'a>(&self, gray: &'a [u8]) -> Result<ImageView<'a>, Error> {
        ImageView::packed(gray, self.width, self.height)
    }

    /// The depth frame in `depth` as a view, or `None` when this frame has no depth. Fails
    /// when `depth` is shorter than [`Self::pixels`].
    pub fn depth_view<'a>(&self, depth: &'a [u16]) -> Result<Option<DepthView<'a>>, Error> {
        match self.depth {
            None => Ok(None),
            Some(fmt) => DepthView::new(
                depth,
                self.width,
                self.height,
                self.width,
                fmt.units_per_metre,
                fmt.invalid,
            )
            .map(Some),
        }
    }

    /// The frame in `gray` and `depth` (the buffers given to [`FrameSource::next_frame`]):
    /// [`Self::gray_view`] and [`Self::depth_view`] together.
    pub fn frame<'a>(&self, gray: &'a [u8], depth: &'a [u16]) -> Result<Frame<'a>, Error> {
        Ok(Frame::new(self.gray_view(gray)?, self.depth_view(depth)?))
    }
}

/// Which caller buffer a size error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Buffer {
    /// The 8-bit gray buffer (`width * height` bytes).
    Gray,
    /// The 16-bit depth buffer (`width * height` values).
    Depth,
}

/// A source of frames: a camera driver, a recording in memory, a file reader on the host.
///
/// This is the one trait a board port implements to feed the tracker. A source delivers frames
/// of one fixed size, [`Self::frame_size`], so that the caller can size its buffers once.
pub trait FrameSource {
    /// The source's error (bus errors, timeouts, malformed recordings, buffers too small).
    type Error: core::fmt::Debug;

    /// Width and height in pixels of every frame this source delivers.
    fn frame_size(&self) -> (usize, usize);

    /// Whether the frames carry depth (an RGB-D sensor or recording).
    fn has_depth(&self) -> bool;

    /// Writes the next frame: `width * height` gray bytes, row by row, to the start of `gray`,
    /// and, when the source has depth and `depth` is given, `width * height` depth values to
    /// the start of `depth`. Returns what was written, or `Ok(None)` when a finite source
    /// (a recording) has no frame left; a live camera never returns `Ok(None)`.
    ///
    /// A buffer shorter than `width * height` is an error that names the size needed; the
    /// source writes nothing then. Without a `depth` buffer a depth source skips the depth and
    /// returns `depth: None`.
    fn next_frame(
        &mut self,
        gray: &mut [u8],
        depth: Option<&mut [u16]>,
    ) -> Result<Option<FrameInfo>, Self::Error>;
}

/// A source that lends its frames where they lie instead of copying them: each lent frame
/// stays valid and unchanged for `'a`, so a tracker that reads frames in place
/// ([`crate::image::InPlace`]) can keep it as its previous frame. A recording in memory is
/// one ([`memory::MemorySource`]); a camera driver with a ring of DMA buffers can be one.
pub trait LendingFrameSource<'a>: FrameSource {
    /// The next frame, in place, with what the source knows of it; `Ok(None)` when a finite
    /// source has no frame left.
    fn lend_frame(&mut self) -> Result<Option<(FrameInfo, Frame<'a>)>, Self::Error>;
}

/// Checks that a buffer of `given` elements holds `width * height` of them.
pub(crate) fn check_len(
    which: Buffer,
    width: usize,
    height: usize,
    given: usize,
) -> Result<(), (Buffer, usize, usize)> {
    let needed = width.saturating_mul(height);
    if given < needed {
        Err((which, needed, given))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_sizes() {
        let info = FrameInfo {
            width: 3,
            height: 2,
            sequence: 0,
            timestamp_ns: None,
            depth: Some(DepthFormat {
                units_per_metre: 1000,
                invalid: None,
            }),
        };
        assert_eq!(info.pixels(), 6);
        assert!(info.gray_view(&[0u8; 6]).is_ok());
        assert_eq!(
            info.gray_view(&[0u8; 5]).err(),
            Some(Error::BufferTooSmall {
                needed: 6,
                given: 5
            })
        );
        let depth = [1000u16; 6];
        let d = info.depth_view(&depth).unwrap().unwrap();
        assert_eq!(d.metres(2, 1), Some(1.0));
        assert!(info.depth_view(&depth[..5]).is_err());
        let no_depth = FrameInfo {
            depth: None,
            ..info
        };
        assert!(no_depth.depth_view(&[]).unwrap().is_none());
        assert_eq!(
            check_len(Buffer::Depth, 3, 2, 5),
            Err((Buffer::Depth, 6, 5))
        );
        assert_eq!(check_len(Buffer::Gray, 3, 2, 6), Ok(()));
    }
}
