//! Whole-file tests: round trips, and every truncation, bit flip and malformed table refused.

use super::codec::Entry;
use super::*;

/// A file of 3 sections of mixed values, in `buf`; returns its length.
fn three_sections(buf: &mut [u8]) -> usize {
    let mut w = MapWriter::new(buf, 3).unwrap();
    w.begin_section(*b"KFRM").unwrap();
    for k in 0..3u32 {
        w.put_u32(k * 1000).unwrap();
        w.put_i32(-7 - i32::try_from(k).unwrap()).unwrap();
        w.put_f32(0.25 * k as f32 - 1.5).unwrap();
        w.put_u8(u8::try_from(k).unwrap() | 0x80).unwrap();
    }
    w.end_section(3).unwrap();
    w.begin_section(*b"PNTS").unwrap();
    w.put_u16(0xBEEF).unwrap();
    w.put_f32(f32::MIN_POSITIVE).unwrap();
    w.put_f32(-0.0).unwrap();
    w.put_i32(i32::MIN).unwrap();
    w.end_section(1).unwrap();
    w.begin_section(*b"NAME").unwrap();
    w.put_bytes(b"lab, 2nd floor").unwrap();
    w.end_section(1).unwrap();
    w.finish().unwrap()
}

fn valid_file() -> Vec<u8> {
    let mut buf = vec![0u8; 256];
    let n = three_sections(&mut buf);
    buf.truncate(n);
    buf
}

/// A small file (one 3-byte section) for the bit-flip test.
fn small_file() -> Vec<u8> {
    let mut buf = vec![0u8; 64];
    let mut w = MapWriter::new(&mut buf, 1).unwrap();
    w.begin_section(*b"TINY").unwrap();
    w.put_bytes(&[0x5A, 0x00, 0xFF]).unwrap();
    w.end_section(1).unwrap();
    let n = w.finish().unwrap();
    buf.truncate(n);
    buf
}

/// Writes a new CRC after an edit, so that only the edit is wrong.
fn recrc(file: &mut [u8]) {
    let at = file.len() - CRC_BYTES;
    let c = crc32(&file[..at]);
    file[at..].copy_from_slice(&c.to_le_bytes());
}

fn entry(file: &[u8], i: usize) -> Entry {
    Entry::read(file, i).unwrap()
}

fn set_entry(file: &mut [u8], i: usize, e: Entry) {
    e.write(file, i).unwrap();
    recrc(file);
}

#[test]
fn three_sections_round_trip() {
    let file = valid_file();
    assert_eq!(Some(file.len()), file_bytes(&[39, 14, 14]));
    let map = MapReader::parse(&file).unwrap();
    assert_eq!(map.version(), FORMAT_VERSION);
    assert_eq!(map.section_count(), 3);
    let tags: Vec<[u8; 4]> = map.sections().map(|s| s.tag).collect();
    assert_eq!(tags, [*b"KFRM", *b"PNTS", *b"NAME"]);

    let k = map.section(*b"KFRM").unwrap();
    assert_eq!((k.records, k.bytes().len()), (3, 39));
    let mut r = k.reader();
    for i in 0..3u32 {
        assert_eq!(r.get_u32(), Ok(i * 1000));
        assert_eq!(r.get_i32(), Ok(-7 - i32::try_from(i).unwrap()));
        assert_eq!(r.get_f32(), Ok(0.25 * i as f32 - 1.5));
        assert_eq!(r.get_u8(), Ok(u8::try_from(i).unwrap() | 0x80));
    }
    r.finish().unwrap();

    let p = map.section(*b"PNTS").unwrap();
    let mut r = p.reader();
    assert_eq!(r.get_u16(), Ok(0xBEEF));
    assert_eq!(r.get_f32(), Ok(f32::MIN_POSITIVE));
    let z = r.get_f32().unwrap();
    assert!(z == 0.0 && z.is_sign_negative());
    assert_eq!(r.get_i32(), Ok(i32::MIN));
    r.finish().unwrap();

    let mut r = map.section(*b"NAME").unwrap().reader();
    assert_eq!(r.get_bytes(14), Ok(&b"lab, 2nd floor"[..]));
    r.finish().unwrap();

    // Offsets: right after the table, then each aligned after the previous.
    let table_end = HEADER_BYTES + 3 * TABLE_ENTRY_BYTES;
    assert_eq!(entry(&file, 0).offset as usize, table_end);
    assert_eq!(entry(&file, 1).offset as usize, table_end + 40);
    assert_eq!(entry(&file, 2).offset as usize, table_end + 56);
    assert_eq!(file.len(), table_end + 72 + CRC_BYTES);
    // zlib's CRC of everything but the trailer.
    let n = file.len();
    assert_eq!(&file[n - 4..], &crc32(&file[..n - 4]).to_le_bytes());
}

