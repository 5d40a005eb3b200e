//! [`MapWriter`]: writes a map file into a byte slice, section by section.

use super::codec::{align_up, put_at, tag_is_printable, Entry};
use super::crc32::crc32;
use super::{
    MapFileError, CRC_BYTES, FORMAT_VERSION, HEADER_BYTES, MAGIC, MAX_SECTIONS, TABLE_ENTRY_BYTES,
};

/// The section being written.
#[derive(Debug, Clone, Copy)]
struct Open {
    tag: [u8; 4],
    start: usize,
}

/// Writes a map file (module docs) into a byte slice the caller owns: the header and an
/// empty section table on [`MapWriter::new`], then each section's payload between
/// [`MapWriter::begin_section`] and [`MapWriter::end_section`], then the length and the
/// CRC-32 on [`MapWriter::finish`]. Size the buffer with [`super::file_bytes`].
///
/// A call that fails writes nothing, so the writer stays usable (a put that did not fit
/// leaves the section as it was).
#[derive(Debug)]
pub struct MapWriter<'a> {
    buf: &'a mut [u8],
    /// Sections the header declares.
    sections: usize,
    /// Sections ended so far.
    ended: usize,
    /// Next byte to write.
    pos: usize,
    open: Option<Open>,
}

impl<'a> MapWriter<'a> {
    /// A writer that will write exactly `sections` sections into `buf`.
    ///
    /// Fails with [`MapFileError::TooManySections`] above [`MAX_SECTIONS`] and with
    /// [`MapFileError::BufferTooSmall`] when `buf` cannot hold the header, the table and the
    /// CRC.
    pub fn new(buf: &'a mut [u8], sections: usize) -> Result<Self, MapFileError> {
        if sections > MAX_SECTIONS {
            return Err(MapFileError::TooManySections {
                count: sections,
                max: MAX_SECTIONS,
            });
        }
        let count = u32::try_from(sections).map_err(|_| MapFileError::TooLarge)?;
        let table_end = sections
            .checked_mul(TABLE_ENTRY_BYTES)
            .and_then(|t| t.checked_add(HEADER_BYTES))
            .ok_or(MapFileError::TooLarge)?;
        let needed = table_end
            .checked_add(CRC_BYTES)
            .ok_or(MapFileError::TooLarge)?;
        let given = buf.len();
        let head = buf
            .get_mut(..table_end)
            .filter(|_| needed <= given)
            .ok_or(MapFileError::BufferTooSmall { needed, given })?;
        head.fill(0);
        let mut w = Self {
            buf,
            sections,
            ended: 0,
            pos: table_end,
            open: None,
        };
        w.put_header(0, &MAGIC)?;
        w.put_header(8, &FORMAT_VERSION.to_le_bytes())?;
        // 10..12 reserved and 12..16 the length (written by `finish`) stay zero.
        w.put_header(16, &count.to_le_bytes())?;
        Ok(w)
    }

    /// Writes a field of the header (always inside `buf`: `new` checked its size).
    fn put_header(&mut self, at: usize, bytes: &[u8]) -> Result<(), MapFileError> {
        put_at(self.buf, at, bytes).ok_or(MapFileError::BufferTooSmall {
            needed: HEADER_BYTES,
            given: self.buf.len(),
        })
    }

    /// Bytes written so far (the CRC that [`MapWriter::finish`] adds not included).
    pub fn bytes_used(&self) -> usize {
        self.pos
    }

    /// Starts the section `tag`: 4 printable ASCII characters, not used before in this file.
    pub fn begin_section(&mut self, tag: [u8; 4]) -> Result<(), MapFileError> {
        if self.open.is_some() {
            return Err(MapFileError::WriterMisuse(
                "begin_section before the open section ended",
            ));
        }
        if self.ended >= self.sections {
            return Err(MapFileError::WriterMisuse(
                "more sections begun than `new` was told",
            ));
        }
        if !tag_is_printable(tag) {
            return Err(MapFileError::BadTag(tag));
        }
        for i in 0..self.ended {
            if Entry::read(self.buf, i).is_some_and(|e| e.tag == tag) {
                return Err(MapFileError::DuplicateSection(tag));
            }
        }
        self.open = Some(Open {
            tag,
            start: self.pos,
        });
        Ok(())
    }

