//! Object boxes and where they come from: the [`Detector`] trait, a [`BoxList`] of one box
//! per frame from any external detector (read from a file on a host, a slice in flash on a
//! board), and [`NoDetector`].

use crate::image::{FrameAccess, Pyramid};
use crate::Error;

/// Smallest box side accepted, pixels. A smaller box holds too few pixels for the corner
/// windows (a 2x2 box is refused).
pub const MIN_BOX_SIDE_PX: f32 = 4.0;

/// Largest box side accepted, pixels ([`crate::config::MAX_IMAGE_DIM`]).
pub const MAX_BOX_SIDE_PX: f32 = 4096.0;

/// An axis-aligned box in level-0 pixels: top-left corner `(x, y)` and size, as in the OTB and
/// TLP benchmarks (pixel centres at integers, so the box covers `x..x + width`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObjectBox {
    /// Left edge, pixels.
    pub x: f32,
    /// Top edge, pixels.
    pub y: f32,
    /// Width, pixels.
    pub width: f32,
    /// Height, pixels.
    pub height: f32,
}

/// A half-open rectangle of whole pixels, `x0..x1` by `y0..y1`, inside an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PixelRect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl PixelRect {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.x1.saturating_sub(self.x0)
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.y1.saturating_sub(self.y0)
    }
}

impl ObjectBox {
    /// A box from its top-left corner and size, without checks (see [`ObjectBox::validate`]).
    pub const fn new(x: f32, y: f32, width: f32, height: f32) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }

    /// A box of the given size centred on `(cx, cy)`.
    pub fn from_centre(cx: f32, cy: f32, width: f32, height: f32) -> Self {
        Self::new(cx - width / 2.0, cy - height / 2.0, width, height)
    }

    /// The centre `(x + w / 2, y + h / 2)`.
    pub fn centre(&self) -> [f32; 2] {
        [self.x + self.width / 2.0, self.y + self.height / 2.0]
    }

    /// Checks that every field is finite and both sides are in
    /// `[MIN_BOX_SIDE_PX, MAX_BOX_SIDE_PX]`.
    pub fn validate(&self) -> Result<(), Error> {
        let finite = self.x.is_finite()
            && self.y.is_finite()
            && self.width.is_finite()
            && self.height.is_finite();
        if !finite {
            return Err(Error::BadParameter(
                "object box: a coordinate is not finite",
            ));
        }
        if self.width <= 0.0 || self.height <= 0.0 {
            return Err(Error::BadParameter(
                "object box: empty (width or height <= 0)",
            ));
        }
        if self.width < MIN_BOX_SIDE_PX || self.height < MIN_BOX_SIDE_PX {
            return Err(Error::BadParameter("object box: smaller than 4x4 pixels"));
        }
        if self.width > MAX_BOX_SIDE_PX || self.height > MAX_BOX_SIDE_PX {
            return Err(Error::BadParameter("object box: larger than 4096 pixels"));
        }
        Ok(())
    }

    /// The box grown by `margin` pixels on every side (shrunk for a negative margin, never
    /// below zero size).
    pub fn expanded(&self, margin: f32) -> Self {
        let w = (self.width + 2.0 * margin).max(0.0);
        let h = (self.height + 2.0 * margin).max(0.0);
        let [cx, cy] = self.centre();
        Self::from_centre(cx, cy, w, h)
    }

    /// The whole pixels of a `width x height` image whose centres lie in the box, or `None`
    /// when there are none (the box is outside the image, or not finite).
    pub fn pixels_inside(&self, width: usize, height: usize) -> Option<PixelRect> {
        let clip = |lo: f32, len: f32, side: usize| -> Option<(usize, usize)> {
            let side_f = f32::from(u16::try_from(side).ok()?);
            // A pixel c is inside when lo <= c < lo + len.
            let a = libm_ceil(lo).max(0.0);
            let b = libm_ceil(lo + len).min(side_f);
            if !(a < b) {
                return None;
            }
            // In [0, side] by the clamps above, so the conversions are exact.
            Some((to_index(a)?, to_index(b)?))
        };
        let (x0, x1) = clip(self.x, self.width, width)?;
        let (y0, y1) = clip(self.y, self.height, height)?;
        Some(PixelRect { x0, y0, x1, y1 })
    }

    /// The part of the box inside a `width x height` image, or `None` when none is.
    pub fn clipped(&self, width: usize, height: usize) -> Option<Self> {
        let w = f32::from(u16::try_from(width).ok()?);
        let h = f32::from(u16::try_from(height).ok()?);
        let x0 = self.x.max(0.0);
        let y0 = self.y.max(0.0);
        let x1 = (self.x + self.width).min(w);
        let y1 = (self.y + self.height).min(h);
        (x0 < x1 && y0 < y1).then(|| Self::new(x0, y0, x1 - x0, y1 - y0))
    }

    /// Intersection over union with `other` (0 when either is empty).
    pub fn iou(&self, other: &ObjectBox) -> f32 {
        let ix = ((self.x + self.width).min(other.x + other.width) - self.x.max(other.x)).max(0.0);
        let iy =
            ((self.y + self.height).min(other.y + other.height) - self.y.max(other.y)).max(0.0);
        let inter = ix * iy;
        let union = self.width.max(0.0) * self.height.max(0.0)
            + other.width.max(0.0) * other.height.max(0.0)
            - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }
}

