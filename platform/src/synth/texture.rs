//! Textures: procedural patterns rich in corners (checkers, mosaics, posters of random
//! rectangles, planks, bricks), faint weakly textured plaster, and image files (PNG or JPEG)
//! pasted onto surfaces.

use std::path::Path;

use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

use crate::error::{Error, Result};
use crate::synth::noise::Rng;
use crate::synth::scene::{MaterialKind, MaterialSpec};

/// Side of the procedural textures, pixels.
pub const PROCEDURAL_SIZE: usize = 256;

/// Largest image texture side accepted, pixels.
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// An RGB texture and how it is laid onto a surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` RGB triples, row-major, first row at the top.
    pub texels: Vec<[u8; 3]>,
    /// Side of one tile on the surface, metres (ignored when `fit`).
    pub tile_m: f32,
    /// Stretched once over each face rather than tiled.
    pub fit: bool,
}

impl Texture {
    /// The texel at surface coordinates `(u, v)` (metres from the face's top-left corner) on a
    /// face of size `w x h` metres; nearest texel.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, w: f32, h: f32) -> [u8; 3] {
        let (tw, th) = (self.width as i32, self.height as i32);
        let (x, y) = if self.fit {
            // `as` saturates (and maps NaN to 0), so the clamp keeps every index inside.
            let x = (u / w * tw as f32) as i32;
            let y = (v / h * th as f32) as i32;
            (x.clamp(0, tw - 1), y.clamp(0, th - 1))
        } else {
            let s = 1.0 / self.tile_m;
            (wrap(u * s * tw as f32, tw), wrap(v * s * th as f32, th))
        };
        self.texels[y as usize * self.width + x as usize]
    }

    /// Builds the texture of a material; `seed` and `name` fix its random layout, `image_dirs`
    /// are searched in order for the file of an `image` material.
    pub fn build(spec: &MaterialSpec, name: &str, seed: u64, image_dirs: &[&Path]) -> Result<Self> {
        let mut rng = Rng::new(seed, &format!("material {name}"));
        let n = PROCEDURAL_SIZE;
        let texels = match spec.kind {
            MaterialKind::Plain => plain(spec, &mut rng),
            MaterialKind::Checker => checker(spec),
            MaterialKind::Mosaic => mosaic(spec, &mut rng),
            MaterialKind::Rects => rects(spec, &mut rng),
            MaterialKind::Wood => wood(spec, &mut rng),
            MaterialKind::Bricks => bricks(spec, &mut rng),
            MaterialKind::Image => {
                let file = spec.file.as_deref().unwrap_or_default();
                let path = image_dirs
                    .iter()
                    .map(|d| d.join(file))
                    .find(|p| p.is_file())
                    .unwrap_or_else(|| Path::new(file).to_path_buf());
                let mut t = load_image(&path)?;
                t.tile_m = spec.tile_m;
                t.fit = spec.fit;
                return Ok(t);
            }
        };
        Ok(Texture {
            width: n,
            height: n,
            texels,
            tile_m: spec.tile_m,
            fit: spec.fit,
        })
    }
}

/// `floor(x)` wrapped into `0..n`, without a call to `floorf` (a power-of-two `n` takes a mask).
#[inline]
fn wrap(x: f32, n: i32) -> i32 {
    let i = x as i32;
    let i = i - i32::from(x < i as f32);
    if n & (n - 1) == 0 {
        i & (n - 1)
    } else {
        i.rem_euclid(n)
    }
}

fn scale(c: [u8; 3], f: f32) -> [u8; 3] {
    c.map(|v| (v as f32 * f).round().clamp(0.0, 255.0) as u8)
}

