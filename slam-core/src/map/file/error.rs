//! What can go wrong writing or reading a map file.

use core::fmt;

/// An error of [`super::MapWriter`], [`super::MapReader`] or a [`super::SectionReader`]. New
/// variants may be added: match with a `_` arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum MapFileError {
    /// The writer's buffer cannot hold what was asked (at least `needed` bytes, the trailing
    /// CRC included).
    BufferTooSmall {
        /// Bytes needed so far.
        needed: usize,
        /// Bytes of the buffer.
        given: usize,
    },
    /// The file would be longer than its `u32` lengths can say (4 GiB less one byte).
    TooLarge,
    /// The writer was asked for more sections than [`super::MAX_SECTIONS`].
    TooManySections {
        /// Sections asked for.
        count: usize,
        /// The most a file may hold.
        max: usize,
    },
    /// The bytes are shorter than the header, so not even the declared length can be read.
    TooShort {
        /// Bytes given.
        actual: usize,
    },
    /// The header declares more bytes than there are: the file was cut short.
    Truncated {
        /// Length the header declares.
        declared: u32,
        /// Bytes given.
        actual: usize,
    },
    /// There are more bytes than the header declares.
    TrailingBytes {
        /// Length the header declares.
        declared: u32,
        /// Bytes given.
        actual: usize,
    },
    /// The bytes do not start with [`super::MAGIC`]: not a map file.
    BadMagic,
    /// The file's format version is not the one this build reads.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
        /// Version this build reads ([`super::FORMAT_VERSION`]).
        supported: u16,
    },
    /// The CRC-32 stored at the end differs from the one of the bytes before it.
    Corrupted {
        /// CRC in the file's trailer.
        stored_crc: u32,
        /// CRC of the file's bytes.
        computed_crc: u32,
    },
    /// The header is malformed in a way the CRC does not catch; the string says how.
    BadHeader(&'static str),
    /// The section table is malformed; the string says how.
    BadSectionTable(&'static str),
    /// A section tag is not 4 printable ASCII characters (space to `~`).
    BadTag([u8; 4]),
    /// The writer was given the same tag twice.
    DuplicateSection([u8; 4]),
    /// The writer's calls came in the wrong order; the string says which.
    WriterMisuse(&'static str),
    /// The file has no section with this tag.
    MissingSection([u8; 4]),
    /// A read ran past the end of a section.
    SectionOverrun {
        /// Tag of the section.
        tag: [u8; 4],
        /// Bytes the read wanted.
        wanted: usize,
        /// Bytes left in the section.
        left: usize,
    },
    /// A section was finished with bytes left unread.
    SectionUnderrun {
        /// Tag of the section.
        tag: [u8; 4],
        /// Bytes left unread.
        left: usize,
    },
    /// A record of a section holds a value its decoder refuses; the string says which.
    BadRecord {
        /// Tag of the section.
        tag: [u8; 4],
        /// Index of the record in the section, from 0.
        record: u32,
        /// What is wrong with it.
        what: &'static str,
    },
    /// The file holds more of something than the storage it is loaded into has room for.
    TooBigForMap {
        /// What does not fit (e.g. `"keyframes"`).
        what: &'static str,
        /// How many the file holds.
        needed: usize,
        /// How many the storage holds.
        capacity: usize,
    },
}

/// Prints a tag as its characters, with `\xNN` for bytes that are not printable ASCII.
pub(super) struct Tag(pub(super) [u8; 4]);

impl fmt::Display for Tag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &b in &self.0 {
            if b.is_ascii_graphic() || b == b' ' {
                write!(f, "{}", char::from(b))?;
            } else {
                write!(f, "\\x{b:02x}")?;
            }
        }
        Ok(())
    }
}

