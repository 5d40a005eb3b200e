//! An in-memory [`FrameSource`]: frames stored back to back in one byte slice, for example a
//! recording embedded in firmware flash with `include_bytes!`.
//!
//! ## Recording layout (version 1)
//!
//! Every number is little-endian. A recording is a 24-byte header followed by `frame_count`
//! frames of identical size, with nothing between them and nothing after the last:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic, the ASCII bytes `SLMR` |
//! | 4 | 2 | version, 1 |
//! | 6 | 2 | flags: bit 0 set when frames carry depth; other bits 0 |
//! | 8 | 2 | width in pixels (1 ..= [`crate::config::MAX_IMAGE_DIM`]) |
//! | 10 | 2 | height in pixels (same range) |
//! | 12 | 4 | frame count |
//! | 16 | 2 | depth units per metre (non-zero when bit 0 is set, else 0) |
//! | 18 | 2 | an extra "no depth" raw value besides 0, or 0 for none |
//! | 20 | 4 | reserved, 0 |
//!
//! Each frame is, in this order: its timestamp in nanoseconds (`u64`), `width * height` gray
//! bytes row by row, then, when bit 0 is set, `width * height` depth values (`u16` each, row by
//! row). A frame is thus `8 + w*h` bytes, or `8 + 3*w*h` with depth; a 320x240 RGB-D frame is
//! 230,408 bytes. [`RecordingHeader::to_bytes`] writes the header, so a host tool can make a
//! recording with this crate alone.
//!
//! [`MemorySource::raw`] reads headerless data instead: frames of `w*h` gray bytes (then
//! `2*w*h` depth bytes) back to back, timestamps made from a fixed frame period.
//!
//! [`FrameSource::next_frame`] copies a frame into the caller's buffers; as a
//! [`LendingFrameSource`] the source lends it where it lies instead, the gray bytes as an
//! [`ImageView`] and the little-endian depth pairs as a [`DepthView`], without a copy.

use crate::config::MAX_IMAGE_DIM;
use crate::image::{DepthView, Frame, ImageView};
use crate::sensor::{check_len, Buffer, DepthFormat, FrameInfo, FrameSource, LendingFrameSource};

/// The magic bytes at the start of a recording.
pub const MAGIC: [u8; 4] = *b"SLMR";
/// The layout version this module reads and writes.
pub const VERSION: u16 = 1;
/// Bytes of the recording header.
pub const HEADER_BYTES: usize = 24;
/// Flag bit: frames carry depth.
pub const FLAG_DEPTH: u16 = 1;
/// Bytes of a frame's timestamp.
const TIMESTAMP_BYTES: usize = 8;

/// Why a recording cannot be read or a frame cannot be delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MemoryError {
    /// The data is shorter than the header, or does not start with [`MAGIC`].
    BadMagic,
    /// The header's version is not [`VERSION`].
    UnsupportedVersion {
        /// Version found.
        found: u16,
        /// Version this code reads.
        expected: u16,
    },
    /// Flags other than [`FLAG_DEPTH`], a non-zero reserved field, or depth without units.
    BadHeader,
    /// A side is 0 or above [`MAX_IMAGE_DIM`].
    BadDimensions {
        /// Width in the header.
        width: usize,
        /// Height in the header.
        height: usize,
    },
    /// The data length does not match the header (or, headerless, is not a whole number of
    /// frames).
    BadLength {
        /// Bytes the layout needs.
        expected: usize,
        /// Bytes given.
        given: usize,
    },
    /// A caller buffer is shorter than a frame.
    BufferTooSmall {
        /// Which buffer.
        buffer: Buffer,
        /// Elements needed (`width * height`).
        needed: usize,
        /// Elements given.
        given: usize,
    },
}

