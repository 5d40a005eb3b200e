//! A versioned binary container for saved maps, over byte slices and without a heap: on a host
//! the bytes go to a file, on a board to flash. [`MapWriter`] writes one into a buffer the
//! caller owns (size it with [`file_bytes`]); [`MapReader::parse`] checks every byte of one
//! before handing out its [`Section`]s, which a [`SectionReader`] reads value by value.
//!
//! ```
//! use slam_core::map::file::{file_bytes, MapReader, MapWriter};
//!
//! let mut buf = [0u8; 64];
//! assert!(file_bytes(&[8]).is_some_and(|n| n <= buf.len()));
//! let mut w = MapWriter::new(&mut buf, 1)?;
//! w.begin_section(*b"KFRM")?;
//! w.put_u32(7)?;
//! w.put_f32(0.5)?;
//! w.end_section(1)?;
//! let n = w.finish()?;
//!
//! let map = MapReader::parse(&buf[..n])?;
//! let keyframes = map.section(*b"KFRM")?;
//! let mut r = keyframes.reader();
//! assert_eq!((keyframes.records, r.get_u32()?, r.get_f32()?), (1, 7, 0.5));
//! r.finish()?;
//! # Ok::<(), slam_core::map::file::MapFileError>(())
//! ```
//!
//! # Format, version 1
//!
//! Every field is little endian. With `n` sections and payload lengths `len_0 .. len_{n-1}`:
//!
//! | bytes | content |
//! |---|---|
//! | 0-7 | magic [`MAGIC`], `SLAMMAP\0` (`53 4C 41 4D 4D 41 50 00`) |
//! | 8-9 | format version, `u16`, [`FORMAT_VERSION`] = 1 |
//! | 10-11 | reserved, `u16`, 0 |
//! | 12-15 | total length `L` of the file in bytes, the trailing CRC included, `u32` |
//! | 16-19 | section count `n`, `u32`, at most [`MAX_SECTIONS`] |
//! | 20 .. 20 + 16n | the section table: one 16-byte entry per section, below |
//! | 20 + 16n .. L - 4 | the payloads, in table order, each padded with zeros to a multiple of 4 bytes |
//! | L - 4 .. L | CRC-32 of bytes `0 .. L - 4`, `u32` ([`crc32()`]) |
//!
//! Entry `i` of the section table, at byte `20 + 16i`:
//!
//! | bytes | content |
//! |---|---|
//! | 0-3 | tag: 4 printable ASCII characters (space to `~`), e.g. `KFRM`; no two alike |
//! | 4-7 | offset of the payload from the start of the file, `u32` |
//! | 8-11 | length of the payload in bytes, padding excluded, `u32` |
//! | 12-15 | record count, `u32` (the writer's count; the container does not check it) |
//!
//! The payloads leave no gaps: the first starts right after the table (offset `20 + 16n`),
//! each next one at the previous offset plus its length rounded up to a multiple of 4, and
//! the last one's padded end is the CRC's offset `L - 4`. So every offset is a multiple of 4,
//! no two payloads overlap, and `L = 24 + 16n + Σ roundup4(len_i)` ([`file_bytes`]). What a
//! section's bytes mean is up to the code that writes it; they are read with the same
//! little-endian `u8`/`u16`/`u32`/`i32`/`f32` fields the writer offers (an `f32` as its IEEE 754
//! bits).
//!
//! The CRC is CRC-32 as IEEE 802.3, zlib and PNG compute it (reflected, polynomial
//! `0xEDB88320`, initial value and final xor `0xFFFFFFFF`), so `crc32` of zlib or Python's
//! `zlib.crc32(data[:-4])` checks a file on a host.
//!
//! [`MapReader::parse`] refuses a file unless all of this holds; it checks the magic, the
//! version, the length against the slice's, then the CRC, then the rest, so a file cut short
//! reads as [`MapFileError::Truncated`] and a changed byte as [`MapFileError::Corrupted`]
//! (or, in the magic, version or length fields, as the error of that field).

mod codec;
pub mod crc32;
pub mod error;
pub mod reader;
pub mod writer;

#[cfg(test)]
mod tests;

pub use crc32::{crc32, Crc32};
pub use error::MapFileError;
pub use reader::{MapReader, Section, SectionReader};
pub use writer::MapWriter;

/// The first 8 bytes of every map file.
pub const MAGIC: [u8; 8] = *b"SLAMMAP\0";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes of the header (magic, version, reserved, length, section count).
pub const HEADER_BYTES: usize = 20;
/// Bytes of one section table entry (tag, offset, length, record count).
pub const TABLE_ENTRY_BYTES: usize = 16;
/// Bytes of the trailing CRC-32.
pub const CRC_BYTES: usize = 4;
/// Payloads start at multiples of this many bytes.
pub const ALIGN: usize = 4;
/// The most sections a file may hold (bounds the reader's duplicate-tag check).
pub const MAX_SECTIONS: usize = 256;

/// Bytes of a file whose sections have these payload lengths (in bytes, padding excluded):
/// the buffer [`MapWriter`] needs. `None` when there are more than [`MAX_SECTIONS`] sections
/// or the file would not fit the format's `u32` lengths.
///
/// A `const fn`, so a firmware can size a `static` buffer with it.
pub const fn file_bytes(section_payload_lengths: &[usize]) -> Option<usize> {
    let n = section_payload_lengths.len();
    if n > MAX_SECTIONS {
        return None;
    }
    // n <= MAX_SECTIONS, so this cannot overflow.
    let mut total = HEADER_BYTES + n * TABLE_ENTRY_BYTES + CRC_BYTES;
    let mut rest = section_payload_lengths;
    while let [len, tail @ ..] = rest {
        let padded = match codec::align_up(*len) {
            Some(p) => p,
            None => return None,
        };
        total = match total.checked_add(padded) {
            Some(t) => t,
            None => return None,
        };
        rest = tail;
    }
    // Widening both sides to u64 loses nothing on any target.
    if total as u64 > u32::MAX as u64 {
        return None;
    }
    Some(total)
}
