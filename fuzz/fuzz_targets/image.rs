//! The PNG and JPEG decoding path of the dataset readers: the gray decoder, the depth
//! decoder and the header-only size, on the same bytes.
//!
//! An input whose first byte is odd has its PNG chunk checksums recomputed after that byte
//! (a mutated chunk otherwise fails its CRC before the decoder looks at it); the byte is
//! dropped either way.
//!
//! A panic inside the third-party decoders is no crash here: the decoding functions run them
//! under `catch_unwind` and return an error (zune-jpeg 0.5.15 asserts in its AVX2 upsampler on
//! some corrupt progressive JPEGs, `corpus/image/zune-progressive-panic.jpg`). Every other
//! panic, and one that escapes the decoding functions, aborts as libFuzzer's hook does.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::image::{decode_depth, decode_gray, decode_size};

/// The CRC-32 of PNG chunks (ISO 3309, reflected polynomial 0xEDB88320), bit by bit.
fn crc32(parts: &[&[u8]]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for part in parts {
        for &b in *part {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
    }
    !c
}

/// Rewrites the CRC of every complete chunk after the 8-byte PNG signature.
fn fix_crcs(bytes: &mut [u8]) {
    let mut pos = 8usize;
    while let Some(len) = bytes.get(pos..pos + 4) {
        let len = u32::from_be_bytes([len[0], len[1], len[2], len[3]]) as usize;
        let body = pos + 4;
        let Some(end) = body.checked_add(4 + len) else {
            return;
        };
        if end + 4 > bytes.len() {
            return;
        }
        let crc = crc32(&[&bytes[body..end]]);
        bytes[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        pos = end + 4;
    }
}

/// Source paths of the decoders whose panics the decoding functions turn into errors.
const DECODERS: [&str; 6] = [
    "/zune-jpeg-",
    "/zune-core-",
    "/png-",
    "/fdeflate-",
    "/miniz_oxide-",
    "/flate2-",
];

/// Keeps libFuzzer's aborting panic hook for every panic but those raised in [`DECODERS`].
fn quiet_decoder_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let abort = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let in_decoder = info
                .location()
                .is_some_and(|l| DECODERS.iter().any(|d| l.file().contains(d)));
            if !in_decoder {
                abort(info);
            }
        }));
    });
}

fuzz_target!(|data: &[u8]| {
    quiet_decoder_panics();
    let Some((&flags, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if flags & 1 == 1 {
        fix_crcs(&mut bytes);
    }
    let path = Path::new("frame.png");
    let size = decode_size(path, &bytes);
    if let Ok(g) = decode_gray(path, &bytes) {
        assert_eq!(g.data.len(), g.width as usize * g.height as usize);
        assert_eq!(size.as_ref().ok(), Some(&(g.width, g.height)));
    }
    let invalid = (flags & 2 == 2).then_some(65535);
    if let Ok(d) = decode_depth(path, &bytes, 5000.0, invalid) {
        assert_eq!(d.data.len(), d.width as usize * d.height as usize);
        assert!(d.data.iter().all(|&m| (0.0..=13.2).contains(&m)));
        assert_eq!(size.as_ref().ok(), Some(&(d.width, d.height)));
    }
});