/// `ceil` without std (the values are image coordinates, far inside `i32`).
fn libm_ceil(v: f32) -> f32 {
    nalgebra::ComplexField::ceil(v)
}

/// A non-negative whole `f32` below 2^24 as an index.
fn to_index(v: f32) -> Option<usize> {
    if !(0.0..16_777_216.0).contains(&v) {
        return None;
    }
    // Whole and in range: the conversion is exact.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let i = v as u32;
    usize::try_from(i).ok()
}

/// A source of object boxes: the tracker asks it for a box when it starts an object and when
/// it has lost one.
pub trait Detector {
    /// The box of object `object` in frame `frame` (whose pyramid is `image`), or `None` when
    /// the detector does not see it. `last` is the object's last tracked box, if any.
    fn detect<F: FrameAccess>(
        &mut self,
        frame: u32,
        image: &Pyramid<'_, F>,
        object: usize,
        last: Option<&ObjectBox>,
    ) -> Option<ObjectBox>;

    /// Tells the detector that object `object` was (re)started on `bbox` in frame `frame`
    /// (pyramid `image`), for a detector that learns the object's appearance. The default
    /// does nothing.
    fn learn<F: FrameAccess>(
        &mut self,
        frame: u32,
        image: &Pyramid<'_, F>,
        object: usize,
        bbox: &ObjectBox,
    ) {
        let _ = (frame, image, object, bbox);
    }
}

/// The detector that never sees anything: a lost object stays lost.
#[derive(Debug, Clone, Copy, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NoDetector;

impl Detector for NoDetector {
    fn detect<F: FrameAccess>(
        &mut self,
        _frame: u32,
        _image: &Pyramid<'_, F>,
        _object: usize,
        _last: Option<&ObjectBox>,
    ) -> Option<ObjectBox> {
        None
    }
}

/// Boxes from an external detector, one per frame and object, in a slice the caller owns:
/// the box of object `o` in frame `f` is `boxes[f * objects + o]`, `None` where the detector
/// saw nothing. Frames past the end have no box.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BoxList<'a> {
    boxes: &'a [Option<ObjectBox>],
    objects: usize,
}

impl<'a> BoxList<'a> {
    /// A list over `boxes` for `objects` objects a frame. Fails when `objects` is 0 or the
    /// slice is not a whole number of frames.
    pub fn new(boxes: &'a [Option<ObjectBox>], objects: usize) -> Result<Self, Error> {
        if objects == 0 || !boxes.len().is_multiple_of(objects) {
            return Err(Error::BadParameter(
                "BoxList: objects must be at least 1 and divide the number of boxes",
            ));
        }
        Ok(Self { boxes, objects })
    }

    /// Number of frames in the list.
    pub fn frames(&self) -> usize {
        self.boxes.len() / self.objects.max(1)
    }

