//! Grayscale 8-bit image views with a row stride, borrowed (`ImageView`) and mutable
//! (`ImageViewMut`). Construction checks every size, so later row accesses cannot go out of
//! bounds.

use crate::config::MAX_IMAGE_DIM;
use crate::Error;

/// Checks the geometry of a view and returns the number of bytes it spans.
fn checked_len(len: usize, width: usize, height: usize, stride: usize) -> Result<usize, Error> {
    if width == 0 || height == 0 || width > MAX_IMAGE_DIM || height > MAX_IMAGE_DIM {
        return Err(Error::BadDimensions { width, height });
    }
    if stride < width || stride > 4 * MAX_IMAGE_DIM {
        return Err(Error::BadStride { stride, width });
    }
    // Cannot overflow: both factors are bounded by 4 * MAX_IMAGE_DIM.
    let needed = stride * (height - 1) + width;
    if len < needed {
        return Err(Error::BufferTooSmall { needed, given: len });
    }
    Ok(needed)
}

/// A borrowed, read-only grayscale image: `height` rows of `width` pixels, each row starting
/// `stride` bytes after the previous one.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// Wraps `data` as an image. Fails when a side is 0 or above
    /// [`MAX_IMAGE_DIM`], when `stride < width`, or when `data` is shorter than
    /// `stride * (height - 1) + width`.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self, Error> {
        let needed = checked_len(data.len(), width, height, stride)?;
        let data = data.get(..needed).ok_or(Error::BufferTooSmall {
            needed,
            given: data.len(),
        })?;
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Wraps a packed image (`stride == width`).
    pub fn packed(data: &'a [u8], width: usize, height: usize) -> Result<Self, Error> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance in bytes between the starts of two consecutive rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The underlying bytes, from the first pixel to the last (rows separated by the stride).
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// Row `y` (`width` pixels), or `None` when `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> Option<&'a [u8]> {
        let start = y.checked_mul(self.stride)?;
        if y >= self.height {
            return None;
        }
        self.data.get(start..start + self.width)
    }

    /// The pixel at `(x, y)`, or `None` outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x >= self.width {
            return None;
        }
        self.row(y)?.get(x).copied()
    }

    /// Iterates over the rows, top to bottom.
    pub fn rows(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        let width = self.width;
        let height = self.height;
        // `chunks` of `stride` bytes; the last chunk may be exactly `width` long.
        self.data
            .chunks(self.stride)
            .take(height)
            .map(move |r| r.get(..width).unwrap_or(r))
    }

    /// Sum of all pixels (used to check that resampling keeps the mean intensity).
    pub fn sum(&self) -> u64 {
        self.rows()
            .map(|r| r.iter().map(|&p| u64::from(p)).sum::<u64>())
            .sum()
    }
}

/// A borrowed, mutable grayscale image with a stride.
#[derive(Debug)]
pub struct ImageViewMut<'a> {
    data: &'a mut [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageViewMut<'a> {
    /// Wraps `data` as a mutable image; the same checks as [`ImageView::new`].
    pub fn new(
        data: &'a mut [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, Error> {
        let needed = checked_len(data.len(), width, height, stride)?;
        let given = data.len();
        let data = data
            .get_mut(..needed)
            .ok_or(Error::BufferTooSmall { needed, given })?;
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Wraps a packed mutable image (`stride == width`).
    pub fn packed(data: &'a mut [u8], width: usize, height: usize) -> Result<Self, Error> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance in bytes between the starts of two consecutive rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// A read-only view of the same pixels.
    pub fn as_view(&self) -> ImageView<'_> {
        ImageView {
            data: self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }

    /// Mutable row `y`, or `None` when `y >= height`.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> Option<&mut [u8]> {
        if y >= self.height {
            return None;
        }
        let start = y.checked_mul(self.stride)?;
        self.data.get_mut(start..start + self.width)
    }

    /// Iterates over the mutable rows, top to bottom.
    pub fn rows_mut(&mut self) -> impl Iterator<Item = &mut [u8]> + '_ {
        let width = self.width;
        let height = self.height;
        self.data
            .chunks_mut(self.stride)
            .take(height)
            .map(move |r| {
                let n = r.len().min(width);
                &mut r[..n]
            })
    }

    /// Copies `src` into this image. Both must have the same width and height.
    pub fn copy_from(&mut self, src: &ImageView<'_>) -> Result<(), Error> {
        if src.width() != self.width || src.height() != self.height {
            return Err(Error::SizeMismatch);
        }
        for (dst, s) in self.rows_mut().zip(src.rows()) {
            dst.copy_from_slice(s);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_dimensions_are_errors() {
        let buf = [0u8; 100];
        assert_eq!(
            ImageView::new(&buf, 0, 10, 10).err(),
            Some(Error::BadDimensions {
                width: 0,
                height: 10
            })
        );
        assert_eq!(
            ImageView::new(&buf, 10, 0, 10).err(),
            Some(Error::BadDimensions {
                width: 10,
                height: 0
            })
        );
        assert_eq!(
            ImageView::new(&buf, 10, 10, 9).err(),
            Some(Error::BadStride {
                stride: 9,
                width: 10
            })
        );
        assert_eq!(
            ImageView::new(&buf, 10, 11, 10).err(),
            Some(Error::BufferTooSmall {
                needed: 110,
                given: 100
            })
        );
        assert!(ImageView::new(&buf, 5000, 1, 5000).is_err());
        assert!(ImageView::new(&buf, usize::MAX, usize::MAX, usize::MAX).is_err());
        // The last row need not be padded to the stride.
        assert!(ImageView::new(&buf, 4, 10, 10).is_ok());
        assert!(ImageView::new(&buf, 10, 10, 10).is_ok());
    }

    #[test]
    fn rows_respect_stride() {
        let mut buf = [0u8; 3 * 5 + 4];
        let mut img = ImageViewMut::new(&mut buf, 4, 4, 5).unwrap();
        for (y, row) in img.rows_mut().enumerate() {
            for (x, p) in row.iter_mut().enumerate() {
                *p = (10 * y + x) as u8;
            }
        }
        let v = img.as_view();
        assert_eq!(v.row(2).unwrap(), &[20, 21, 22, 23]);
        assert_eq!(v.get(3, 3), Some(33));
        assert_eq!(v.get(4, 3), None);
        assert_eq!(v.row(4), None);
        assert_eq!(v.rows().count(), 4);
        assert_eq!(buf[4], 0, "padding byte untouched");
    }
}