fn lerp(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    [0, 1, 2].map(|k| {
        (a[k] as f32 + (b[k] as f32 - a[k] as f32) * t)
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// Smooth value noise in `[0, 1]`: random values on a `cells x cells` grid, bilinearly
/// interpolated with a smoothstep, wrapping at the edges.
fn value_noise(rng: &mut Rng, cells: usize) -> Vec<f32> {
    let n = PROCEDURAL_SIZE;
    let grid: Vec<f32> = (0..cells * cells).map(|_| rng.unit()).collect();
    let mut out = vec![0.0; n * n];
    for y in 0..n {
        let gy = y as f32 * cells as f32 / n as f32;
        let (y0, fy) = (gy as usize % cells, gy.fract());
        let y1 = (y0 + 1) % cells;
        let sy = fy * fy * (3.0 - 2.0 * fy);
        for x in 0..n {
            let gx = x as f32 * cells as f32 / n as f32;
            let (x0, fx) = (gx as usize % cells, gx.fract());
            let x1 = (x0 + 1) % cells;
            let sx = fx * fx * (3.0 - 2.0 * fx);
            let a = grid[y0 * cells + x0] + (grid[y0 * cells + x1] - grid[y0 * cells + x0]) * sx;
            let b = grid[y1 * cells + x0] + (grid[y1 * cells + x1] - grid[y1 * cells + x0]) * sx;
            out[y * n + x] = a + (b - a) * sy;
        }
    }
    out
}

fn plain(spec: &MaterialSpec, rng: &mut Rng) -> Vec<[u8; 3]> {
    let coarse = value_noise(rng, 4);
    let fine = value_noise(rng, 32);
    coarse
        .iter()
        .zip(&fine)
        .map(|(&c, &f)| {
            scale(
                spec.color,
                1.0 + spec.contrast * (0.7 * c + 0.3 * f - 0.5) * 2.0,
            )
        })
        .collect()
}

fn checker(spec: &MaterialSpec) -> Vec<[u8; 3]> {
    let n = PROCEDURAL_SIZE;
    let cell = (n / spec.cells.max(1) as usize).max(1);
    (0..n * n)
        .map(|i| {
            let (x, y) = (i % n / cell, i / n / cell);
            if (x + y).is_multiple_of(2) {
                spec.color
            } else {
                spec.color2
            }
        })
        .collect()
}

fn mosaic(spec: &MaterialSpec, rng: &mut Rng) -> Vec<[u8; 3]> {
    let n = PROCEDURAL_SIZE;
    let cells = spec.cells.max(1) as usize;
    let cell = (n / cells).max(1);
    let colors: Vec<[u8; 3]> = (0..cells * cells)
        .map(|_| {
            let c = lerp(spec.color, spec.color2, rng.unit());
            scale(c, rng.range(0.55, 1.25))
        })
        .collect();
    let grout = (cell / 10).max(1);
    (0..n * n)
        .map(|i| {
            let (x, y) = (i % n, i / n);
            if x % cell < grout || y % cell < grout {
                [40, 40, 40]
            } else {
                colors[((y / cell) % cells) * cells + (x / cell) % cells]
            }
        })
        .collect()
}

fn rects(spec: &MaterialSpec, rng: &mut Rng) -> Vec<[u8; 3]> {
    let n = PROCEDURAL_SIZE;
    let mut t = vec![spec.color; n * n];
    const PALETTE: [[u8; 3]; 8] = [
        [220, 40, 40],
        [30, 110, 200],
        [250, 200, 30],
        [20, 20, 20],
        [40, 160, 70],
        [240, 120, 20],
        [120, 50, 160],
        [250, 250, 250],
    ];
    for _ in 0..spec.count {
        let w = rng.range(0.05, 0.4) * n as f32;
        let h = rng.range(0.05, 0.4) * n as f32;
        let x0 = rng.range(0.0, n as f32 - w) as usize;
        let y0 = rng.range(0.0, n as f32 - h) as usize;
        let c = PALETTE[rng.below(PALETTE.len())];
        for y in y0..(y0 + h as usize).min(n) {
            for x in x0..(x0 + w as usize).min(n) {
                t[y * n + x] = c;
            }
        }
    }
    // A frame around the poster.
    let b = n / 32;
    for y in 0..n {
        for x in 0..n {
            if x < b || y < b || x >= n - b || y >= n - b {
                t[y * n + x] = [25, 25, 25];
            }
        }
    }
    t
}

fn wood(spec: &MaterialSpec, rng: &mut Rng) -> Vec<[u8; 3]> {
    let n = PROCEDURAL_SIZE;
    let planks = spec.cells.max(1) as usize;
    let ph = (n / planks).max(1);
    let grain = value_noise(rng, 16);
    let rows: Vec<(usize, f32, f32)> = (0..planks)
        .map(|_| {
            (
                rng.below(n),
                rng.range(0.85, 1.15),
                rng.range(0.0, std::f32::consts::TAU),
            )
        })
        .collect();
    (0..n * n)
        .map(|i| {
            let (x, y) = (i % n, i / n);
            let (offset, shade, phase) = rows[(y / ph) % planks];
            let xs = (x + offset) % n;
            if y.is_multiple_of(ph) || xs.is_multiple_of(n / 2) {
                return scale(spec.color2, 0.6);
            }
            let g = grain[(y % n) * n + xs];
            let stripes = ((y % ph) as f32 * 0.9 + g * 14.0 + phase).sin();
            let t = (0.5 + 0.5 * stripes) * spec.contrast * 2.0;
            scale(lerp(spec.color, spec.color2, t.clamp(0.0, 1.0)), shade)
        })
        .collect()
}

fn bricks(spec: &MaterialSpec, rng: &mut Rng) -> Vec<[u8; 3]> {
    let n = PROCEDURAL_SIZE;
    let rows = spec.cells.max(1) as usize;
    let bh = (n / rows).max(2);
    let bw = (2 * bh).min(n);
    let per_row = n.div_ceil(bw) + 1;
    let jitter: Vec<f32> = (0..rows * per_row)
        .map(|_| 1.0 + spec.contrast * rng.range(-1.0, 1.0))
        .collect();
    let mortar = (bh / 6).max(1);
    (0..n * n)
        .map(|i| {
            let (x, y) = (i % n, i / n);
            let row = y / bh;
            let xs = x + if row % 2 == 1 { bw / 2 } else { 0 };
            if y % bh < mortar || xs % bw < mortar {
                spec.color2
            } else {
                scale(
                    spec.color,
                    jitter[(row % rows) * per_row + (xs / bw) % per_row],
                )
            }
        })
        .collect()
}

/// Loads a PNG (8 or 16-bit gray, gray-alpha, RGB or RGBA, palette) or JPEG file as an RGB
/// texture (tiled 1 m; the caller sets the layout).
pub fn load_image(path: &Path) -> Result<Texture> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            decode_png_rgb(path, &bytes)
        } else if bytes.starts_with(&[0xFF, 0xD8]) {
            decode_jpeg_rgb(path, &bytes)
        } else {
            Err(Error::invalid(
                path,
                "not a PNG or JPEG image (unknown signature)",
            ))
        }
    }));
    let (width, height, texels) = caught.unwrap_or_else(|_| {
        Err(Error::invalid(
            path,
            "the image decoder failed on this file",
        ))
    })?;
    Ok(Texture {
        width,
        height,
        texels,
        tile_m: 1.0,
        fit: false,
    })
}

