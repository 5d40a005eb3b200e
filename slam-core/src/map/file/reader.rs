//! [`MapReader`]: checks a whole map file, then hands out its sections; [`SectionReader`]
//! reads a section's values in order.

use super::codec::{align_up, array, entry_offset, tag_is_printable, u16_at, u32_at, Entry};
use super::crc32::crc32;
use super::{MapFileError, CRC_BYTES, FORMAT_VERSION, HEADER_BYTES, MAGIC, MAX_SECTIONS};

/// A map file whose every byte has been checked (module docs): magic, version, length, CRC
/// and section table. Borrows the bytes; reading a section copies nothing.
#[derive(Debug, Clone, Copy)]
pub struct MapReader<'a> {
    /// The whole file, CRC included.
    bytes: &'a [u8],
    version: u16,
    sections: usize,
}

/// One section of a [`MapReader`]'s file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Section<'a> {
    /// The section's tag.
    pub tag: [u8; 4],
    /// Records in the section, as its writer counted them.
    pub records: u32,
    /// The payload, padding excluded.
    bytes: &'a [u8],
}

/// Reads a section's payload front to back. A read past the end fails with
/// [`MapFileError::SectionOverrun`] and reads nothing; [`SectionReader::finish`] fails with
/// [`MapFileError::SectionUnderrun`] when bytes are left.
#[derive(Debug, Clone)]
pub struct SectionReader<'a> {
    tag: [u8; 4],
    bytes: &'a [u8],
    pos: usize,
}

/// The section table error for `what`.
const fn table(what: &'static str) -> MapFileError {
    MapFileError::BadSectionTable(what)
}

impl<'a> MapReader<'a> {
    /// Checks `bytes`, which must be exactly one map file, and returns a reader over it.
    ///
    /// The checks, in order: the magic ([`MapFileError::BadMagic`]), a whole header
    /// ([`MapFileError::TooShort`]), the version ([`MapFileError::UnsupportedVersion`]), the
    /// declared length against `bytes.len()` ([`MapFileError::Truncated`],
    /// [`MapFileError::TrailingBytes`]), the CRC-32 ([`MapFileError::Corrupted`]), the
    /// reserved field ([`MapFileError::BadHeader`]) and the section table
    /// ([`MapFileError::BadSectionTable`]: in bounds, tags printable and distinct, each
    /// payload aligned, where the one before it ends, zero padding, the last one ending at
    /// the CRC).
    pub fn parse(bytes: &'a [u8]) -> Result<Self, MapFileError> {
        let magic_len = bytes.len().min(MAGIC.len());
        if bytes.get(..magic_len) != MAGIC.get(..magic_len) {
            return Err(MapFileError::BadMagic);
        }
        let (Some(version), Some(reserved), Some(declared), Some(count)) = (
            u16_at(bytes, 8),
            u16_at(bytes, 10),
            u32_at(bytes, 12),
            u32_at(bytes, 16),
        ) else {
            return Err(MapFileError::TooShort {
                actual: bytes.len(),
            });
        };
        if version != FORMAT_VERSION {
            return Err(MapFileError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let actual = bytes.len();
        let declared_len = usize::try_from(declared).unwrap_or(usize::MAX);
        if declared_len > actual {
            return Err(MapFileError::Truncated { declared, actual });
        }
        if declared_len < actual {
            return Err(MapFileError::TrailingBytes { declared, actual });
        }
        let crc_at = actual
            .checked_sub(CRC_BYTES)
            .filter(|&c| c >= HEADER_BYTES)
            .ok_or(MapFileError::BadHeader(
                "the length leaves no room for the CRC",
            ))?;
        let (Some(body), Some(stored)) = (bytes.get(..crc_at), u32_at(bytes, crc_at)) else {
            return Err(MapFileError::BadHeader(
                "the length leaves no room for the CRC",
            ));
        };
        let computed = crc32(body);
        if stored != computed {
            return Err(MapFileError::Corrupted {
                stored_crc: stored,
                computed_crc: computed,
            });
        }
        if reserved != 0 {
            return Err(MapFileError::BadHeader("the reserved field is not zero"));
        }
        let sections = usize::try_from(count)
            .ok()
            .filter(|&n| n <= MAX_SECTIONS)
            .ok_or(table("more sections than MAX_SECTIONS"))?;
        check_table(body, sections)?;
        Ok(Self {
            bytes,
            version,
            sections,
        })
    }

    /// The file's format version ([`super::FORMAT_VERSION`]: parse refuses others).
    pub fn version(&self) -> u16 {
        self.version
    }

    /// The file's length in bytes, the CRC included.
    pub fn file_len(&self) -> usize {
        self.bytes.len()
    }

    /// Sections in the file.
    pub fn section_count(&self) -> usize {
        self.sections
    }

    /// Section `index` in table order (`None` past the last).
    pub fn section_at(&self, index: usize) -> Option<Section<'a>> {
        if index >= self.sections {
            return None;
        }
        let e = Entry::read(self.bytes, index)?;
        let start = usize::try_from(e.offset).ok()?;
        let end = start.checked_add(usize::try_from(e.length).ok()?)?;
        Some(Section {
            tag: e.tag,
            records: e.records,
            bytes: self.bytes.get(start..end)?,
        })
    }

    /// The sections in table order (the order they were written).
    pub fn sections(&self) -> impl Iterator<Item = Section<'a>> + 'a {
        let r = *self;
        (0..r.sections).filter_map(move |i| r.section_at(i))
    }

    /// The section `tag`, or [`MapFileError::MissingSection`].
    pub fn section(&self, tag: [u8; 4]) -> Result<Section<'a>, MapFileError> {
        self.sections()
            .find(|s| s.tag == tag)
            .ok_or(MapFileError::MissingSection(tag))
    }
}

