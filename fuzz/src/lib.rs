//! What the fuzz targets share: a reader that turns the fuzzer's bytes into the values a
//! target asks for, and the splitting of one input into several files.

/// Reads values from the fuzzer's input, front to back; past the end every value is zero, so
/// that every input, the empty one included, decodes to something.
#[derive(Debug, Clone)]
pub struct Bytes<'a> {
    data: &'a [u8],
}

impl<'a> Bytes<'a> {
    /// A reader over `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }

    /// True when every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        self.data
    }

    /// The next byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        match self.data.split_first() {
            Some((&b, rest)) => {
                self.data = rest;
                b
            }
            None => 0,
        }
    }

    /// The next two bytes, little endian.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    /// The next four bytes, little endian.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }

    /// The next four bytes as the bits of an `f32` (NaN, infinities and subnormals included).
    pub fn f32_bits(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }

    /// A value in `lo..=hi` from one byte (`lo` when `hi <= lo`).
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        let span = hi.saturating_sub(lo).saturating_add(1);
        lo + usize::from(self.u8()) % span
    }

    /// The next `n` bytes, fewer at the end.
    pub fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, rest) = self.data.split_at(n.min(self.data.len()));
        self.data = rest;
        head
    }

    /// A coordinate in metres: most of the time `i8 / 8 m` (within 16 m of the origin, where
    /// a small map has its cells); one time in eight the raw bits of an `f32`.
    pub fn coord(&mut self) -> f32 {
        let tag = self.u8();
        if tag & 7 == 7 {
            self.f32_bits()
        } else {
            f32::from(self.u8() as i8) / 8.0
        }
    }

    /// A point of three [`Bytes::coord`]s.
    pub fn point(&mut self) -> [f32; 3] {
        [self.coord(), self.coord(), self.coord()]
    }
}

/// Splits the input into at most `n` files at each NUL byte (the last part takes the rest,
/// NULs included); missing parts are empty.
pub fn split_files(data: &[u8], n: usize) -> Vec<&[u8]> {
    let mut parts: Vec<&[u8]> = data.splitn(n.max(1), |&b| b == 0).collect();
    parts.resize(n.max(1), &[]);
    parts
}

/// Text of a file part: invalid UTF-8 replaced (the readers refuse it before parsing, so the
/// parsers only ever see text).
pub fn text(part: &[u8]) -> String {
    String::from_utf8_lossy(part).into_owned()
}
