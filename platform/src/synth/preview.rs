//! The contact sheet of `slam synth --preview FILE.png`: a few frames, one per row, each shown
//! as colour, colour-mapped depth (near = blue, far = red, holes black) and, for scenes with
//! moving objects, the colour with the mask in red.

use std::path::Path;

use crate::error::Result;
use crate::image::write_png;
use crate::synth::scene::DepthSpec;
use crate::synth::synthesizer::FrameImages;

/// Width of a tile, pixels (frames are shrunk to it, never enlarged).
pub const TILE_WIDTH: usize = 320;

/// Frames shown on the sheet.
pub const SHEET_FRAMES: usize = 4;

/// The frame numbers shown for a sequence of `frames` frames: up to four, spread evenly.
pub fn preview_frames(frames: usize) -> Vec<usize> {
    let k = SHEET_FRAMES.min(frames);
    if k <= 1 {
        return vec![0];
    }
    (0..k).map(|j| j * (frames - 1) / (k - 1)).collect()
}

/// One frame, shrunk: colour, depth colour map and mask overlay, each `width x height` RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Colour.
    pub rgb: Vec<u8>,
    /// Depth, colour-mapped.
    pub depth: Vec<u8>,
    /// Colour with moving pixels tinted red.
    pub mask: Vec<u8>,
}

/// A blue-cyan-green-yellow-red ramp for `t` in 0..1.
fn ramp(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let stops: [[f32; 3]; 5] = [
        [48.0, 18.0, 160.0],
        [20.0, 160.0, 230.0],
        [60.0, 210.0, 90.0],
        [250.0, 220.0, 40.0],
        [220.0, 40.0, 30.0],
    ];
    let x = t * 4.0;
    let i = (x as usize).min(3);
    let f = x - i as f32;
    [0, 1, 2].map(|k| (stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f) as u8)
}

impl Tile {
    /// Shrinks a frame to a tile (box filter for colour, nearest sample for depth and mask).
    pub fn of(f: &FrameImages, spec: &DepthSpec) -> Self {
        let s = f.width.div_ceil(TILE_WIDTH).max(1);
        let (w, h) = ((f.width / s).max(1), (f.height / s).max(1));
        let mut rgb = vec![0u8; w * h * 3];
        let mut depth = vec![0u8; w * h * 3];
        let mut mask = vec![0u8; w * h * 3];
        let (lo, hi) = (spec.min_m as f64, spec.max_m as f64);
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0u32; 3];
                let mut n = 0;
                for dy in 0..s {
                    for dx in 0..s {
                        let (sx, sy) = (x * s + dx, y * s + dy);
                        if sx < f.width && sy < f.height {
                            let i = (sy * f.width + sx) * 3;
                            for (k, a) in acc.iter_mut().enumerate() {
                                *a += f.rgb[i + k] as u32;
                            }
                            n += 1;
                        }
                    }
                }
                let o = (y * w + x) * 3;
                let c = acc.map(|a| (a / n.max(1)) as u8);
                rgb[o..o + 3].copy_from_slice(&c);
                let centre =
                    (y * s + s / 2).min(f.height - 1) * f.width + (x * s + s / 2).min(f.width - 1);
                let d = f.depth[centre];
                let dc = if d == 0 {
                    [0, 0, 0]
                } else {
                    let m = d as f64 / spec.factor;
                    ramp(((m - lo) / (hi - lo)) as f32)
                };
                depth[o..o + 3].copy_from_slice(&dc);
                let mc = if f.mask[centre] > 0 {
                    [255, c[1] / 4, c[2] / 4]
                } else {
                    c.map(|v| v / 2)
                };
                mask[o..o + 3].copy_from_slice(&mc);
            }
        }
        Tile {
            width: w,
            height: h,
            rgb,
            depth,
            mask,
        }
    }
}

/// Writes the contact sheet of `tiles` (one row each) to `path` as PNG.
pub fn contact_sheet(tiles: &[Tile], with_mask: bool, path: &Path) -> Result<()> {
    let gap = 6;
    let cols = if with_mask { 3 } else { 2 };
    let (tw, th) = tiles.first().map(|t| (t.width, t.height)).unwrap_or((1, 1));
    let w = gap + cols * (tw + gap);
    let h = gap + tiles.len().max(1) * (th + gap);
    let mut sheet = vec![32u8; w * h * 3];
    for (r, t) in tiles.iter().enumerate() {
        let panels: Vec<&Vec<u8>> = if with_mask {
            vec![&t.rgb, &t.depth, &t.mask]
        } else {
            vec![&t.rgb, &t.depth]
        };
        for (c, p) in panels.into_iter().enumerate() {
            let (x0, y0) = (gap + c * (tw + gap), gap + r * (th + gap));
            for y in 0..t.height.min(th) {
                let src = &p[y * t.width * 3..(y * t.width + t.width.min(tw)) * 3];
                let o = ((y0 + y) * w + x0) * 3;
                sheet[o..o + src.len()].copy_from_slice(src);
            }
        }
    }
    write_png(path, w, h, png::ColorType::Rgb, false, &sheet)
}
