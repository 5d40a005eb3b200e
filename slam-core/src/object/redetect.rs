//! The library's own re-detector, with no learned model: a template of the object's
//! appearance, searched around its last position on a coarse pyramid level, then confirmed on
//! a finer one.
//!
//! When an object is started ([`Detector::learn`]) its box is sampled on a grid of
//! [`TEMPLATE_GRID`] x [`TEMPLATE_GRID`] pixels (nearest pixel) on two levels: the coarsest
//! level on which the box is at least [`TEMPLATE_GRID`] pixels a side, and the next finer one.
//! To re-detect, the coarse template is compared by zero-mean normalised cross-correlation
//! (ZNCC) with the same grid at every pixel offset within [`RedetectConfig::search_radius`]
//! box sides of the last box, at the scales of [`RedetectConfig::scales`]. Sums are integers;
//! one division and square root a candidate. The best candidate above
//! [`RedetectConfig::min_score`] is refined on the finer level (offsets within 2 pixels) and
//! accepted when its ZNCC there is at least [`RedetectConfig::confirm_score`].

use crate::image::pyramid::level_scale_q16;
use crate::image::{FrameAccess, ImageView, Pyramid};
use crate::object::detector::{Detector, ObjectBox};

/// Template grid side, samples.
pub const TEMPLATE_GRID: usize = 16;
/// Samples of a template.
const SAMPLES: usize = TEMPLATE_GRID * TEMPLATE_GRID;
/// Largest search offset, pixels of the coarse level, each way.
pub const MAX_SEARCH_OFFSET: i32 = 48;

/// Re-detector parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct RedetectConfig {
    /// Search offsets up to this many box sides (the larger side) from the last box, each
    /// way; at most [`MAX_SEARCH_OFFSET`] coarse pixels. Default 1.0.
    pub search_radius: f32,
    /// Smallest coarse ZNCC of a candidate, in `[-1, 1]`. Default 0.6.
    pub min_score: f32,
    /// Smallest fine ZNCC to accept it. Default 0.7.
    pub confirm_score: f32,
    /// Box scales tried, relative to the last box. Default 0.9, 1.0 and 1.1.
    pub scales: [f32; 3],
}

impl RedetectConfig {
    /// The defaults (see each field), as a constant so that a re-detector can be a `static`
    /// ([`TemplateRedetector::new`] is a `const fn`).
    pub const DEFAULT: Self = Self {
        search_radius: 1.0,
        min_score: 0.6,
        confirm_score: 0.7,
        scales: [0.9, 1.0, 1.1],
    };
}

impl Default for RedetectConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One object's templates.
#[derive(Debug, Clone, Copy)]
struct Template {
    coarse: [u8; SAMPLES],
    fine: [u8; SAMPLES],
    level: usize,
    valid: bool,
}

impl Template {
    const EMPTY: Template = Template {
        coarse: [0; SAMPLES],
        fine: [0; SAMPLES],
        level: 0,
        valid: false,
    };
}

/// The template re-detector of `M` objects (see the module documentation).
#[derive(Debug, Clone)]
pub struct TemplateRedetector<const M: usize> {
    templates: [Template; M],
    config: RedetectConfig,
}

impl<const M: usize> Default for TemplateRedetector<M> {
    fn default() -> Self {
        Self::new(RedetectConfig::default())
    }
}

/// The scale of level `l` as `f32`.
fn level_scale(scale: fixed::types::U16F16, l: usize) -> f32 {
    // A Q16 value below 2^17: exact in f32.
    level_scale_q16(scale, l) as f32 / 65536.0
}

/// The integer sample columns (or rows) of a box edge `lo` and side `len` in level-0 pixels on
/// a level of scale `s`: `floor((lo + 0.5) s + (i + 0.5) len s / G)`.
fn grid_coords(lo: f32, len: f32, s: f32) -> Option<[i32; TEMPLATE_GRID]> {
    let mut out = [0i32; TEMPLATE_GRID];
    let g = TEMPLATE_GRID as f32;
    for (i, o) in out.iter_mut().enumerate() {
        let u = (lo + 0.5) * s + (i as f32 + 0.5) * len * s / g;
        let f = nalgebra::ComplexField::floor(u);
        if !(f > -1.0e6 && f < 1.0e6) {
            return None;
        }
        // In range by the test above.
        *o = f as i32;
    }
    Some(out)
}