impl core::fmt::Display for MemoryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            MemoryError::BadMagic => write!(f, "not a recording: expected the magic 'SLMR'"),
            MemoryError::UnsupportedVersion { found, expected } => {
                write!(f, "recording version {found}: expected {expected}")
            }
            MemoryError::BadHeader => write!(f, "bad recording header flags or fields"),
            MemoryError::BadDimensions { width, height } => write!(
                f,
                "bad frame size {width}x{height}: expected 1..={MAX_IMAGE_DIM} on each side"
            ),
            MemoryError::BadLength { expected, given } => {
                write!(f, "recording of {given} bytes: expected {expected}")
            }
            MemoryError::BufferTooSmall {
                buffer,
                needed,
                given,
            } => write!(
                f,
                "{buffer:?} buffer of {given}: expected at least {needed}"
            ),
        }
    }
}

impl core::error::Error for MemoryError {}

/// The fixed part of a recording (see the module documentation for the byte layout).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RecordingHeader {
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Number of frames.
    pub frame_count: u32,
    /// Depth format, when the frames carry depth.
    pub depth: Option<DepthFormat>,
}

fn le16(b: &[u8], at: usize) -> Option<u16> {
    let s = b.get(at..at.checked_add(2)?)?;
    Some(u16::from_le_bytes([*s.first()?, *s.get(1)?]))
}

fn le32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from(le16(b, at)?) | (u32::from(le16(b, at.checked_add(2)?)?) << 16))
}

fn le64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from(le32(b, at)?) | (u64::from(le32(b, at.checked_add(4)?)?) << 32))
}

impl RecordingHeader {
    /// The 24 header bytes.
    pub fn to_bytes(&self) -> [u8; HEADER_BYTES] {
        let mut h = [0u8; HEADER_BYTES];
        let (flags, units, invalid) = match self.depth {
            Some(d) => (FLAG_DEPTH, d.units_per_metre, d.invalid.unwrap_or(0)),
            None => (0, 0, 0),
        };
        let fields: [(usize, &[u8]); 8] = [
            (0, &MAGIC),
            (4, &VERSION.to_le_bytes()),
            (6, &flags.to_le_bytes()),
            (8, &self.width.to_le_bytes()),
            (10, &self.height.to_le_bytes()),
            (12, &self.frame_count.to_le_bytes()),
            (16, &units.to_le_bytes()),
            (18, &invalid.to_le_bytes()),
        ];
        for (at, bytes) in fields {
            if let Some(dst) = h.get_mut(at..at + bytes.len()) {
                dst.copy_from_slice(bytes);
            }
        }
        h
    }

    /// Reads and checks a header.
    pub fn parse(data: &[u8]) -> Result<Self, MemoryError> {
        if data.get(..4) != Some(&MAGIC[..]) {
            return Err(MemoryError::BadMagic);
        }
        let field = |at| le16(data, at).ok_or(MemoryError::BadMagic);
        let version = field(4)?;
        if version != VERSION {
            return Err(MemoryError::UnsupportedVersion {
                found: version,
                expected: VERSION,
            });
        }
        let flags = field(6)?;
        let (width, height) = (field(8)?, field(10)?);
        let frame_count = le32(data, 12).ok_or(MemoryError::BadMagic)?;
        let (units, invalid) = (field(16)?, field(18)?);
        let reserved = le32(data, 20).ok_or(MemoryError::BadMagic)?;
        let depth = match flags {
            0 if units == 0 && invalid == 0 => None,
            FLAG_DEPTH if units != 0 => Some(DepthFormat {
                units_per_metre: units,
                invalid: (invalid != 0).then_some(invalid),
            }),
            _ => return Err(MemoryError::BadHeader),
        };
        if reserved != 0 {
            return Err(MemoryError::BadHeader);
        }
        Ok(Self {
            width,
            height,
            frame_count,
            depth,
        })
    }
}

