//! FAST-9 against an independent brute-force implementation: on hundreds of random and
//! structured images, at several thresholds and borders, with and without non-maximum
//! suppression, the detector must return exactly the same corners with the same scores.
//!
//! The reference tests the segment criterion literally (every start of every arc of 9, both
//! signs) and finds the score by searching the largest threshold at which the pixel is still
//! a corner, which is how OpenCV defines it; it shares no code with the detector.

use slam_core::config::FastConfig;
use slam_core::conformance::test_pattern;
use slam_core::features::fast::{self, fast_scratch_bytes, FastCorner, FastKernel};
use slam_core::geometry::random::XorShift32;
use slam_core::image::{ImageView, ImageViewMut};

const RING: [(i32, i32); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];

fn px(img: &ImageView, x: i32, y: i32) -> i32 {
    img.get(x as usize, y as usize).unwrap() as i32
}

fn is_corner(img: &ImageView, x: i32, y: i32, t: i32) -> bool {
    let c = px(img, x, y);
    for start in 0..16 {
        let mut bright = true;
        let mut dark = true;
        for k in 0..9 {
            let (dx, dy) = RING[(start + k) % 16];
            let p = px(img, x + dx, y + dy);
            bright &= p > c + t;
            dark &= p < c - t;
        }
        if bright || dark {
            return true;
        }
    }
    false
}