type Decoded = (usize, usize, Vec<[u8; 3]>);

fn check_size(path: &Path, w: u32, h: u32) -> Result<()> {
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(Error::invalid(
            path,
            format!("texture is {w}x{h}, expected 1..{MAX_IMAGE_SIDE} pixels a side"),
        ));
    }
    Ok(())
}

fn decode_png_rgb(path: &Path, bytes: &[u8]) -> Result<Decoded> {
    let bad = |e: png::DecodingError| Error::invalid(path, format!("bad PNG: {e}"));
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(bad)?;
    {
        let info = reader.info();
        check_size(path, info.width, info.height)?;
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| Error::invalid(path, "PNG too large"))?;
    let mut data = vec![0u8; size];
    let info = reader.next_frame(&mut data).map_err(bad)?;
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    if data.len() < w * h * channels {
        return Err(Error::invalid(path, "bad PNG: truncated pixel data"));
    }
    let texels = (0..w * h)
        .map(|i| {
            let p = &data[i * channels..];
            match channels {
                1 | 2 => [p[0]; 3],
                _ => [p[0], p[1], p[2]],
            }
        })
        .collect();
    Ok((w, h, texels))
}

fn decode_jpeg_rgb(path: &Path, bytes: &[u8]) -> Result<Decoded> {
    let bad = |e: zune_jpeg::errors::DecodeErrors| Error::invalid(path, format!("bad JPEG: {e}"));
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    decoder.decode_headers().map_err(bad)?;
    if let Some(info) = decoder.info() {
        check_size(path, info.width as u32, info.height as u32)?;
    }
    let pixels = decoder.decode().map_err(bad)?;
    let info = decoder
        .info()
        .ok_or_else(|| Error::invalid(path, "bad JPEG: no header"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    if pixels.len() != w * h * 3 {
        return Err(Error::invalid(path, "bad JPEG: truncated pixel data"));
    }
    Ok((
        w,
        h,
        pixels.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    ))
}

/// The image files (`.png`, `.jpg`, `.jpeg`) of a folder, sorted by name.
pub fn image_files(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut files: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|x| {
                    let x = x.to_string_lossy().to_ascii_lowercase();
                    x == "png" || x == "jpg" || x == "jpeg"
                })
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::invalid(
            dir,
            "no image files (.png, .jpg, .jpeg) in the --textures folder",
        ));
    }
    Ok(files)
}