/// Bytes of one frame's pixels: `w*h` gray plus `2*w*h` depth when present.
fn pixel_bytes(width: usize, height: usize, depth: bool) -> Result<usize, MemoryError> {
    if width == 0 || height == 0 || width > MAX_IMAGE_DIM || height > MAX_IMAGE_DIM {
        return Err(MemoryError::BadDimensions { width, height });
    }
    // Bounded: both sides are at most MAX_IMAGE_DIM.
    let n = width * height;
    Ok(if depth { 3 * n } else { n })
}

/// Frames in a byte slice (see the module documentation for the layout).
#[derive(Debug, Clone)]
pub struct MemorySource<'a> {
    /// The frames, from the first byte of the first frame to the end.
    frames: &'a [u8],
    width: usize,
    height: usize,
    depth: Option<DepthFormat>,
    /// Bytes per frame including the timestamp (when stored).
    frame_bytes: usize,
    frame_count: usize,
    /// Bytes of timestamp before each frame's pixels: 8 with a header, 0 headerless.
    timestamp_bytes: usize,
    /// Headerless: frame `i` is at `i * period_ns`.
    period_ns: u64,
    next: usize,
}

impl<'a> MemorySource<'a> {
    /// A source over a recording with a header. Fails when the header is malformed or the
    /// length of `data` is not exactly header plus `frame_count` frames.
    pub fn new(data: &'a [u8]) -> Result<Self, MemoryError> {
        let header = RecordingHeader::parse(data)?;
        let (width, height) = (usize::from(header.width), usize::from(header.height));
        let frame_bytes = pixel_bytes(width, height, header.depth.is_some())? + TIMESTAMP_BYTES;
        let frame_count = usize::try_from(header.frame_count).unwrap_or(usize::MAX);
        let expected = frame_bytes
            .checked_mul(frame_count)
            .and_then(|n| n.checked_add(HEADER_BYTES))
            .unwrap_or(usize::MAX);
        if data.len() != expected {
            return Err(MemoryError::BadLength {
                expected,
                given: data.len(),
            });
        }
        Ok(Self {
            frames: data.get(HEADER_BYTES..).unwrap_or(&[]),
            width,
            height,
            depth: header.depth,
            frame_bytes,
            frame_count,
            timestamp_bytes: TIMESTAMP_BYTES,
            period_ns: 0,
            next: 0,
        })
    }

    /// A source over headerless frames: `width * height` gray bytes, then, when `depth` is
    /// given, `width * height` little-endian `u16` depth values, frame after frame. Frame `i`
    /// gets the timestamp `i * frame_period_ns`. Fails when `data` is not a whole, non-zero
    /// number of frames.
    pub fn raw(
        data: &'a [u8],
        width: usize,
        height: usize,
        depth: Option<DepthFormat>,
        frame_period_ns: u64,
    ) -> Result<Self, MemoryError> {
        let frame_bytes = pixel_bytes(width, height, depth.is_some())?;
        if depth.is_some_and(|d| d.units_per_metre == 0) {
            return Err(MemoryError::BadHeader);
        }
        if data.is_empty() || !data.len().is_multiple_of(frame_bytes) {
            let whole = (data.len() / frame_bytes).max(1);
            return Err(MemoryError::BadLength {
                expected: whole * frame_bytes,
                given: data.len(),
            });
        }
        Ok(Self {
            frames: data,
            width,
            height,
            depth,
            frame_bytes,
            frame_count: data.len() / frame_bytes,
            timestamp_bytes: 0,
            period_ns: frame_period_ns,
            next: 0,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frame_count
    }

    /// True when there are no frames (only possible with a header that says 0).
    pub fn is_empty(&self) -> bool {
        self.frame_count == 0
    }

    /// Index of the frame the next [`FrameSource::next_frame`] delivers.
    pub fn position(&self) -> usize {
        self.next
    }

    /// Starts again from the first frame.
    pub fn rewind(&mut self) {
        self.next = 0;
    }

    /// The bytes of frame `i` (timestamp, gray, depth), or `None` past the end.
    fn frame_bytes_of(&self, i: usize) -> Option<&'a [u8]> {
        let start = i.checked_mul(self.frame_bytes)?;
        self.frames.get(start..start.checked_add(self.frame_bytes)?)
    }

    /// The gray image of frame `i` in place (no copy), or `None` past the end.
    pub fn gray_view(&self, i: usize) -> Option<ImageView<'a>> {
        let f = self.frame_bytes_of(i)?;
        let start = self.timestamp_bytes;
        let gray = f.get(start..start + self.width * self.height)?;
        ImageView::packed(gray, self.width, self.height).ok()
    }

