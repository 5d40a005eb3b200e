//! Image files in, owned 8-bit gray and metric depth images out; and PNG files out, for the
//! synthetic sequences and their previews.
//!
//! - PNG through the `png` crate, JPEG through `zune-jpeg`; images larger than
//!   [`MAX_IMAGE_SIDE`] a side are refused from their header, before any pixel is allocated.
//! - 8-bit RGB(A) becomes gray with OpenCV's integer BT.601 luma,
//!   `(R*4899 + G*9617 + B*1868 + 8192) >> 14`; gray images pass unchanged; alpha is ignored.
//! - 16-bit gray depth PNGs are divided by the depth factor into metres; 0, and the optional
//!   extra invalid value (65535 in 7-Scenes), become 0.0, which means "no depth".
//! - A file that cannot be used is an error naming it and what was expected: not a PNG or
//!   JPEG, truncated or corrupt (PNG chunks are CRC-checked; JPEGs are decoded in strict mode,
//!   but a JPEG has no checksum, so damage that still decodes cannot be seen), a colour image
//!   that is not 8-bit, a depth image that is not a 16-bit gray PNG, or a side larger than the
//!   tracker's 4096 pixels (refused from the header, before any pixel buffer is allocated).
//! - [`encode_png`] and [`write_png`] write 8- or 16-bit gray or RGB PNGs.

mod decode;
mod encode;

pub use decode::{
    decode_depth, decode_gray, decode_size, image_size, load_depth, load_gray, luma, to_gray,
    MAX_IMAGE_SIDE,
};
pub use encode::{encode_png, write_png};

/// An owned 8-bit gray image, rows packed without padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels, row-major.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// The pixel at column `x`, row `y`, if inside.
    pub fn get(&self, x: u32, y: u32) -> Option<u8> {
        (x < self.width && y < self.height)
            .then(|| self.data[y as usize * self.width as usize + x as usize])
    }
}

/// An owned depth image in metres, rows packed without padding; 0.0 means no depth.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` depths in metres, row-major; 0.0 where the sensor gave none.
    pub data: Vec<f32>,
}

impl DepthImage {
    /// The depth at column `x`, row `y` in metres (0.0 for none), if inside.
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        (x < self.width && y < self.height)
            .then(|| self.data[y as usize * self.width as usize + x as usize])
    }

    /// The fraction of pixels that hold a depth.
    pub fn valid_fraction(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|&&d| d > 0.0).count() as f64 / self.data.len() as f64
    }
}