#[test]
fn every_truncation_is_refused() {
    let file = valid_file();
    for len in 0..file.len() {
        match MapReader::parse(&file[..len]) {
            Err(MapFileError::Truncated { declared, actual }) => {
                assert_eq!((declared as usize, actual), (file.len(), len));
            }
            Err(MapFileError::TooShort { actual }) => {
                assert!(actual < HEADER_BYTES && actual == len, "{len}");
            }
            other => panic!("a {len}-byte prefix gave {other:?}"),
        }
    }
    // A longer buffer is refused too.
    let mut longer = file.clone();
    longer.push(0);
    assert_eq!(
        MapReader::parse(&longer).err(),
        Some(MapFileError::TrailingBytes {
            declared: u32::try_from(file.len()).unwrap(),
            actual: file.len() + 1
        })
    );
    assert!(MapReader::parse(&file).is_ok());
}

#[test]
fn every_bit_flip_is_refused() {
    let file = small_file();
    assert!(MapReader::parse(&file).is_ok());
    let mut corrupted = 0;
    for byte in 0..file.len() {
        for bit in 0..8 {
            let mut f = file.clone();
            f[byte] ^= 1 << bit;
            match MapReader::parse(&f) {
                Ok(_) => panic!("flipping bit {bit} of byte {byte} went unnoticed"),
                Err(MapFileError::Corrupted { .. }) => corrupted += 1,
                Err(
                    MapFileError::BadMagic
                    | MapFileError::UnsupportedVersion { .. }
                    | MapFileError::Truncated { .. }
                    | MapFileError::TrailingBytes { .. },
                ) => assert!(byte < 16, "byte {byte} bit {bit}"),
                Err(e) => panic!("byte {byte} bit {bit}: unexpected {e:?}"),
            }
        }
    }
    // Everything but magic, version and length is caught by the CRC.
    assert_eq!(corrupted, (file.len() - 14) * 8);
}

#[test]
fn bad_headers_are_refused() {
    assert_eq!(
        MapReader::parse(b"SLAMMAX\0").err(),
        Some(MapFileError::BadMagic)
    );
    assert_eq!(MapReader::parse(b"PK").err(), Some(MapFileError::BadMagic));
    let mut f = valid_file();
    f[8] = 2;
    assert_eq!(
        MapReader::parse(&f).err(),
        Some(MapFileError::UnsupportedVersion {
            found: 2,
            supported: 1
        })
    );
    let mut f = valid_file();
    f[10] = 1;
    recrc(&mut f);
    assert!(matches!(
        MapReader::parse(&f),
        Err(MapFileError::BadHeader(_))
    ));
    // A length too short for the CRC, the length field agreeing.
    let mut f = valid_file()[..20].to_vec();
    f[12..16].copy_from_slice(&20u32.to_le_bytes());
    assert!(matches!(
        MapReader::parse(&f),
        Err(MapFileError::BadHeader(_))
    ));
}

/// Parses `f` and returns the [`MapFileError::BadSectionTable`] message.
fn table_error(f: &[u8]) -> &'static str {
    match MapReader::parse(f) {
        Err(MapFileError::BadSectionTable(what)) => what,
        other => panic!("expected a section table error, got {other:?}"),
    }
}