/// Checks the section table of `body` (the file without its CRC), which has `sections`
/// entries (at most [`MAX_SECTIONS`]).
fn check_table(body: &[u8], sections: usize) -> Result<(), MapFileError> {
    let table_end = entry_offset(sections)
        .filter(|&e| e <= body.len())
        .ok_or(table("the section table runs past the end of the file"))?;
    // Where the next payload must start.
    let mut expected = table_end;
    for i in 0..sections {
        let e = Entry::read(body, i).ok_or(table("the section table runs past the end"))?;
        if !tag_is_printable(e.tag) {
            return Err(table("a tag is not 4 printable ASCII characters"));
        }
        for j in 0..i {
            if Entry::read(body, j).is_some_and(|o| o.tag == e.tag) {
                return Err(table("two sections have the same tag"));
            }
        }
        let outside = table("a section lies outside the file");
        let start = usize::try_from(e.offset).map_err(|_| outside)?;
        let len = usize::try_from(e.length).map_err(|_| outside)?;
        let end = start
            .checked_add(len)
            .filter(|&end| end <= body.len())
            .ok_or(outside)?;
        if align_up(start) != Some(start) {
            return Err(table("a section offset is not a multiple of 4"));
        }
        if start < expected {
            return Err(table(if i == 0 {
                "a section starts inside the header or the section table"
            } else {
                "sections overlap or are out of table order"
            }));
        }
        if start > expected {
            return Err(table("a gap before a section"));
        }
        let padded = align_up(end).filter(|&p| p <= body.len()).ok_or(outside)?;
        let padding = body.get(end..padded).ok_or(outside)?;
        if padding.iter().any(|&b| b != 0) {
            return Err(table("a section's padding is not zero"));
        }
        expected = padded;
    }
    if expected != body.len() {
        return Err(table("bytes between the last section and the CRC"));
    }
    Ok(())
}

impl<'a> Section<'a> {
    /// The payload, padding excluded.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// A reader at the start of the payload.
    pub fn reader(&self) -> SectionReader<'a> {
        SectionReader {
            tag: self.tag,
            bytes: self.bytes,
            pos: 0,
        }
    }
}