    /// The timestamp of frame `i`, or `None` past the end.
    pub fn timestamp_ns(&self, i: usize) -> Option<u64> {
        if i >= self.frame_count {
            return None;
        }
        if self.timestamp_bytes == 0 {
            Some(u64::try_from(i).ok()?.saturating_mul(self.period_ns))
        } else {
            le64(self.frame_bytes_of(i)?, 0)
        }
    }
}

impl<'a> MemorySource<'a> {
    /// The depth of frame `i` as a view of the recording itself (little-endian pairs, no copy),
    /// or `None` past the end or when the recording has no depth.
    pub fn depth_view(&self, i: usize) -> Option<DepthView<'a>> {
        let fmt = self.depth?;
        let f = self.frame_bytes_of(i)?;
        let n = self.width * self.height;
        let start = self.timestamp_bytes + n;
        let bytes = f.get(start..start + 2 * n)?;
        DepthView::from_le_bytes(
            bytes,
            self.width,
            self.height,
            self.width,
            fmt.units_per_metre,
            fmt.invalid,
        )
        .ok()
    }

    /// Delivers frame `self.next`, copying the gray image when `gray` is given.
    fn advance(
        &mut self,
        gray: Option<&mut [u8]>,
        depth: Option<&mut [u16]>,
    ) -> Result<Option<FrameInfo>, MemoryError> {
        let (w, h) = (self.width, self.height);
        let too_small = |(buffer, needed, given)| MemoryError::BufferTooSmall {
            buffer,
            needed,
            given,
        };
        if let Some(g) = gray.as_ref() {
            check_len(Buffer::Gray, w, h, g.len()).map_err(too_small)?;
        }
        let want_depth = self.depth.is_some() && depth.is_some();
        if let (true, Some(d)) = (want_depth, depth.as_ref()) {
            check_len(Buffer::Depth, w, h, d.len()).map_err(too_small)?;
        }
        let i = self.next;
        let (Some(frame), Some(timestamp)) = (self.frame_bytes_of(i), self.timestamp_ns(i)) else {
            return Ok(None);
        };
        let n = w * h;
        let pixels = frame.get(self.timestamp_bytes..).unwrap_or(&[]);
        let (src_gray, src_depth) = pixels.split_at(n.min(pixels.len()));
        if let Some(g) = gray {
            if let (Some(dst), Some(src)) = (g.get_mut(..n), src_gray.get(..n)) {
                dst.copy_from_slice(src);
            }
        }
        let mut depth_format = None;
        if let (true, Some(dst)) = (want_depth, depth) {
            for (d, pair) in dst.iter_mut().zip(src_depth.chunks_exact(2)) {
                if let [lo, hi] = *pair {
                    *d = u16::from_le_bytes([lo, hi]);
                }
            }
            depth_format = self.depth;
        }
        self.next = i + 1;
        Ok(Some(FrameInfo {
            width: w,
            height: h,
            sequence: u32::try_from(i).unwrap_or(u32::MAX),
            timestamp_ns: Some(timestamp),
            depth: depth_format,
        }))
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for MemorySource<'_> {
    fn format(&self, f: defmt::Formatter<'_>) {
        defmt::write!(
            f,
            "MemorySource {{ {}x{}, frame {}/{}, depth: {} }}",
            self.width,
            self.height,
            self.next,
            self.frame_count,
            self.depth
        );
    }
}

