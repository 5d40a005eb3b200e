//! A frame as the tracker takes it: the gray image and, from an RGB-D sensor, its depth.

use crate::image::{DepthView, ImageView};

/// One camera frame: an 8-bit gray image and, when the sensor measures it, a depth image of
/// the same size. Both are views, so a frame costs nothing to make; where the pixels live (a
/// buffer the caller filled, a camera's DMA buffer, a recording in flash) is the caller's.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame<'a> {
    /// The gray image.
    pub gray: ImageView<'a>,
    /// Its depth, or `None` for a frame without (a monocular camera, a dropped depth frame).
    pub depth: Option<DepthView<'a>>,
}

impl<'a> Frame<'a> {
    /// A frame from its gray image and optional depth.
    pub const fn new(gray: ImageView<'a>, depth: Option<DepthView<'a>>) -> Self {
        Self { gray, depth }
    }

    /// `(width, height)` of the gray image.
    pub fn size(&self) -> (usize, usize) {
        (self.gray.width(), self.gray.height())
    }
}