impl<'a> SectionReader<'a> {
    /// The tag of the section being read.
    pub fn tag(&self) -> [u8; 4] {
        self.tag
    }

    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left to read.
    pub fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }

    /// The next `n` bytes.
    pub fn get_bytes(&mut self, n: usize) -> Result<&'a [u8], MapFileError> {
        let overrun = MapFileError::SectionOverrun {
            tag: self.tag,
            wanted: n,
            left: self.remaining(),
        };
        let end = self.pos.checked_add(n).ok_or(overrun)?;
        let out = self.bytes.get(self.pos..end).ok_or(overrun)?;
        self.pos = end;
        Ok(out)
    }

    fn get_array<const N: usize>(&mut self) -> Result<[u8; N], MapFileError> {
        let overrun = MapFileError::SectionOverrun {
            tag: self.tag,
            wanted: N,
            left: self.remaining(),
        };
        let out = array(self.bytes, self.pos).ok_or(overrun)?;
        self.pos = self.pos.checked_add(N).ok_or(overrun)?;
        Ok(out)
    }

    /// The next byte.
    pub fn get_u8(&mut self) -> Result<u8, MapFileError> {
        self.get_array().map(u8::from_le_bytes)
    }

    /// The next `u16`, little endian.
    pub fn get_u16(&mut self) -> Result<u16, MapFileError> {
        self.get_array().map(u16::from_le_bytes)
    }

    /// The next `u32`, little endian.
    pub fn get_u32(&mut self) -> Result<u32, MapFileError> {
        self.get_array().map(u32::from_le_bytes)
    }

    /// The next `i32`, little endian two's complement.
    pub fn get_i32(&mut self) -> Result<i32, MapFileError> {
        self.get_array().map(i32::from_le_bytes)
    }

    /// The next `f32` from its IEEE 754 bits, little endian.
    pub fn get_f32(&mut self) -> Result<f32, MapFileError> {
        self.get_array()
            .map(|b| f32::from_bits(u32::from_le_bytes(b)))
    }

    /// The error for record `record` of this section holding a bad value (`what`), for
    /// decoders of the records.
    pub fn bad_record(&self, record: u32, what: &'static str) -> MapFileError {
        MapFileError::BadRecord {
            tag: self.tag,
            record,
            what,
        }
    }

    /// Ends the read: fails with [`MapFileError::SectionUnderrun`] when bytes are left.
    pub fn finish(self) -> Result<(), MapFileError> {
        match self.remaining() {
            0 => Ok(()),
            left => Err(MapFileError::SectionUnderrun {
                tag: self.tag,
                left,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::MapWriter;
    use super::*;

    fn one_section(payload: &[u8]) -> ([u8; 64], usize) {
        let mut buf = [0u8; 64];
        let mut w = MapWriter::new(&mut buf, 1).unwrap();
        w.begin_section(*b"KFRM").unwrap();
        w.put_bytes(payload).unwrap();
        w.end_section(2).unwrap();
        let n = w.finish().unwrap();
        (buf, n)
    }

    #[test]
    fn reads_past_the_end_name_the_tag() {
        let (buf, n) = one_section(&[1, 2, 3, 4, 5, 6]);
        let r = MapReader::parse(&buf[..n]).unwrap();
        let s = r.section(*b"KFRM").unwrap();
        assert_eq!(s.records, 2);
        let mut c = s.reader();
        assert_eq!(c.get_u32(), Ok(0x0403_0201));
        let e = c.get_u32().unwrap_err();
        assert_eq!(
            e,
            MapFileError::SectionOverrun {
                tag: *b"KFRM",
                wanted: 4,
                left: 2
            }
        );
        assert!(e.to_string().contains("KFRM"), "{e}");
        // The failed read consumed nothing.
        assert_eq!(c.position(), 4);
        assert_eq!(
            c.get_bytes(usize::MAX),
            Err(MapFileError::SectionOverrun {
                tag: *b"KFRM",
                wanted: usize::MAX,
                left: 2
            })
        );
        assert_eq!(c.get_u8(), Ok(5));
        let left = c.clone().finish().unwrap_err();
        assert_eq!(
            left,
            MapFileError::SectionUnderrun {
                tag: *b"KFRM",
                left: 1
            }
        );
        assert!(left.to_string().contains("KFRM"), "{left}");
        assert_eq!(c.get_u8(), Ok(6));
        assert_eq!(c.remaining(), 0);
        assert_eq!(c.finish(), Ok(()));
    }

    #[test]
    fn bad_records_and_missing_sections_name_the_tag() {
        let (buf, n) = one_section(&[9]);
        let r = MapReader::parse(&buf[..n]).unwrap();
        assert_eq!(
            r.section(*b"NONE"),
            Err(MapFileError::MissingSection(*b"NONE"))
        );
        let c = r.section(*b"KFRM").unwrap().reader();
        let e = c.bad_record(1, "a NaN depth");
        assert_eq!(e.to_string(), "section \"KFRM\", record 1: a NaN depth");
        assert_eq!(r.section_count(), 1);
        assert!(r.section_at(1).is_none());
        assert_eq!(r.version(), 1);
        assert_eq!(r.file_len(), n);
    }

    #[test]
    fn empty_sections_and_empty_files_read() {
        let mut buf = [0u8; 64];
        let w = MapWriter::new(&mut buf, 0).unwrap();
        let n = w.finish().unwrap();
        assert_eq!(n, 24);
        let r = MapReader::parse(&buf[..n]).unwrap();
        assert_eq!(r.sections().count(), 0);

        let (buf, n) = one_section(&[]);
        let r = MapReader::parse(&buf[..n]).unwrap();
        let s = r.section(*b"KFRM").unwrap();
        assert!(s.bytes().is_empty());
        assert_eq!(s.reader().finish(), Ok(()));
    }
}