/// Samples the grid `xs x ys` shifted by `(dx, dy)`; `false` when a sample is outside.
fn sample(
    img: &ImageView<'_>,
    xs: &[i32; TEMPLATE_GRID],
    ys: &[i32; TEMPLATE_GRID],
    (dx, dy): (i32, i32),
    out: &mut [u8; SAMPLES],
) -> bool {
    for (row_out, &y) in out.chunks_exact_mut(TEMPLATE_GRID).zip(ys) {
        let Some(row) = usize::try_from(y.saturating_add(dy))
            .ok()
            .and_then(|y| img.row(y))
        else {
            return false;
        };
        for (o, &x) in row_out.iter_mut().zip(xs) {
            let Some(v) = usize::try_from(x.saturating_add(dx))
                .ok()
                .and_then(|x| row.get(x))
            else {
                return false;
            };
            *o = *v;
        }
    }
    true
}

/// ZNCC of two sample sets (0 when either is flat).
fn zncc(a: &[u8; SAMPLES], b: &[u8; SAMPLES]) -> f32 {
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0i64, 0i64, 0i64, 0i64, 0i64);
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (i64::from(x), i64::from(y));
        sa += x;
        sb += y;
        saa += x * x;
        sbb += y * y;
        sab += x * y;
    }
    let n = SAMPLES as i64;
    let cov = n * sab - sa * sb;
    let va = n * saa - sa * sa;
    let vb = n * sbb - sb * sb;
    if va <= 0 || vb <= 0 {
        return 0.0;
    }
    // Each term is below 2^34: exact enough in f64.
    let d = nalgebra::ComplexField::sqrt(va as f64 * vb as f64);
    (cov as f64 / d) as f32
}

impl<const M: usize> TemplateRedetector<M> {
    /// A re-detector with no templates yet.
    pub const fn new(config: RedetectConfig) -> Self {
        Self {
            templates: [Template::EMPTY; M],
            config,
        }
    }

    /// Whether object `object` has a template.
    pub fn has_template(&self, object: usize) -> bool {
        self.templates.get(object).is_some_and(|t| t.valid)
    }

    /// The coarsest level on which `bbox` is at least [`TEMPLATE_GRID`] pixels a side.
    fn coarse_level<F: FrameAccess>(pyr: &Pyramid<'_, F>, bbox: &ObjectBox) -> usize {
        let g = TEMPLATE_GRID as f32;
        let mut level = 0;
        for l in 1..pyr.levels() {
            let s = level_scale(pyr.scale(), l);
            if bbox.width * s >= g && bbox.height * s >= g {
                level = l;
            }
        }
        level
    }

    /// Best ZNCC of `template` over offsets `-r..=r` around the grid of `bbox` on level `l`.
    fn search<F: FrameAccess>(
        pyr: &Pyramid<'_, F>,
        l: usize,
        bbox: &ObjectBox,
        template: &[u8; SAMPLES],
        r: i32,
    ) -> Option<(f32, i32, i32)> {
        let img = pyr.level(l)?;
        let s = level_scale(pyr.scale(), l);
        let xs = grid_coords(bbox.x, bbox.width, s)?;
        let ys = grid_coords(bbox.y, bbox.height, s)?;
        let mut buf = [0u8; SAMPLES];
        let mut best: Option<(f32, i32, i32)> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                if !sample(&img, &xs, &ys, (dx, dy), &mut buf) {
                    continue;
                }
                let z = zncc(template, &buf);
                // Ties keep the smallest offset, scanned first from the centre outwards
                // would cost more; equal scores of different offsets are rare.
                if best.is_none_or(|(b, _, _)| z > b) {
                    best = Some((z, dx, dy));
                }
            }
        }
        best
    }
}

impl<const M: usize> Detector for TemplateRedetector<M> {
    fn learn<F: FrameAccess>(
        &mut self,
        _frame: u32,
        image: &Pyramid<'_, F>,
        object: usize,
        bbox: &ObjectBox,
    ) {
        let Some(t) = self.templates.get_mut(object) else {
            return;
        };
        t.valid = false;
        let coarse = Self::coarse_level(image, bbox);
        let fine = coarse.saturating_sub(1);
        let mut ok = true;
        for (l, out) in [(coarse, &mut t.coarse), (fine, &mut t.fine)] {
            let s = level_scale(image.scale(), l);
            let (Some(img), Some(xs), Some(ys)) = (
                image.level(l),
                grid_coords(bbox.x, bbox.width, s),
                grid_coords(bbox.y, bbox.height, s),
            ) else {
                ok = false;
                break;
            };
            ok &= sample(&img, &xs, &ys, (0, 0), out);
        }
        t.level = coarse;
        t.valid = ok;
    }

