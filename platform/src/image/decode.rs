//! Decoding: PNG and JPEG files to 8-bit gray, 16-bit gray depth PNGs to metres (the rules are in
//! the documentation of [`crate::image`]).

use std::path::Path;

use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

use crate::error::{Error, Result};
use crate::image::{DepthImage, GrayImage};

/// OpenCV's integer BT.601 luma of one 8-bit RGB pixel.
#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((r as u32 * 4899 + g as u32 * 9617 + b as u32 * 1868 + 8192) >> 14) as u8
}

/// Converts packed 8-bit pixels with `channels` channels (1 gray, 2 gray+alpha, 3 RGB,
/// 4 RGBA) to gray.
pub fn to_gray(pixels: &[u8], channels: usize) -> Vec<u8> {
    match channels {
        1 => pixels.to_vec(),
        2 => pixels.chunks_exact(2).map(|p| p[0]).collect(),
        n => pixels
            .chunks_exact(n)
            .map(|p| luma(p[0], p[1], p[2]))
            .collect(),
    }
}

/// The kind of an image file, from its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Png,
    Jpeg,
}

fn sniff(path: &Path, bytes: &[u8]) -> Result<Kind> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Ok(Kind::Png)
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        Ok(Kind::Jpeg)
    } else if bytes.is_empty() {
        Err(Error::invalid(
            path,
            "empty file, expected a PNG or JPEG image",
        ))
    } else {
        Err(Error::invalid(
            path,
            "not a PNG or JPEG image (expected the PNG or JPEG signature in its first bytes)",
        ))
    }
}

/// The largest image side decoded, in pixels: slam-core's (no frame larger can be tracked).
/// Checked on the header, before the pixels are allocated, so that a small file claiming a
/// huge image is an error instead of an allocation of gigabytes.
pub const MAX_IMAGE_SIDE: u32 = slam_core::config::MAX_IMAGE_DIM as u32;

/// [`MAX_IMAGE_SIDE`] as a `usize`.
const MAX_SIDE: usize = slam_core::config::MAX_IMAGE_DIM;

/// An error unless `width` x `height` is a size the tracker takes.
fn check_size(path: &Path, width: usize, height: usize) -> Result<()> {
    if (1..=MAX_SIDE).contains(&width) && (1..=MAX_SIDE).contains(&height) {
        Ok(())
    } else {
        Err(Error::invalid(
            path,
            format!("image is {width}x{height}, expected 1 to {MAX_SIDE} pixels a side"),
        ))
    }
}

/// A PNG's pixel format for people: `an 8-bit gray PNG`, `a 16-bit RGB PNG`, ...
fn png_format(bits: u8, color: png::ColorType) -> String {
    let color = match color {
        png::ColorType::Grayscale => "gray",
        png::ColorType::GrayscaleAlpha => "gray+alpha",
        png::ColorType::Rgb => "RGB",
        png::ColorType::Rgba => "RGBA",
        png::ColorType::Indexed => "palette",
    };
    let article = if bits == 8 { "an" } else { "a" };
    format!("{article} {bits}-bit {color} PNG")
}

/// The message of a PNG the decoder refused.
fn bad_png(path: &Path, e: png::DecodingError) -> Error {
    Error::invalid(
        path,
        format!("bad PNG: {e} (expected a complete, uncorrupted PNG image)"),
    )
}

/// The message of a JPEG the decoder refused.
fn bad_jpeg(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::invalid(
        path,
        format!("bad JPEG: {e} (expected a complete, uncorrupted JPEG image)"),
    )
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Runs a third-party decoder of `kind` (`PNG`, `JPEG`) so that a panic inside it becomes an
/// error (zune-jpeg 0.5.15 panics on some corrupt progressive JPEGs, `fuzz/README.md`).
fn guarded<T>(path: &Path, kind: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(Error::invalid(
            path,
            format!(
                "the {kind} decoder failed on this file, expected a {kind} image it can decode"
            ),
        ))
    })
}

/// Decoded PNG: pixels as stored (16-bit samples big-endian), channel count and bit depth.
struct RawPng {
    width: u32,
    height: u32,
    channels: usize,
    bits: u8,
    color: png::ColorType,
    data: Vec<u8>,
}

