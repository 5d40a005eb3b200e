//! Encoding: 8- or 16-bit gray and RGB images to PNG bytes or files.

use std::path::Path;

use crate::error::{Error, Result};

/// Encodes an image as PNG with fast compression into `path`, written whole or not at all
/// ([`crate::output::write_file`]).
pub fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    color: png::ColorType,
    depth16: bool,
    data: &[u8],
) -> Result<()> {
    let bytes = encode_png(width, height, color, depth16, data, png::Compression::Fast)
        .map_err(|e| Error::invalid(path, format!("PNG encoding failed: {e}")))?;
    crate::output::write_file(path, &bytes)
}

/// Encodes an image as PNG bytes (`data` holds 16-bit samples big-endian when `depth16`).
pub fn encode_png(
    width: usize,
    height: usize,
    color: png::ColorType,
    depth16: bool,
    data: &[u8],
    compression: png::Compression,
) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::with_capacity(data.len() / 2 + 1024);
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(color);
        enc.set_depth(if depth16 {
            png::BitDepth::Sixteen
        } else {
            png::BitDepth::Eight
        });
        enc.set_compression(compression);
        let mut w = enc.write_header()?;
        w.write_image_data(data)?;
        w.finish()?;
    }
    Ok(out)
}