/// Frames are lent from the recording itself, gray and depth, without any copy: with the
/// recording in flash the tracker needs no frame buffers in RAM at all.
impl<'a> LendingFrameSource<'a> for MemorySource<'a> {
    fn lend_frame(&mut self) -> Result<Option<(FrameInfo, Frame<'a>)>, MemoryError> {
        let i = self.next;
        let Some(info) = self.advance(None, None)? else {
            return Ok(None);
        };
        let Some(gray) = self.gray_view(i) else {
            return Ok(None);
        };
        let depth = self.depth_view(i);
        let info = FrameInfo {
            depth: depth.and(self.depth),
            ..info
        };
        Ok(Some((info, Frame::new(gray, depth))))
    }
}

impl FrameSource for MemorySource<'_> {
    type Error = MemoryError;

    fn frame_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn has_depth(&self) -> bool {
        self.depth.is_some()
    }

    fn next_frame(
        &mut self,
        gray: &mut [u8],
        depth: Option<&mut [u16]>,
    ) -> Result<Option<FrameInfo>, MemoryError> {
        self.advance(Some(gray), depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recording of `count` 3x2 frames; frame `k` has gray `10k + i` and depth `1000 + k`.
    fn recording(count: u32, depth: bool) -> Vec<u8> {
        let header = RecordingHeader {
            width: 3,
            height: 2,
            frame_count: count,
            depth: depth.then_some(DepthFormat {
                units_per_metre: 1000,
                invalid: Some(65535),
            }),
        };
        let mut v = header.to_bytes().to_vec();
        for k in 0..count {
            v.extend_from_slice(&(u64::from(k) * 33_333_333).to_le_bytes());
            v.extend((0..6u8).map(|i| 10 * k as u8 + i));
            if depth {
                for _ in 0..6 {
                    v.extend_from_slice(&(1000 + k as u16).to_le_bytes());
                }
            }
        }
        v
    }

    #[test]
    fn header_layout_is_as_documented() {
        let v = recording(2, true);
        assert_eq!(&v[..4], b"SLMR");
        assert_eq!(&v[4..8], &[1, 0, 1, 0]); // version 1, depth flag
        assert_eq!(&v[8..12], &[3, 0, 2, 0]); // 3x2
        assert_eq!(&v[12..16], &[2, 0, 0, 0]); // two frames
        assert_eq!(&v[16..20], &[0xE8, 0x03, 0xFF, 0xFF]); // 1000 per metre, 65535 invalid
        assert_eq!(&v[20..24], &[0; 4]);
        assert_eq!(v.len(), HEADER_BYTES + 2 * (8 + 3 * 6));
        let h = RecordingHeader::parse(&v).unwrap();
        assert_eq!(h.to_bytes(), v[..24]);
    }

    #[test]
    fn delivers_frames_then_none() {
        let v = recording(3, true);
        let mut s = MemorySource::new(&v).unwrap();
        assert_eq!((s.frame_size(), s.has_depth(), s.len()), ((3, 2), true, 3));
        let (mut gray, mut depth) = ([0u8; 6], [0u16; 6]);
        for k in 0..3u8 {
            let info = s.next_frame(&mut gray, Some(&mut depth)).unwrap().unwrap();
            assert_eq!(info.sequence, u32::from(k));
            assert_eq!(info.timestamp_ns, Some(u64::from(k) * 33_333_333));
            assert_eq!(info.depth.unwrap().invalid, Some(65535));
            assert_eq!(gray, [0, 1, 2, 3, 4, 5].map(|i| 10 * k + i));
            assert_eq!(depth, [1000 + u16::from(k); 6]);
            assert_eq!(s.gray_view(usize::from(k)).unwrap().data(), &gray);
            let view = info.depth_view(&depth).unwrap().unwrap();
            assert_eq!(view.raw(2, 1), Some(1000 + u16::from(k)));
        }
        assert_eq!(s.next_frame(&mut gray, Some(&mut depth)), Ok(None));
        s.rewind();
        // Lent in place: the same pixels and depth values, viewed in the recording.
        let (info, frame) = s.lend_frame().unwrap().unwrap();
        assert_eq!((info.sequence, frame.gray.data()), (0, &v[32..38]));
        let d = frame.depth.unwrap();
        assert_eq!(
            info.depth.map(|f| f.units_per_metre),
            Some(d.units_per_metre())
        );
        for y in 0..d.height() {
            for x in 0..d.width() {
                assert_eq!(d.raw(x, y), Some(1000));
            }
        }
        s.rewind();
        // Without a depth buffer the depth is skipped.
        let info = s.next_frame(&mut gray, None).unwrap().unwrap();
        assert_eq!((info.sequence, info.depth), (0, None));
    }

    #[test]
    fn errors_name_what_was_expected() {
        let v = recording(2, false);
        let mut s = MemorySource::new(&v).unwrap();
        assert_eq!(
            s.next_frame(&mut [0u8; 5], None),
            Err(MemoryError::BufferTooSmall {
                buffer: Buffer::Gray,
                needed: 6,
                given: 5
            })
        );
        assert_eq!(s.position(), 0, "a failed call consumes no frame");
        let d = recording(1, true);
        let mut s = MemorySource::new(&d).unwrap();
        assert_eq!(
            s.next_frame(&mut [0u8; 6], Some(&mut [0u16; 4])),
            Err(MemoryError::BufferTooSmall {
                buffer: Buffer::Depth,
                needed: 6,
                given: 4
            })
        );
        assert_eq!(
            MemorySource::new(&v[..v.len() - 1]).err(),
            Some(MemoryError::BadLength {
                expected: 24 + 2 * 14,
                given: 24 + 2 * 14 - 1
            })
        );
        assert_eq!(
            MemorySource::new(&v[..3]).err(),
            Some(MemoryError::BadMagic)
        );
        let mut bad = v.clone();
        bad[4] = 2;
        assert_eq!(
            MemorySource::new(&bad).err(),
            Some(MemoryError::UnsupportedVersion {
                found: 2,
                expected: 1
            })
        );
        let mut bad = v.clone();
        bad[8] = 0;
        assert_eq!(
            MemorySource::new(&bad).err(),
            Some(MemoryError::BadDimensions {
                width: 0,
                height: 2
            })
        );
        let mut bad = v.clone();
        bad[6] = 1; // depth flag without units
        assert_eq!(MemorySource::new(&bad).err(), Some(MemoryError::BadHeader));
        assert_eq!(
            MemorySource::raw(&[0u8; 7], 3, 2, None, 1).err(),
            Some(MemoryError::BadLength {
                expected: 6,
                given: 7
            })
        );
        assert!(MemorySource::raw(&[], 3, 2, None, 1).is_err());
    }

    #[test]
    fn raw_frames_and_periodic_timestamps() {
        let mut data = vec![7u8; 4];
        data.extend_from_slice(&[0x34, 0x12, 0, 0, 0xFF, 0xFF, 1, 0]);
        let fmt = DepthFormat {
            units_per_metre: 5000,
            invalid: None,
        };
        let mut s = MemorySource::raw(&data, 2, 2, Some(fmt), 40).unwrap();
        let (mut gray, mut depth) = ([0u8; 4], [0u16; 4]);
        let info = s.next_frame(&mut gray, Some(&mut depth)).unwrap().unwrap();
        assert_eq!((info.timestamp_ns, info.depth), (Some(0), Some(fmt)));
        assert_eq!((gray, depth), ([7; 4], [0x1234, 0, 0xFFFF, 1]));
        assert_eq!(s.next_frame(&mut gray, Some(&mut depth)), Ok(None));
        assert_eq!(s.timestamp_ns(0), Some(0));
        assert_eq!(s.timestamp_ns(1), None);
    }
}
