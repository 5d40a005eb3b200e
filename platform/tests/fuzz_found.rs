//! Inputs the fuzz targets (`fuzz/`) crashed on, each fed to the function that crashed, and
//! what it must do instead. Each test names the target that found it.

use std::path::Path;

use platform::image::{decode_depth, decode_gray, decode_size, MAX_IMAGE_SIDE};

/// Found by `image`: a 100-byte PNG whose header claims 6 x 2,113,929,220 gray+alpha pixels.
/// Decoding allocated the 25 GB output buffer before reading any pixel, and the process
/// aborted ("memory allocation of 25367150640 bytes failed").
#[test]
fn png_claiming_a_huge_image_is_an_error_before_any_allocation() {
    const PNG: [u8; 100] = [
        0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44,
        0x52, 0x00, 0x00, 0x00, 0x06, 0x7e, 0x00, 0x00, 0x04, 0x08, 0x04, 0x00, 0x00, 0x00, 0x3f,
        0x6c, 0x9e, 0x8f, 0x00, 0x00, 0x00, 0x3f, 0x49, 0x44, 0x41, 0x54, 0x78, 0x01, 0x33, 0x00,
        0xcb, 0x01, 0x00, 0xff, 0x00, 0x1f, 0x3e, 0x5d, 0x7c, 0x9b, 0xba, 0xd9, 0xf8, 0x17, 0x36,
        0x55, 0x00, 0x74, 0x93, 0xb2, 0xa2, 0xc1, 0xe0, 0xff, 0x1e, 0x3d, 0x00, 0x5c, 0x7b, 0x9a,
        0xb9, 0xd8, 0xf7, 0x16, 0x35, 0x54, 0x73, 0x92, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82,
    ];
    let path = Path::new("huge.png");
    // The header alone is fine: the size is read without decoding.
    assert_eq!(decode_size(path, &PNG).unwrap(), (6, 2_113_929_220));
    let e = decode_gray(path, &PNG).unwrap_err().to_string();
    assert_eq!(
        e,
        "huge.png: image is 6x2113929220, expected 1 to 4096 pixels a side"
    );
    let e = decode_depth(path, &PNG, 5000.0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 1 to 4096 pixels a side"), "{e}");
}

/// The same limit for JPEG, whose decoder would allocate up to 16384 x 16384 x 3 bytes: the
/// image target's 16x16 gray seed with its frame header changed to 5000 x 4096.
#[test]
fn jpeg_claiming_a_huge_image_is_an_error() {
    // The seed starts with the image target's flag byte.
    let seed = &include_bytes!("../../fuzz/corpus/image/gray.jpg")[1..];
    let path = Path::new("huge.jpg");
    assert_eq!(decode_gray(path, seed).unwrap().data.len(), 16 * 16);
    let mut bytes = seed.to_vec();
    let sof = bytes
        .windows(2)
        .position(|w| w == [0xFF, 0xC0])
        .expect("a baseline frame header");
    // SOF0: marker, length (2), precision (1), height (2), width (2).
    bytes[sof + 5..sof + 7].copy_from_slice(&4096u16.to_be_bytes());
    bytes[sof + 7..sof + 9].copy_from_slice(&5000u16.to_be_bytes());
    assert_eq!(decode_size(path, &bytes).unwrap(), (5000, 4096));
    let e = decode_gray(path, &bytes).unwrap_err().to_string();
    assert_eq!(
        e,
        "huge.jpg: image is 5000x4096, expected 1 to 4096 pixels a side"
    );
    assert_eq!(MAX_IMAGE_SIDE, 4096);
}

/// Found by `image` in the long run: a 344-byte progressive JPEG of 8x8 pixels on which
/// zune-jpeg 0.5.15 fails an assertion in its AVX2 upsampler (`input.len() * 2 <=
/// scratch_space.len()`). The decoder runs under `catch_unwind`, so the panic is an error
/// naming the file and what was expected (the panic message is still printed to stderr).
/// Without AVX2 the decoder takes another path and the test only asks for a consistent answer.
#[test]
fn jpeg_the_decoder_panics_on_is_an_error() {
    // The corpus file starts with the image target's flag byte (0: nothing changed).
    let bytes = &include_bytes!("../../fuzz/corpus/image/zune-progressive-panic.jpg")[1..];
    let path = Path::new("bad.jpg");
    assert_eq!(decode_size(path, bytes).unwrap(), (8, 8));
    // The strict decoder (a corrupt stream is an error, not a gray image) now refuses the
    // stream before the upsampler panics; either way it is an error naming the file.
    let panicked =
        "bad.jpg: the JPEG decoder failed on this file, expected a JPEG image it can decode";
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        let e = decode_gray(path, bytes).unwrap_err().to_string();
        assert!(e == panicked || e.starts_with("bad.jpg: bad JPEG: "), "{e}");
        return;
    }
    match decode_gray(path, bytes) {
        Ok(g) => assert_eq!((g.width, g.height, g.data.len()), (8, 8, 64)),
        Err(e) => assert!(e.to_string().starts_with("bad.jpg: "), "{e}"),
    }
}