impl fmt::Display for MapFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MapFileError::BufferTooSmall { needed, given } => write!(
                f,
                "map buffer too small: {given} bytes given, at least {needed} needed"
            ),
            MapFileError::TooLarge => write!(
                f,
                "map file too large: its lengths are u32, so it must stay under 4 GiB"
            ),
            MapFileError::TooManySections { count, max } => {
                write!(f, "too many sections: {count} asked for, at most {max}")
            }
            MapFileError::TooShort { actual } => write!(
                f,
                "truncated: the file has {actual} bytes, fewer than the {}-byte header",
                super::HEADER_BYTES
            ),
            MapFileError::Truncated { declared, actual } => write!(
                f,
                "truncated: the header says {declared} bytes, the file has {actual}"
            ),
            MapFileError::TrailingBytes { declared, actual } => write!(
                f,
                "trailing bytes: the header says {declared} bytes, the file has {actual}"
            ),
            MapFileError::BadMagic => {
                write!(f, "not a map file: it does not start with \"SLAMMAP\\0\"")
            }
            MapFileError::UnsupportedVersion { found, supported } => write!(
                f,
                "unsupported map format version {found}: this build reads version {supported}"
            ),
            MapFileError::Corrupted {
                stored_crc,
                computed_crc,
            } => write!(
                f,
                "corrupted: the file's CRC-32 is {stored_crc:08x}, its bytes give {computed_crc:08x}"
            ),
            MapFileError::BadHeader(what) => write!(f, "bad map header: {what}"),
            MapFileError::BadSectionTable(what) => write!(f, "bad section table: {what}"),
            MapFileError::BadTag(tag) => write!(
                f,
                "bad section tag \"{}\": expected 4 printable ASCII characters",
                Tag(tag)
            ),
            MapFileError::DuplicateSection(tag) => {
                write!(f, "section \"{}\" written twice", Tag(tag))
            }
            MapFileError::WriterMisuse(what) => write!(f, "map writer used out of order: {what}"),
            MapFileError::MissingSection(tag) => {
                write!(f, "the map file has no section \"{}\"", Tag(tag))
            }
            MapFileError::SectionOverrun { tag, wanted, left } => write!(
                f,
                "section \"{}\": a read of {wanted} bytes runs past its end ({left} left)",
                Tag(tag)
            ),
            MapFileError::SectionUnderrun { tag, left } => write!(
                f,
                "section \"{}\": {left} bytes left unread at its end",
                Tag(tag)
            ),
            MapFileError::BadRecord { tag, record, what } => {
                write!(f, "section \"{}\", record {record}: {what}", Tag(tag))
            }
            MapFileError::TooBigForMap {
                what,
                needed,
                capacity,
            } => write!(
                f,
                "the map file holds {needed} {what}, the map has room for {capacity}"
            ),
        }
    }
}

impl core::error::Error for MapFileError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_say_what_happened() {
        let e = MapFileError::Truncated {
            declared: 359_878,
            actual: 200_000,
        };
        assert_eq!(
            e.to_string(),
            "truncated: the header says 359878 bytes, the file has 200000"
        );
        let e = MapFileError::Corrupted {
            stored_crc: 0xac23_2435,
            computed_crc: 0xdbcf_acde,
        };
        assert_eq!(
            e.to_string(),
            "corrupted: the file's CRC-32 is ac232435, its bytes give dbcfacde"
        );
        let e = MapFileError::SectionOverrun {
            tag: *b"KFRM",
            wanted: 4,
            left: 2,
        };
        assert_eq!(
            e.to_string(),
            "section \"KFRM\": a read of 4 bytes runs past its end (2 left)"
        );
        assert_eq!(
            MapFileError::MissingSection([b'A', 0, 0xff, b' ']).to_string(),
            "the map file has no section \"A\\x00\\xff \""
        );
        assert_eq!(
            MapFileError::TooBigForMap {
                what: "keyframes",
                needed: 6,
                capacity: 4
            }
            .to_string(),
            "the map file holds 6 keyframes, the map has room for 4"
        );
        let dyn_err: &dyn core::error::Error = &e;
        assert!(dyn_err.source().is_none());
    }
}