    fn detect<F: FrameAccess>(
        &mut self,
        _frame: u32,
        image: &Pyramid<'_, F>,
        object: usize,
        last: Option<&ObjectBox>,
    ) -> Option<ObjectBox> {
        let t = self.templates.get(object).filter(|t| t.valid)?;
        let last = last?;
        let cfg = &self.config;
        let l = t.level.min(image.levels().saturating_sub(1));
        let s = level_scale(image.scale(), l);
        let mut best: Option<(f32, ObjectBox)> = None;
        for &k in &cfg.scales {
            if !(k > 0.1 && k < 10.0) {
                continue;
            }
            let [cx, cy] = last.centre();
            let b = ObjectBox::from_centre(cx, cy, last.width * k, last.height * k);
            let side = b.width.max(b.height) * s * cfg.search_radius;
            let r = if side.is_finite() && side > 0.0 {
                (nalgebra::ComplexField::ceil(side) as i32).min(MAX_SEARCH_OFFSET)
            } else {
                0
            };
            let Some((z, dx, dy)) = Self::search(image, l, &b, &t.coarse, r) else {
                continue;
            };
            if z >= cfg.min_score && best.is_none_or(|(bz, _)| z > bz) {
                let moved =
                    ObjectBox::new(b.x + dx as f32 / s, b.y + dy as f32 / s, b.width, b.height);
                best = Some((z, moved));
            }
        }
        let (_, coarse_box) = best?;
        // Confirm on the finer level.
        let fl = l.saturating_sub(1);
        let fs = level_scale(image.scale(), fl);
        let (z, dx, dy) = Self::search(image, fl, &coarse_box, &t.fine, 2)?;
        (z >= cfg.confirm_score).then(|| {
            ObjectBox::new(
                coarse_box.x + dx as f32 / fs,
                coarse_box.y + dy as f32 / fs,
                coarse_box.width,
                coarse_box.height,
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PyramidConfig;
    use crate::Copied;

    /// A textured 48x40 patch (deterministic blocks) at `(ox, oy)` on a flat background.
    fn scene(w: usize, h: usize, ox: usize, oy: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x >= ox && y >= oy && x < ox + 48 && y < oy + 40 {
                    let (u, v) = ((x - ox) / 6, (y - oy) / 5);
                    (40 + ((u * 53 + v * 97 + u * v * 11) % 180)) as u8
                } else {
                    100
                }
            })
            .collect()
    }

    #[test]
    fn finds_the_object_where_it_moved() {
        let (w, h) = (200, 160);
        let cfg = PyramidConfig::default();
        let bytes = Pyramid::<Copied>::storage_bytes(w, h, &cfg);
        let mut s1 = vec![0u8; bytes];
        let img1 = scene(w, h, 60, 50);
        let v1 = ImageView::packed(&img1, w, h).unwrap();
        let p1 = Pyramid::build(&v1, &cfg, &mut s1).unwrap();
        let mut det = TemplateRedetector::<1>::default();
        let b = ObjectBox::new(60.0, 50.0, 48.0, 40.0);
        det.learn(0, &p1, 0, &b);
        assert!(det.has_template(0));
        // The object moved by (+23, -11).
        let img2 = scene(w, h, 83, 39);
        let v2 = ImageView::packed(&img2, w, h).unwrap();
        let mut s2 = vec![0u8; bytes];
        let p2 = Pyramid::build(&v2, &cfg, &mut s2).unwrap();
        let found = det.detect(5, &p2, 0, Some(&b)).expect("re-detected");
        assert!(
            (found.x - 83.0).abs() <= 2.0 && (found.y - 39.0).abs() <= 2.0,
            "{found:?}"
        );
        // Gone: a flat frame has no match.
        let flat = vec![100u8; w * h];
        let v3 = ImageView::packed(&flat, w, h).unwrap();
        let mut s3 = vec![0u8; bytes];
        let p3 = Pyramid::build(&v3, &cfg, &mut s3).unwrap();
        assert_eq!(det.detect(6, &p3, 0, Some(&b)), None);
        // No template for another object, and no last box: nothing.
        let mut other = TemplateRedetector::<2>::default();
        assert_eq!(other.detect(0, &p2, 1, Some(&b)), None);
        assert_eq!(det.detect(0, &p2, 0, None), None);
    }
}