/// Largest threshold in 0..=255 at which (x, y) is a corner (it is one at `t`).
fn score(img: &ImageView, x: i32, y: i32, t: i32) -> i32 {
    let (mut lo, mut hi) = (t, 255); // corner at lo; find the last true
    while lo < hi {
        let mid = (lo + hi + 1) / 2;
        if is_corner(img, x, y, mid) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    lo
}

fn reference(img: &ImageView, cfg: &FastConfig) -> Vec<FastCorner> {
    let (w, h) = (img.width() as i32, img.height() as i32);
    let b = cfg.border_px as i32;
    let t = cfg.threshold as i32;
    let mut scores = vec![0i32; (w * h) as usize];
    let mut corner = vec![false; (w * h) as usize];
    for y in b..h - b {
        for x in b..w - b {
            if is_corner(img, x, y, t) {
                corner[(y * w + x) as usize] = true;
                scores[(y * w + x) as usize] = score(img, x, y, t);
            }
        }
    }
    let mut out = Vec::new();
    for y in b..h - b {
        for x in b..w - b {
            let i = (y * w + x) as usize;
            if !corner[i] {
                continue;
            }
            let s = scores[i];
            let keep = !cfg.nonmax_suppression
                || (-1..=1).all(|dy| {
                    (-1..=1).all(|dx| {
                        (dx == 0 && dy == 0) || s > scores[((y + dy) * w + x + dx) as usize]
                    })
                });
            if keep {
                out.push(FastCorner {
                    x: x as u16,
                    y: y as u16,
                    score: s as u8,
                });
            }
        }
    }
    out
}

/// Runs both segment-test kernels, checks they agree, and returns the corners.
fn detect(img: &ImageView, cfg: &FastConfig) -> Vec<FastCorner> {
    let mut scratch = vec![0u8; fast_scratch_bytes(img.width())];
    let mut results = Vec::new();
    for kernel in [FastKernel::Blocks, FastKernel::Pixels] {
        let mut out = Vec::new();
        let n = fast::detect_with(img, cfg, kernel, &mut scratch, |c| out.push(c)).unwrap();
        assert_eq!(n, out.len());
        results.push(out);
    }
    assert_eq!(results[0], results[1], "the two kernels disagree");
    results.pop().unwrap()
}

/// Random images of several kinds: uniform noise, blocky noise, test patterns, checkerboards
/// and smooth images with a few sharp features.
fn image(kind: u32, seed: u32, w: usize, h: usize) -> Vec<u8> {
    let mut rng = XorShift32::new(seed.wrapping_mul(2654435761).wrapping_add(kind));
    let mut img = vec![0u8; w * h];
    match kind % 5 {
        0 => img.iter_mut().for_each(|p| *p = rng.next_u32() as u8),
        1 => {
            let block = 1 + rng.below(4) as usize;
            let cols = w.div_ceil(block);
            let vals: Vec<u8> = (0..cols * h.div_ceil(block))
                .map(|_| rng.next_u32() as u8)
                .collect();
            for y in 0..h {
                for x in 0..w {
                    img[y * w + x] = vals[(y / block) * cols + x / block];
                }
            }
        }
        2 => test_pattern::render(&mut ImageViewMut::packed(&mut img, w, h).unwrap(), seed),
        3 => {
            let sq = 2 + rng.below(6) as usize;
            let (a, b) = (rng.next_u32() as u8, rng.next_u32() as u8);
            for y in 0..h {
                for x in 0..w {
                    img[y * w + x] = if (x / sq + y / sq).is_multiple_of(2) {
                        a
                    } else {
                        b
                    };
                }
            }
        }
        _ => {
            // Saturated extremes: exercises the clamping of p + t and p - t.
            img.iter_mut().for_each(|p| {
                *p = match rng.below(4) {
                    0 => 0,
                    1 => 255,
                    2 => 250 + rng.below(6) as u8,
                    _ => rng.below(6) as u8,
                }
            });
        }
    }
    img
}

#[test]
fn fast_matches_brute_force_on_hundreds_of_images() {
    let thresholds = [0u8, 1, 7, 20, 45, 90, 200];
    let mut images = 0;
    let mut corners = 0;
    for seed in 0..60u32 {
        for kind in 0..5u32 {
            let (w, h) = (24 + (seed as usize * 7) % 41, 20 + (seed as usize * 5) % 29);
            let img = image(kind, seed, w, h);
            let view = ImageView::packed(&img, w, h).unwrap();
            let t = thresholds[(seed + kind) as usize % thresholds.len()];
            for nonmax in [true, false] {
                let border = if seed.is_multiple_of(4) { 5 } else { 3 };
                let cfg = FastConfig {
                    threshold: t,
                    border_px: border,
                    nonmax_suppression: nonmax,
                };
                let got = detect(&view, &cfg);
                let want = reference(&view, &cfg);
                assert_eq!(
                    got, want,
                    "kind {kind} seed {seed} {w}x{h} t {t} nms {nonmax}"
                );
                corners += want.len();
            }
            images += 1;
        }
    }
    assert!(images >= 300);
    assert!(
        corners > 10_000,
        "the images must contain many corners ({corners})"
    );
}

#[test]
fn fast_respects_the_stride() {
    let (w, h, stride) = (50, 40, 64);
    let packed = image(2, 99, w, h);
    let mut strided = vec![0xAAu8; stride * h];
    for y in 0..h {
        strided[y * stride..y * stride + w].copy_from_slice(&packed[y * w..(y + 1) * w]);
    }
    let cfg = FastConfig::default();
    let a = detect(&ImageView::packed(&packed, w, h).unwrap(), &cfg);
    let b = detect(&ImageView::new(&strided, w, h, stride).unwrap(), &cfg);
    assert_eq!(a, b);
    assert!(!a.is_empty());
}

#[test]
fn fast_rejects_bad_parameters() {
    let img = vec![0u8; 100];
    let view = ImageView::packed(&img, 10, 10).unwrap();
    let mut small = vec![0u8; 3];
    assert!(fast::detect(&view, &FastConfig::default(), &mut small, |_| {}).is_err());
    let mut scratch = vec![0u8; fast_scratch_bytes(10)];
    let bad = FastConfig {
        border_px: 2,
        ..FastConfig::default()
    };
    assert!(fast::detect(&view, &bad, &mut scratch, |_| {}).is_err());
    // An image smaller than the border gives no corners, not an error.
    let tiny = ImageView::packed(&img, 6, 6).unwrap();
    assert_eq!(
        fast::detect(&tiny, &FastConfig::default(), &mut scratch, |_| {}),
        Ok(0)
    );
}
