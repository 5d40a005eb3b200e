//! PLY point clouds: binary little-endian, `x y z` as `float` and `red green blue` as
//! `uchar`, 15 bytes a point after a short text header (what MeshLab, CloudCompare and PCL
//! read).

use std::path::Path;

use crate::error::{Error, Result};

/// A coloured point, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudPoint {
    /// Position, metres.
    pub xyz: [f32; 3],
    /// Colour.
    pub rgb: [u8; 3],
}

/// The PLY header for `n` points.
fn header(n: usize) -> String {
    format!(
        "ply\nformat binary_little_endian 1.0\ncomment slam map dense cloud\nelement vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
}

/// The bytes of a PLY file of `points`.
pub fn ply_bytes(points: &[CloudPoint]) -> Vec<u8> {
    let h = header(points.len());
    let mut out = Vec::with_capacity(h.len() + 15 * points.len());
    out.extend_from_slice(h.as_bytes());
    for p in points {
        for c in p.xyz {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&p.rgb);
    }
    out
}

/// Writes `points` to `path`, whole or not at all ([`crate::output::write_file`]); returns the
/// bytes written.
pub fn write_ply(path: &Path, points: &[CloudPoint]) -> Result<usize> {
    let bytes = ply_bytes(points);
    crate::output::write_file(path, &bytes)?;
    Ok(bytes.len())
}

/// Reads a file written by [`write_ply`] (binary little-endian, the same properties).
pub fn read_ply(path: &Path) -> Result<Vec<CloudPoint>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_ply(path, &bytes)
}

/// Parses the bytes of a PLY file of [`write_ply`]'s layout; `path` is used in messages only.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<Vec<CloudPoint>> {
    let end = b"end_header\n";
    let at = bytes
        .windows(end.len())
        .position(|w| w == end)
        .ok_or_else(|| Error::invalid(path, "no end_header line"))?;
    let text = String::from_utf8_lossy(&bytes[..at]);
    let n: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| Error::invalid(path, "no `element vertex N` line"))?;
    if header(n).as_bytes() != &bytes[..at + end.len()] {
        return Err(Error::invalid(
            path,
            "not a PLY file of this writer's layout (binary x y z float, rgb uchar)",
        ));
    }
    let body = &bytes[at + end.len()..];
    // `n` comes from the file: 15 * n may not fit a usize.
    let needed = n.checked_mul(15);
    if needed != Some(body.len()) {
        let needed = needed.map_or_else(|| format!("15 x {n}"), |b| b.to_string());
        return Err(Error::invalid(
            path,
            format!("{n} points need {needed} bytes, found {}", body.len()),
        ));
    }
    Ok(body
        .chunks_exact(15)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
            CloudPoint {
                xyz: [f(0), f(4), f(8)],
                rgb: [c[12], c[13], c[14]],
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_wrong_lengths() {
        let p = Path::new("c.ply");
        let points = [CloudPoint {
            xyz: [1.0, -2.0, 0.5],
            rgb: [1, 2, 3],
        }];
        let bytes = ply_bytes(&points);
        assert_eq!(parse_ply(p, &bytes).unwrap(), points);
        let e = parse_ply(p, &bytes[..bytes.len() - 1])
            .unwrap_err()
            .to_string();
        assert_eq!(e, "c.ply: 1 points need 15 bytes, found 14");
    }

    /// A header whose vertex count times 15 bytes does not fit a usize is an error (it
    /// overflowed: a panic with overflow checks, a wrong size without).
    #[test]
    fn vertex_count_too_large_for_its_byte_size() {
        let n = usize::MAX / 15 + 1;
        let e = parse_ply(Path::new("c.ply"), header(n).as_bytes())
            .unwrap_err()
            .to_string();
        assert_eq!(e, format!("c.ply: {n} points need 15 x {n} bytes, found 0"));
    }
}
