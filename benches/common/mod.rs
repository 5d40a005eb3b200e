//! Images shared by the benchmarks: the real frames of `../shared/data` when present (TUM fr3
//! and KITTI 07), and the deterministic built-in test pattern always.
//!
//! Every image is also written as a binary PGM to `target/bench-images/NAME.pgm`, so that the
//! peer scripts under `benches/peers/` time OpenCV on exactly the same pixels.

use std::path::{Path, PathBuf};

use slam::slam_core::conformance::test_pattern;
use slam::slam_core::image::ImageViewMut;

/// A named 8-bit grayscale image.
pub struct BenchImage {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
}

/// Output folder for PGM copies and corner lists.
pub fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-images");
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// Decodes an 8-bit PNG (gray, gray+alpha, RGB or RGBA) to gray with OpenCV's integer BT.601.
fn load_png_gray(path: &Path) -> Option<(usize, usize, Vec<u8>)> {
    let file = std::fs::File::open(path).ok()?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0u8; reader.output_buffer_size()?];
    let info = reader.next_frame(&mut buf).ok()?;
    let (w, h) = (info.width as usize, info.height as usize);
    let ch = info.color_type.samples();
    let luma = |r: u8, g: u8, b: u8| -> u8 {
        ((u32::from(r) * 4899 + u32::from(g) * 9617 + u32::from(b) * 1868 + 8192) >> 14) as u8
    };
    let gray = buf[..w * h * ch]
        .chunks_exact(ch)
        .map(|p| match ch {
            1 | 2 => p[0],
            _ => luma(p[0], p[1], p[2]),
        })
        .collect();
    Some((w, h, gray))
}

fn half(w: usize, h: usize, src: &[u8]) -> (usize, usize, Vec<u8>) {
    let (hw, hh) = (w / 2, h / 2);
    let mut out = vec![0u8; hw * hh];
    for y in 0..hh {
        for x in 0..hw {
            let s = |dx: usize, dy: usize| u32::from(src[(2 * y + dy) * w + 2 * x + dx]);
            out[y * hw + x] = ((s(0, 0) + s(1, 0) + s(0, 1) + s(1, 1) + 2) / 4) as u8;
        }
    }
    (hw, hh, out)
}

fn crop(w: usize, src: &[u8], x0: usize, y0: usize, cw: usize, ch: usize) -> Vec<u8> {
    (0..ch)
        .flat_map(|y| {
            src[(y0 + y) * w + x0..(y0 + y) * w + x0 + cw]
                .iter()
                .copied()
        })
        .collect()
}

fn write_pgm(img: &BenchImage) {
    let mut data = format!("P5\n{} {}\n255\n", img.width, img.height).into_bytes();
    data.extend_from_slice(&img.pixels);
    let _ = std::fs::write(out_dir().join(format!("{}.pgm", img.name)), data);
}

/// The benchmark images: synthetic at 640x480 and 320x240, TUM fr3 at 640x480 and 2x2-binned
/// to 320x240, KITTI 07 cropped to 640x370 and 320x240 (when `../shared/data` is present).
pub fn images() -> Vec<BenchImage> {
    let mut out = Vec::new();
    for (w, h) in [(640usize, 480usize), (320, 240)] {
        let mut px = vec![0u8; w * h];
        if let Ok(mut v) = ImageViewMut::packed(&mut px, w, h) {
            test_pattern::render(&mut v, 1);
        }
        out.push(BenchImage {
            name: format!("synthetic_{w}x{h}"),
            width: w,
            height: h,
            pixels: px,
        });
    }
    let data = shared_data();
    let tum = data.join("tum_fr3_walking_xyz_frames");
    let tum_png = std::fs::read_dir(&tum).ok().and_then(|rd| {
        let mut v: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.to_string_lossy().contains("rgb") && p.extension().is_some_and(|e| e == "png")
            })
            .collect();
        v.sort();
        v.into_iter().next()
    });
    let tum_png = tum_png.or_else(|| find_png(&tum.join("rgb")));
    match tum_png.as_deref().and_then(load_png_gray) {
        Some((w, h, px)) => {
            let (hw, hh, hpx) = half(w, h, &px);
            out.push(BenchImage {
                name: format!("tum_fr3_{w}x{h}"),
                width: w,
                height: h,
                pixels: px,
            });
            out.push(BenchImage {
                name: format!("tum_fr3_{hw}x{hh}"),
                width: hw,
                height: hh,
                pixels: hpx,
            });
        }
        None => eprintln!(
            "note: no TUM fr3 frame under {}; synthetic images only",
            tum.display()
        ),
    }
    match find_png(&data.join("kitti07/image_0"))
        .as_deref()
        .and_then(load_png_gray)
    {
        Some((w, h, px)) if w >= 640 && h >= 240 => {
            let ch = h.min(480);
            let x0 = (w - 640) / 2;
            out.push(BenchImage {
                name: format!("kitti07_640x{ch}"),
                width: 640,
                height: ch,
                pixels: crop(w, &px, x0, (h - ch) / 2, 640, ch),
            });
            out.push(BenchImage {
                name: "kitti07_320x240".into(),
                width: 320,
                height: 240,
                pixels: crop(w, &px, (w - 320) / 2, (h - 240) / 2, 320, 240),
            });
        }
        _ => eprintln!("note: no KITTI 07 frame under {}; skipped", data.display()),
    }
    for img in &out {
        write_pgm(img);
    }
    out
}

fn find_png(dir: &Path) -> Option<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    v.sort();
    v.into_iter().next()
}