fn decode_png(path: &Path, bytes: &[u8], expand: bool) -> Result<RawPng> {
    guarded(path, "PNG", || {
        let bad = |e: png::DecodingError| bad_png(path, e);
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(if expand {
            png::Transformations::EXPAND
        } else {
            png::Transformations::IDENTITY
        });
        let mut reader = decoder.read_info().map_err(bad)?;
        let (width, height) = (reader.info().width, reader.info().height);
        check_size(path, width as usize, height as usize)?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| Error::invalid(path, "PNG too large"))?;
        let mut data = vec![0u8; size];
        let info = reader.next_frame(&mut data).map_err(bad)?;
        data.truncate(info.buffer_size());
        Ok(RawPng {
            width: info.width,
            height: info.height,
            channels: info.color_type.samples(),
            bits: info.bit_depth as u8,
            color: info.color_type,
            data,
        })
    })
}

fn decode_jpeg_gray(path: &Path, bytes: &[u8]) -> Result<GrayImage> {
    guarded(path, "JPEG", || {
        let bad = |e: zune_jpeg::errors::DecodeErrors| bad_jpeg(path, e);
        // Strict: a truncated or corrupt stream is an error, not an image filled with gray.
        // The header is read without the size limits so that our message names the size.
        let strict = DecoderOptions::default().set_strict_mode(true);
        let mut probe = JpegDecoder::new_with_options(ZCursor::new(bytes), strict);
        probe.decode_headers().map_err(bad)?;
        let header = probe.info().ok_or_else(|| bad_jpeg(path, "no header"))?;
        check_size(path, header.width as usize, header.height as usize)?;
        let options = strict.set_max_width(MAX_SIDE).set_max_height(MAX_SIDE);
        let gray_input = matches!(probe.input_colorspace(), Some(ColorSpace::Luma));
        let out = if gray_input {
            ColorSpace::Luma
        } else {
            ColorSpace::RGB
        };
        let options = options.jpeg_set_out_colorspace(out);
        let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
        let pixels = decoder.decode().map_err(bad)?;
        let info = decoder.info().ok_or_else(|| bad_jpeg(path, "no header"))?;
        let (width, height) = (info.width as u32, info.height as u32);
        let channels = if gray_input { 1 } else { 3 };
        if pixels.len() != width as usize * height as usize * channels {
            return Err(bad_jpeg(path, "truncated pixel data"));
        }
        Ok(GrayImage {
            width,
            height,
            data: to_gray(&pixels, channels),
        })
    })
}

/// The width and height of a PNG or JPEG file, read from its header only.
pub fn image_size(path: &Path) -> Result<(u32, u32)> {
    let bytes = read_bytes(path)?;
    decode_size(path, &bytes)
}

/// The width and height of PNG or JPEG bytes, read from the header only; `path` is used in
/// messages only.
pub fn decode_size(path: &Path, bytes: &[u8]) -> Result<(u32, u32)> {
    match sniff(path, bytes)? {
        Kind::Png => guarded(path, "PNG", || {
            let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
            let reader = decoder.read_info().map_err(|e| bad_png(path, e))?;
            let info = reader.info();
            Ok((info.width, info.height))
        }),
        Kind::Jpeg => guarded(path, "JPEG", || {
            let mut d = JpegDecoder::new(ZCursor::new(bytes));
            d.decode_headers().map_err(|e| bad_jpeg(path, e))?;
            let info = d.info().ok_or_else(|| bad_jpeg(path, "no header"))?;
            Ok((info.width as u32, info.height as u32))
        }),
    }
}

/// Loads a PNG or JPEG file as 8-bit gray (see the module documentation).
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    let bytes = read_bytes(path)?;
    decode_gray(path, &bytes)
}

/// Decodes PNG or JPEG bytes as 8-bit gray; `path` is used in messages only.
pub fn decode_gray(path: &Path, bytes: &[u8]) -> Result<GrayImage> {
    match sniff(path, bytes)? {
        Kind::Jpeg => decode_jpeg_gray(path, bytes),
        Kind::Png => {
            let raw = decode_png(path, bytes, true)?;
            if raw.bits != 8 {
                return Err(Error::invalid(
                    path,
                    format!(
                        "expected an 8-bit gray or colour image, found {}",
                        png_format(raw.bits, raw.color)
                    ),
                ));
            }
            Ok(GrayImage {
                width: raw.width,
                height: raw.height,
                data: to_gray(&raw.data, raw.channels),
            })
        }
    }
}