    /// Appends `bytes` to the open section.
    pub fn put_bytes(&mut self, bytes: &[u8]) -> Result<(), MapFileError> {
        if self.open.is_none() {
            return Err(MapFileError::WriterMisuse("a put outside a section"));
        }
        let end = self
            .pos
            .checked_add(bytes.len())
            .ok_or(MapFileError::TooLarge)?;
        self.room_for(end)?;
        put_at(self.buf, self.pos, bytes).ok_or(MapFileError::BufferTooSmall {
            needed: end,
            given: self.buf.len(),
        })?;
        self.pos = end;
        Ok(())
    }

    /// Fails unless the file can grow to `end` bytes before its CRC.
    fn room_for(&self, end: usize) -> Result<(), MapFileError> {
        let needed = end.checked_add(CRC_BYTES).ok_or(MapFileError::TooLarge)?;
        if u32::try_from(needed).is_err() {
            return Err(MapFileError::TooLarge);
        }
        if needed > self.buf.len() {
            return Err(MapFileError::BufferTooSmall {
                needed,
                given: self.buf.len(),
            });
        }
        Ok(())
    }

    /// Appends a byte.
    pub fn put_u8(&mut self, v: u8) -> Result<(), MapFileError> {
        self.put_bytes(&[v])
    }

    /// Appends a `u16`, little endian.
    pub fn put_u16(&mut self, v: u16) -> Result<(), MapFileError> {
        self.put_bytes(&v.to_le_bytes())
    }

    /// Appends a `u32`, little endian.
    pub fn put_u32(&mut self, v: u32) -> Result<(), MapFileError> {
        self.put_bytes(&v.to_le_bytes())
    }

    /// Appends an `i32`, little endian two's complement.
    pub fn put_i32(&mut self, v: i32) -> Result<(), MapFileError> {
        self.put_bytes(&v.to_le_bytes())
    }

    /// Appends an `f32`, its IEEE 754 bits little endian (NaN payloads kept).
    pub fn put_f32(&mut self, v: f32) -> Result<(), MapFileError> {
        self.put_bytes(&v.to_bits().to_le_bytes())
    }

    /// Ends the open section, which holds `records` records (stored for the reader; the
    /// format does not check it), and pads it with zeros to a multiple of 4 bytes.
    pub fn end_section(&mut self, records: u32) -> Result<(), MapFileError> {
        let open = self.open.ok_or(MapFileError::WriterMisuse(
            "end_section without begin_section",
        ))?;
        let padded = align_up(self.pos).ok_or(MapFileError::TooLarge)?;
        self.room_for(padded)?;
        let too_large = |_| MapFileError::TooLarge;
        let entry = Entry {
            tag: open.tag,
            offset: u32::try_from(open.start).map_err(too_large)?,
            length: u32::try_from(self.pos.saturating_sub(open.start)).map_err(too_large)?,
            records,
        };
        let given = self.buf.len();
        let small = MapFileError::BufferTooSmall {
            needed: padded,
            given,
        };
        self.buf.get_mut(self.pos..padded).ok_or(small)?.fill(0);
        entry.write(self.buf, self.ended).ok_or(small)?;
        self.pos = padded;
        self.ended += 1;
        self.open = None;
        Ok(())
    }

    /// Writes the total length and the CRC-32 and returns the file's length: the file is
    /// `buf[..n]`. Every section `new` was told of must have ended.
    pub fn finish(self) -> Result<usize, MapFileError> {
        if self.open.is_some() {
            return Err(MapFileError::WriterMisuse("finish with a section open"));
        }
        if self.ended != self.sections {
            return Err(MapFileError::WriterMisuse(
                "finish before every section `new` was told of was written",
            ));
        }
        self.room_for(self.pos)?;
        let total = self
            .pos
            .checked_add(CRC_BYTES)
            .ok_or(MapFileError::TooLarge)?;
        let total32 = u32::try_from(total).map_err(|_| MapFileError::TooLarge)?;
        let given = self.buf.len();
        let small = MapFileError::BufferTooSmall {
            needed: total,
            given,
        };
        put_at(self.buf, 12, &total32.to_le_bytes()).ok_or(small)?;
        let crc = crc32(self.buf.get(..self.pos).ok_or(small)?);
        put_at(self.buf, self.pos, &crc.to_le_bytes()).ok_or(small)?;
        Ok(total)
    }
}