#[test]
fn malformed_tables_with_valid_crcs_are_refused() {
    let file = valid_file();

    // Overlapping sections: the second starts inside the first.
    let mut f = file.clone();
    let mut e = entry(&f, 1);
    e.offset -= 8;
    set_entry(&mut f, 1, e);
    assert!(table_error(&f).contains("overlap"));

    // The first section starts inside the table.
    let mut f = file.clone();
    let mut e = entry(&f, 0);
    e.offset -= 4;
    e.length += 4;
    set_entry(&mut f, 0, e);
    assert!(table_error(&f).contains("inside the header"));

    // Offsets and lengths out of bounds.
    for (offset, length) in [
        (u32::MAX, 4),
        (u32::MAX - 3, 4),
        (4096, 0),
        (68, u32::MAX),
        (68, 1000),
    ] {
        let mut f = file.clone();
        let mut e = entry(&f, 0);
        e.offset = offset;
        e.length = length;
        set_entry(&mut f, 0, e);
        assert!(table_error(&f).contains("outside"), "{offset} {length}");
    }

    // An unaligned offset.
    let mut f = file.clone();
    let mut e = entry(&f, 2);
    e.offset += 1;
    e.length -= 1;
    set_entry(&mut f, 2, e);
    assert!(table_error(&f).contains("multiple of 4"));

    // A gap: the second section moved up by 4 and shortened to keep in bounds.
    let mut f = file.clone();
    let mut e = entry(&f, 1);
    e.offset += 4;
    e.length -= 4;
    set_entry(&mut f, 1, e);
    assert!(table_error(&f).contains("gap"));

    // A last section shorter than the space before the CRC: 14 bytes to 12 leaves 4 bytes
    // unaccounted for; 14 to 10 makes 2 nonzero bytes its padding.
    let mut f = file.clone();
    let mut e = entry(&f, 2);
    e.length -= 2;
    set_entry(&mut f, 2, e);
    assert!(table_error(&f).contains("and the CRC"));
    e.length -= 2;
    set_entry(&mut f, 2, e);
    assert!(table_error(&f).contains("padding"));

    // Nonzero padding (section KFRM has 39 bytes, 1 of padding).
    let mut f = file.clone();
    let pad = entry(&f, 0).offset as usize + 39;
    f[pad] = 1;
    recrc(&mut f);
    assert!(table_error(&f).contains("padding"));

    // A duplicate tag.
    let mut f = file.clone();
    let mut e = entry(&f, 2);
    e.tag = *b"KFRM";
    set_entry(&mut f, 2, e);
    assert!(table_error(&f).contains("same tag"));

    // A tag that is not printable.
    let mut f = file.clone();
    let mut e = entry(&f, 1);
    e.tag = [b'P', 0, b'T', b'S'];
    set_entry(&mut f, 1, e);
    assert!(table_error(&f).contains("printable"));

    // Section counts: huge, past MAX_SECTIONS, and just too many for the table to fit.
    for (count, expected) in [
        (u32::MAX, "MAX_SECTIONS"),
        (257, "MAX_SECTIONS"),
        (100, "runs past"),
        (4, "inside the header or the section table"),
    ] {
        let mut f = file.clone();
        f[16..20].copy_from_slice(&count.to_le_bytes());
        recrc(&mut f);
        let what = table_error(&f);
        assert!(what.contains(expected), "{count}: {what}");
    }
    // Fewer sections than payloads: the table ends early, the rest is unaccounted for.
    let mut f = file.clone();
    f[16..20].copy_from_slice(&2u32.to_le_bytes());
    recrc(&mut f);
    assert!(table_error(&f).contains("gap"));
}

#[test]
fn errors_never_panic_on_random_edits() {
    // Random multi-byte edits, CRC fixed up or not: always a clean Ok or Err.
    let file = valid_file();
    let mut rng = crate::geometry::random::XorShift32::new(0x5eed);
    for round in 0..3000 {
        let mut f = file.clone();
        for _ in 0..1 + rng.next_u32() % 4 {
            let at = rng.next_u32() as usize % f.len();
            f[at] = rng.next_u32() as u8;
        }
        if round % 2 == 0 {
            recrc(&mut f);
        }
        if let Ok(map) = MapReader::parse(&f) {
            for s in map.sections() {
                let mut r = s.reader();
                while r.get_u8().is_ok() {}
                r.finish().unwrap();
            }
        }
    }
}

#[test]
fn file_bytes_sizes_buffers() {
    assert_eq!(file_bytes(&[]), Some(24));
    assert_eq!(file_bytes(&[1]), Some(44));
    assert_eq!(file_bytes(&[4, 5, 0]), Some(24 + 48 + 4 + 8));
    assert_eq!(file_bytes(&[usize::MAX]), None);
    assert_eq!(file_bytes(&[u32::MAX as usize]), None);
    assert_eq!(file_bytes(&[0; MAX_SECTIONS + 1]), None);
    const N: usize = match file_bytes(&[3, 14]) {
        Some(n) => n,
        None => 0,
    };
    let mut buf = [0u8; N];
    let mut w = MapWriter::new(&mut buf, 2).unwrap();
    w.begin_section(*b"AAAA").unwrap();
    w.put_bytes(&[1, 2, 3]).unwrap();
    w.end_section(1).unwrap();
    w.begin_section(*b"BBBB").unwrap();
    w.put_bytes(&[7; 14]).unwrap();
    w.end_section(1).unwrap();
    assert_eq!(w.finish(), Ok(N));
}