/// Loads a 16-bit gray depth PNG and converts it to metres: `raw / factor`, with 0 and
/// `invalid` (if given) meaning no depth.
pub fn load_depth(path: &Path, factor: f64, invalid: Option<u16>) -> Result<DepthImage> {
    let bytes = read_bytes(path)?;
    decode_depth(path, &bytes, factor, invalid)
}

/// Decodes the bytes of a 16-bit depth PNG (see [`load_depth`]); `path` is used in messages.
pub fn decode_depth(
    path: &Path,
    bytes: &[u8],
    factor: f64,
    invalid: Option<u16>,
) -> Result<DepthImage> {
    if !(factor.is_finite() && factor > 0.0) {
        return Err(Error::data(format!(
            "depth factor must be positive, not {factor}"
        )));
    }
    if sniff(path, bytes)? != Kind::Png {
        return Err(Error::invalid(
            path,
            "expected a 16-bit gray PNG depth image, found a JPEG",
        ));
    }
    let raw = decode_png(path, bytes, false)?;
    if raw.bits != 16 || raw.color != png::ColorType::Grayscale {
        return Err(Error::invalid(
            path,
            format!(
                "expected a 16-bit gray PNG depth image, found {}",
                png_format(raw.bits, raw.color)
            ),
        ));
    }
    let data = raw
        .data
        .chunks_exact(2)
        .map(|b| {
            let v = u16::from_be_bytes([b[0], b[1]]);
            if v == 0 || Some(v) == invalid {
                0.0
            } else {
                (v as f64 / factor) as f32
            }
        })
        .collect();
    Ok(DepthImage {
        width: raw.width,
        height: raw.height,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(
        w: u32,
        h: u32,
        color: png::ColorType,
        depth: png::BitDepth,
        data: &[u8],
    ) -> Vec<u8> {
        let depth16 = depth == png::BitDepth::Sixteen;
        let (w, h) = (w as usize, h as usize);
        crate::image::encode_png(w, h, color, depth16, data, png::Compression::Fast).unwrap()
    }

    #[test]
    fn luma_matches_opencv_fixed_point() {
        assert_eq!(luma(255, 255, 255), 255);
        assert_eq!(luma(0, 0, 0), 0);
        assert_eq!(luma(255, 0, 0), 76);
        assert_eq!(luma(0, 255, 0), 150);
        assert_eq!(luma(0, 0, 255), 29);
        assert_eq!(
            luma(10, 200, 30),
            ((10u32 * 4899 + 200 * 9617 + 30 * 1868 + 8192) >> 14) as u8
        );
    }

    #[test]
    fn rgb_png_becomes_gray() {
        let bytes = png_bytes(
            2,
            1,
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            &[255, 0, 0, 0, 0, 255],
        );
        let g = decode_gray(Path::new("a.png"), &bytes).unwrap();
        assert_eq!(g.data, vec![76, 29]);
    }

    #[test]
    fn depth_png_in_metres_with_invalid_values() {
        let raw: Vec<u8> = [0u16, 5000, 65535, 1234]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let bytes = png_bytes(
            2,
            2,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &raw,
        );
        let d = decode_depth(Path::new("d.png"), &bytes, 5000.0, Some(65535)).unwrap();
        assert_eq!(d.data, vec![0.0, 1.0, 0.0, (1234.0f64 / 5000.0) as f32]);
        let d = decode_depth(Path::new("d.png"), &bytes, 1000.0, None).unwrap();
        assert_eq!(d.get(0, 1), Some(65.535));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let p = Path::new("x.png");
        let bytes = png_bytes(
            4,
            4,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[7; 16],
        );
        let e = decode_depth(p, &bytes, 5000.0, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected a 16-bit gray PNG"), "{e}");
        let e = decode_gray(p, &bytes[..bytes.len() / 2])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.png: bad PNG"), "{e}");
        assert!(decode_gray(p, b"hello").is_err());
        assert!(decode_gray(p, &[0xFF, 0xD8, 0xFF, 0x00]).is_err());
        assert!(decode_gray(p, &[]).is_err());
    }
}