    /// The box of `object` in `frame`, if the list has one.
    pub fn get(&self, frame: u32, object: usize) -> Option<ObjectBox> {
        if object >= self.objects {
            return None;
        }
        let f = usize::try_from(frame).ok()?;
        let i = f.checked_mul(self.objects)?.checked_add(object)?;
        self.boxes.get(i).copied().flatten()
    }
}

impl Detector for BoxList<'_> {
    fn detect<F: FrameAccess>(
        &mut self,
        frame: u32,
        _image: &Pyramid<'_, F>,
        object: usize,
        _last: Option<&ObjectBox>,
    ) -> Option<ObjectBox> {
        self.get(frame, object)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_boxes_are_errors() {
        assert!(ObjectBox::new(0.0, 0.0, 0.0, 10.0).validate().is_err());
        assert!(ObjectBox::new(0.0, 0.0, 10.0, -1.0).validate().is_err());
        assert!(ObjectBox::new(5.0, 5.0, 2.0, 2.0).validate().is_err());
        assert!(ObjectBox::new(f32::NAN, 5.0, 20.0, 20.0)
            .validate()
            .is_err());
        assert!(ObjectBox::new(5.0, 5.0, f32::INFINITY, 20.0)
            .validate()
            .is_err());
        assert!(ObjectBox::new(5.0, 5.0, 4.0, 4.0).validate().is_ok());
    }

    #[test]
    fn pixels_inside_clip_to_the_image() {
        // Pixel centres 10..=19 lie in [9.5, 19.5).
        let b = ObjectBox::new(9.5, 9.5, 10.0, 10.0);
        assert_eq!(
            b.pixels_inside(100, 100),
            Some(PixelRect {
                x0: 10,
                y0: 10,
                x1: 20,
                y1: 20
            })
        );
        let partly = ObjectBox::new(-5.0, 90.0, 20.0, 20.0);
        assert_eq!(
            partly.pixels_inside(100, 100),
            Some(PixelRect {
                x0: 0,
                y0: 90,
                x1: 15,
                y1: 100
            })
        );
        assert_eq!(
            ObjectBox::new(100.0, 0.0, 5.0, 5.0).pixels_inside(100, 100),
            None
        );
        assert_eq!(
            ObjectBox::new(-10.0, 0.0, 5.0, 5.0).pixels_inside(100, 100),
            None
        );
        assert_eq!(
            ObjectBox::new(-10.0, -10.0, 5.0, 5.0).clipped(100, 100),
            None
        );
        assert_eq!(
            ObjectBox::new(-10.0, 95.0, 20.0, 20.0).clipped(100, 100),
            Some(ObjectBox::new(0.0, 95.0, 10.0, 5.0))
        );
    }

    #[test]
    fn iou_of_known_overlaps() {
        let a = ObjectBox::new(0.0, 0.0, 10.0, 10.0);
        assert_eq!(a.iou(&a), 1.0);
        // Half overlap: 50 / 150.
        let b = ObjectBox::new(5.0, 0.0, 10.0, 10.0);
        assert!((a.iou(&b) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(a.iou(&ObjectBox::new(20.0, 20.0, 5.0, 5.0)), 0.0);
        assert_eq!(a.iou(&ObjectBox::default()), 0.0);
        let e = a.expanded(20.0);
        assert_eq!(e, ObjectBox::new(-20.0, -20.0, 50.0, 50.0));
    }

    #[test]
    fn box_list_indexes_frames_and_objects() {
        let b = |x: f32| Some(ObjectBox::new(x, 0.0, 10.0, 10.0));
        let boxes = [b(1.0), None, b(3.0), b(4.0)];
        let list = BoxList::new(&boxes, 2).unwrap();
        assert_eq!(list.frames(), 2);
        assert_eq!(list.get(0, 0), b(1.0));
        assert_eq!(list.get(0, 1), None);
        assert_eq!(list.get(1, 1), b(4.0));
        assert_eq!(list.get(2, 0), None);
        assert_eq!(list.get(0, 2), None);
        assert!(BoxList::new(&boxes, 3).is_err());
        assert!(BoxList::new(&boxes, 0).is_err());
    }
}
