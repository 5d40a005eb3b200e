//! Little-endian fields at byte offsets, and the 16-byte section table entry. Every read is
//! checked: `None` when the field does not lie inside the bytes.

use super::{ALIGN, HEADER_BYTES, TABLE_ENTRY_BYTES};

/// `n` rounded up to a multiple of [`ALIGN`]; `None` on overflow.
pub(super) const fn align_up(n: usize) -> Option<usize> {
    match n.checked_add(ALIGN - 1) {
        Some(v) => Some(v / ALIGN * ALIGN),
        None => None,
    }
}

/// The `N` bytes at `at`.
pub(super) fn array<const N: usize>(bytes: &[u8], at: usize) -> Option<[u8; N]> {
    let end = at.checked_add(N)?;
    bytes.get(at..end)?.try_into().ok()
}

/// The little-endian `u16` at `at`.
pub(super) fn u16_at(bytes: &[u8], at: usize) -> Option<u16> {
    array(bytes, at).map(u16::from_le_bytes)
}

/// The little-endian `u32` at `at`.
pub(super) fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    array(bytes, at).map(u32::from_le_bytes)
}

/// Writes `value` at `at`; `None` when it does not fit.
pub(super) fn put_at(bytes: &mut [u8], at: usize, value: &[u8]) -> Option<()> {
    let end = at.checked_add(value.len())?;
    bytes.get_mut(at..end)?.copy_from_slice(value);
    Some(())
}

/// Where entry `index` of the section table starts.
pub(super) fn entry_offset(index: usize) -> Option<usize> {
    index
        .checked_mul(TABLE_ENTRY_BYTES)?
        .checked_add(HEADER_BYTES)
}

/// One section table entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Entry {
    /// The section's tag.
    pub(super) tag: [u8; 4],
    /// Where its payload starts, from the start of the file.
    pub(super) offset: u32,
    /// Its payload's bytes (padding excluded).
    pub(super) length: u32,
    /// Records in it, as its writer counted them.
    pub(super) records: u32,
}

impl Entry {
    /// Entry `index` of the table in `file`.
    pub(super) fn read(file: &[u8], index: usize) -> Option<Self> {
        let at = entry_offset(index)?;
        Some(Self {
            tag: array(file, at)?,
            offset: u32_at(file, at.checked_add(4)?)?,
            length: u32_at(file, at.checked_add(8)?)?,
            records: u32_at(file, at.checked_add(12)?)?,
        })
    }

    /// Writes the entry as entry `index` of the table in `file`.
    pub(super) fn write(&self, file: &mut [u8], index: usize) -> Option<()> {
        let at = entry_offset(index)?;
        put_at(file, at, &self.tag)?;
        put_at(file, at.checked_add(4)?, &self.offset.to_le_bytes())?;
        put_at(file, at.checked_add(8)?, &self.length.to_le_bytes())?;
        put_at(file, at.checked_add(12)?, &self.records.to_le_bytes())
    }
}

/// Whether `tag` is 4 printable ASCII characters (space to `~`).
pub(super) fn tag_is_printable(tag: [u8; 4]) -> bool {
    tag.iter().all(|&b| b.is_ascii_graphic() || b == b' ')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_outside_the_bytes_are_none() {
        let b = [1u8, 2, 3, 4, 5];
        assert_eq!(u16_at(&b, 0), Some(0x0201));
        assert_eq!(u32_at(&b, 1), Some(0x0504_0302));
        assert_eq!(u32_at(&b, 2), None);
        assert_eq!(u16_at(&b, usize::MAX), None);
        let mut m = [0u8; 3];
        assert_eq!(put_at(&mut m, 2, &[7, 8]), None);
        assert_eq!(m, [0, 0, 0]);
        assert_eq!(put_at(&mut m, usize::MAX, &[7]), None);
    }

    #[test]
    fn align_up_rounds_to_four() {
        assert_eq!(align_up(0), Some(0));
        assert_eq!(align_up(1), Some(4));
        assert_eq!(align_up(4), Some(4));
        assert_eq!(align_up(5), Some(8));
        assert_eq!(align_up(usize::MAX), None);
    }

    #[test]
    fn entries_round_trip() {
        let e = Entry {
            tag: *b"KFRM",
            offset: 0x0102_0304,
            length: 9,
            records: 3,
        };
        let mut file = [0u8; HEADER_BYTES + 2 * TABLE_ENTRY_BYTES];
        e.write(&mut file, 1).unwrap();
        assert_eq!(Entry::read(&file, 1), Some(e));
        assert_eq!(&file[36..40], b"KFRM");
        assert_eq!(&file[40..44], &[4, 3, 2, 1]);
        assert_eq!(Entry::read(&file, 2), None);
        assert_eq!(e.write(&mut file, 2), None);
    }
}