#[cfg(test)]
mod tests {
    use super::super::file_bytes;
    use super::*;

    #[test]
    fn writes_the_documented_bytes() {
        let mut buf = [0xAAu8; 64];
        let mut w = MapWriter::new(&mut buf, 1).unwrap();
        w.begin_section(*b"ABCD").unwrap();
        w.put_u16(0x0201).unwrap();
        w.put_u8(3).unwrap();
        w.end_section(1).unwrap();
        let n = w.finish().unwrap();
        assert_eq!(n, 44);
        assert_eq!(Some(n), file_bytes(&[3]));
        let f = &buf[..n];
        assert_eq!(&f[..8], b"SLAMMAP\0");
        assert_eq!(&f[8..12], &[1, 0, 0, 0]);
        assert_eq!(&f[12..16], &44u32.to_le_bytes());
        assert_eq!(&f[16..20], &1u32.to_le_bytes());
        assert_eq!(&f[20..24], b"ABCD");
        assert_eq!(&f[24..28], &36u32.to_le_bytes());
        assert_eq!(&f[28..32], &3u32.to_le_bytes());
        assert_eq!(&f[32..36], &1u32.to_le_bytes());
        assert_eq!(&f[36..40], &[1, 2, 3, 0]);
        assert_eq!(&f[40..44], &crc32(&f[..40]).to_le_bytes());
    }

    #[test]
    fn a_full_buffer_refuses_without_writing() {
        let mut buf = [0u8; 44];
        let mut w = MapWriter::new(&mut buf, 1).unwrap();
        w.begin_section(*b"DATA").unwrap();
        w.put_u32(7).unwrap();
        assert_eq!(
            w.put_u32(8),
            Err(MapFileError::BufferTooSmall {
                needed: 48,
                given: 44
            })
        );
        assert_eq!(w.bytes_used(), 40);
        w.end_section(1).unwrap();
        assert_eq!(w.finish(), Ok(44));
    }

    #[test]
    fn too_small_or_too_many() {
        let mut buf = [0u8; 23];
        assert_eq!(
            MapWriter::new(&mut buf, 0).err(),
            Some(MapFileError::BufferTooSmall {
                needed: 24,
                given: 23
            })
        );
        assert_eq!(
            MapWriter::new(&mut buf, MAX_SECTIONS + 1).err(),
            Some(MapFileError::TooManySections {
                count: MAX_SECTIONS + 1,
                max: MAX_SECTIONS
            })
        );
    }

    #[test]
    fn calls_out_of_order_are_refused() {
        let mut buf = [0u8; 128];
        let mut w = MapWriter::new(&mut buf, 2).unwrap();
        assert!(matches!(w.put_u8(1), Err(MapFileError::WriterMisuse(_))));
        assert!(matches!(
            w.end_section(0),
            Err(MapFileError::WriterMisuse(_))
        ));
        assert_eq!(
            w.begin_section([b'A', 0, b'C', b'D']),
            Err(MapFileError::BadTag([b'A', 0, b'C', b'D']))
        );
        w.begin_section(*b"ONE ").unwrap();
        assert!(matches!(
            w.begin_section(*b"TWO "),
            Err(MapFileError::WriterMisuse(_))
        ));
        w.end_section(0).unwrap();
        assert_eq!(
            w.begin_section(*b"ONE "),
            Err(MapFileError::DuplicateSection(*b"ONE "))
        );
        w.begin_section(*b"TWO ").unwrap();
        w.end_section(0).unwrap();
        assert!(matches!(
            w.begin_section(*b"3333"),
            Err(MapFileError::WriterMisuse(_))
        ));
        assert!(w.finish().is_ok());

        let mut buf = [0u8; 128];
        let w = MapWriter::new(&mut buf, 1).unwrap();
        assert!(matches!(w.finish(), Err(MapFileError::WriterMisuse(_))));
        let mut buf = [0u8; 128];
        let mut w = MapWriter::new(&mut buf, 1).unwrap();
        w.begin_section(*b"OPEN").unwrap();
        assert!(matches!(w.finish(), Err(MapFileError::WriterMisuse(_))));
    }
}
