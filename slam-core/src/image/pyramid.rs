//! The image pyramid, built in fixed point into storage the caller owns.
//!
//! ## Level sizes
//!
//! The scale of level `l` is `s_l = s^l`, computed in Q16 by repeated multiplication with
//! rounding half up at every step (`s_l = (s_{l-1} * s + 2^15) >> 16`). Level `l` is
//! `round(W * s_l) x round(H * s_l)` pixels (half up, at least 1), with `W x H` the size of
//! level 0. [`level_size`] gives the same numbers as a `const fn`.
//!
//! ## Resampling
//!
//! Level `l` is made from level `l - 1`. Pixel centres are aligned: destination pixel `x` samples
//! the source at `(x + 0.5) / s - 0.5`. Before sampling, the source is smoothed with a separable
//! binomial kernel whose standard deviation `sqrt(n) / 2` is the smallest of
//! `n = 2, 4, 6, 8` that reaches `0.5 * sqrt(1 / s^2 - 1)`, the blur that removes what the
//! coarser grid cannot represent (`[1 2 1] / 4` at the default scale 0.6, OpenCV's
//! `pyrDown` kernel `[1 4 6 4 1] / 16` at 0.5). Blur and bilinear sampling are folded into one
//! separable filter of `n + 2` taps with integer weights (Q8 sample fraction times the kernel
//! integers); borders replicate the edge pixel. For each output row the vertical pass combines
//! `n + 2` source rows into one row of 16-bit values with 8 fractional bits (the only
//! scratch), contiguous and vectorised; the horizontal pass samples that row and rounds once
//! at the end. The whole computation is exact integer arithmetic, bit-identical on every
//! target.
//!
//! ## Storage
//!
//! [`pyramid_storage_bytes`] gives the bytes a configuration needs: every level packed
//! (`stride == width`), level after level, followed by one row of `width_0` 16-bit values
//! (`2 * width_0` bytes) when there is more than one level. Level 0 is copied in, so the
//! pyramid does not borrow the frame.
//!
//! A `Pyramid<'s, InPlace>` instead borrows level 0: it is the frame itself (for example a
//! camera's DMA buffer or a recording in flash), which must then live as long as the
//! pyramid's storage; the storage holds levels 1 and up ([`pyramid_storage_bytes_in_place`], a
//! frame's bytes fewer). Which of the two a pyramid is, is its type ([`FrameAccess`]): each
//! kind's `rebuild` takes the frame the way it holds it.

use core::marker::PhantomData;

use fixed::types::{I16F16, U16F16};

use crate::config::{
    PyramidConfig, MAX_IMAGE_DIM, MAX_PYRAMID_LEVELS, MAX_PYRAMID_SCALE, MIN_PYRAMID_SCALE,
};
use crate::image::{ImageView, ImageViewMut};
use crate::Error;

/// One in Q16.
const ONE_Q16: u32 = 1 << 16;

/// `s^level` in Q16, rounded half up at every multiplication.
pub const fn level_scale_q16(scale: U16F16, level: usize) -> u32 {
    let s = scale.to_bits() as u64;
    let mut acc: u64 = ONE_Q16 as u64;
    let mut l = 0;
    while l < level {
        acc = (acc * s + (1 << 15)) >> 16;
        l += 1;
    }
    acc as u32
}

/// Size `(width, height)` of pyramid level `level` for a level-0 image of `width x height`:
/// `round(side * s^level)`, half up, at least 1.
pub const fn level_size(
    width: usize,
    height: usize,
    scale: U16F16,
    level: usize,
) -> (usize, usize) {
    let s = level_scale_q16(scale, level) as u64;
    let w = ((width as u64 * s + (1 << 15)) >> 16) as usize;
    let h = ((height as u64 * s + (1 << 15)) >> 16) as usize;
    (if w == 0 { 1 } else { w }, if h == 0 { 1 } else { h })
}

/// Half-width `r` of the binomial kernel (`n = 2r` taps minus one) used for `scale`.
const fn kernel_radius(scale: U16F16) -> usize {
    let s = scale.to_bits();
    if s >= 37_837 {
        1 // s >= 0.5774: sigma 0.707
    } else if s >= 29_309 {
        2 // s >= 0.4472: sigma 1.0
    } else if s >= 24_772 {
        3 // s >= 0.3780: sigma 1.225
    } else {
        4 // sigma 1.414
    }
}

/// Binomial kernel of half-width `r` (`2r + 1` taps) and its sum.
fn binomial(r: usize) -> ([u32; 9], u32) {
    match r {
        1 => ([1, 2, 1, 0, 0, 0, 0, 0, 0], 4),
        2 => ([1, 4, 6, 4, 1, 0, 0, 0, 0], 16),
        3 => ([1, 6, 15, 20, 15, 6, 1, 0, 0], 64),
        _ => ([1, 8, 28, 56, 70, 56, 28, 8, 1], 256),
    }
}

/// Bytes of caller storage that a pyramid of `levels` levels at `scale` over a
/// `width x height` image needs. Returns 0 for a configuration [`Pyramid::build`] rejects.
pub const fn pyramid_storage_bytes(
    width: usize,
    height: usize,
    levels: usize,
    scale: U16F16,
) -> usize {
    if width == 0
        || height == 0
        || width > MAX_IMAGE_DIM
        || height > MAX_IMAGE_DIM
        || levels == 0
        || levels > MAX_PYRAMID_LEVELS
        || scale.to_bits() < MIN_PYRAMID_SCALE.to_bits()
        || scale.to_bits() > MAX_PYRAMID_SCALE.to_bits()
    {
        return 0;
    }
    let mut total = 0;
    let mut l = 0;
    while l < levels {
        let (w, h) = level_size(width, height, scale, l);
        total += w * h;
        l += 1;
    }
    if levels > 1 {
        total += 2 * width; // one row of 16-bit intermediate values
    }
    total
}

/// Bytes of caller storage that a pyramid reading its frames in place
/// (`Pyramid<'_, InPlace>`) needs: that of [`pyramid_storage_bytes`] without level 0. Returns
/// 0 for a configuration it rejects.
pub const fn pyramid_storage_bytes_in_place(
    width: usize,
    height: usize,
    levels: usize,
    scale: U16F16,
) -> usize {
    let all = pyramid_storage_bytes(width, height, levels, scale);
    if all == 0 {
        0
    } else {
        all - width * height
    }
}

mod sealed {
    pub trait Sealed {}
}

/// How a pyramid, and the tracker that owns two of them, holds level 0: [`Copied`] into its
/// own storage, or the frame itself, borrowed [`InPlace`]. The choice is a type, so that a
/// frame of the wrong kind is a compile error, not a run-time one. Implemented by those two
/// types only.
pub trait FrameAccess: sealed::Sealed {
    /// Whether level 0 lives in the pyramid's storage.
    const STORES_LEVEL0: bool;
}

/// Frames are copied into level 0 of the pyramid's storage; the frame may be dropped or
/// overwritten as soon as [`Pyramid::rebuild`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Copied {}

/// Level 0 is the frame itself, borrowed for the pyramid's lifetime (a camera's DMA buffer, a
/// recording in flash): a frame's bytes less storage, no copy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum InPlace {}

impl sealed::Sealed for Copied {}
impl sealed::Sealed for InPlace {}
impl FrameAccess for Copied {
    const STORES_LEVEL0: bool = true;
}
impl FrameAccess for InPlace {
    const STORES_LEVEL0: bool = false;
}

/// An image pyramid whose levels live in storage the caller owns. `F` says how level 0 is
/// held: [`Copied`] (the default) into that storage, or [`InPlace`], borrowed from the frame.
#[derive(Debug)]
pub struct Pyramid<'s, F: FrameAccess = Copied> {
    storage: &'s mut [u8],
    /// The frame, for a pyramid that borrows level 0 (after its first rebuild).
    level0: Option<ImageView<'s>>,
    levels: usize,
    scale: U16F16,
    sizes: [(usize, usize); MAX_PYRAMID_LEVELS],
    offsets: [usize; MAX_PYRAMID_LEVELS],
    access: PhantomData<F>,
}

impl<'s> Pyramid<'s, Copied> {
    /// Checks `config`, carves the levels out of `storage` and builds them from `src`.
    ///
    /// `storage` must hold at least
    /// `pyramid_storage_bytes(src.width(), src.height(), config.levels, config.scale)` bytes.
    pub fn build(
        src: &ImageView<'_>,
        config: &PyramidConfig,
        storage: &'s mut [u8],
    ) -> Result<Self, Error> {
        // Every level is overwritten by rebuild(), so the storage is not zeroed first.
        let mut p = Self::carve(src.width(), src.height(), config, storage)?;
        p.rebuild(src)?;
        Ok(p)
    }

    /// Rebuilds every level from a new frame of the size this pyramid was made for, copying
    /// it into level 0.
    pub fn rebuild(&mut self, src: &ImageView<'_>) -> Result<(), Error> {
        if (src.width(), src.height()) != self.sizes[0] {
            return Err(Error::SizeMismatch);
        }
        let (w, h) = self.sizes[0];
        let dst = self.storage.get_mut(..w * h).ok_or(Error::SizeMismatch)?;
        ImageViewMut::packed(dst, w, h)?.copy_from(src)?;
        self.rebuild_upper(None)
    }
}

impl<'s> Pyramid<'s, InPlace> {
    /// Rebuilds the pyramid on a new frame, which becomes level 0 (borrowed, not copied);
    /// levels 1 and up are computed from it exactly as [`Pyramid::rebuild`] of a copying
    /// pyramid computes them. Fails on a frame of another size.
    pub fn rebuild(&mut self, src: ImageView<'s>) -> Result<(), Error> {
        if (src.width(), src.height()) != self.sizes[0] {
            return Err(Error::SizeMismatch);
        }
        self.rebuild_upper(Some(&src))?;
        self.level0 = Some(src);
        Ok(())
    }
}

impl<'s, F: FrameAccess> Pyramid<'s, F> {
    /// Bytes of storage a pyramid of this kind needs for `width x height` frames:
    /// [`pyramid_storage_bytes`] when it copies level 0, [`pyramid_storage_bytes_in_place`]
    /// when it borrows it. 0 for a configuration [`Pyramid::new`] rejects.
    pub const fn storage_bytes(width: usize, height: usize, config: &PyramidConfig) -> usize {
        if F::STORES_LEVEL0 {
            pyramid_storage_bytes(width, height, config.levels, config.scale)
        } else {
            pyramid_storage_bytes_in_place(width, height, config.levels, config.scale)
        }
    }

    /// Carves an empty (all-zero) pyramid for `width x height` frames out of `storage` (at
    /// least [`Pyramid::storage_bytes`]); fill it with `rebuild`. Until then every stored
    /// level reads as zeros, and a borrowed level 0 is absent.
    pub fn new(
        width: usize,
        height: usize,
        config: &PyramidConfig,
        storage: &'s mut [u8],
    ) -> Result<Self, Error> {
        let p = Self::carve(width, height, config, storage)?;
        p.storage.fill(0);
        Ok(p)
    }

    /// Checks the configuration and lays the levels out in `storage`, leaving its bytes as
    /// they are.
    fn carve(
        width: usize,
        height: usize,
        config: &PyramidConfig,
        storage: &'s mut [u8],
    ) -> Result<Self, Error> {
        if width == 0 || height == 0 || width > MAX_IMAGE_DIM || height > MAX_IMAGE_DIM {
            return Err(Error::BadDimensions { width, height });
        }
        if config.levels == 0 || config.levels > MAX_PYRAMID_LEVELS {
            return Err(Error::BadLevelCount {
                levels: config.levels,
            });
        }
        if config.scale < MIN_PYRAMID_SCALE || config.scale > MAX_PYRAMID_SCALE {
            return Err(Error::BadScale);
        }
        let needed = Self::storage_bytes(width, height, config);
        if storage.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: storage.len(),
            });
        }
        let mut sizes = [(0, 0); MAX_PYRAMID_LEVELS];
        let mut offsets = [0; MAX_PYRAMID_LEVELS];
        let mut offset = 0;
        for (l, (size, off)) in sizes
            .iter_mut()
            .zip(offsets.iter_mut())
            .take(config.levels)
            .enumerate()
        {
            *size = level_size(width, height, config.scale, l);
            *off = offset;
            if F::STORES_LEVEL0 || l > 0 {
                offset += size.0 * size.1;
            }
        }
        Ok(Self {
            storage,
            level0: None,
            levels: config.levels,
            scale: config.scale,
            sizes,
            offsets,
            access: PhantomData,
        })
    }

    /// Computes levels 1 and up, level 1 from `level0` when level 0 is borrowed (`Some`) or
    /// from the stored level 0 (`None`).
    fn rebuild_upper(&mut self, level0: Option<&ImageView<'_>>) -> Result<(), Error> {
        let last = self.levels - 1;
        let levels_end = if last == 0 && !F::STORES_LEVEL0 {
            0
        } else {
            self.offsets[last] + self.sizes[last].0 * self.sizes[last].1
        };
        let (level_bytes, row) = self.storage.split_at_mut(levels_end);
        for l in 1..self.levels {
            let (head, tail) = level_bytes.split_at_mut(self.offsets[l]);
            let (dw, dh) = self.sizes[l];
            let dst_bytes = tail.get_mut(..dw * dh).ok_or(Error::SizeMismatch)?;
            let mut dstv = ImageViewMut::packed(dst_bytes, dw, dh)?;
            match (l, level0) {
                (1, Some(src)) => downsample(src, &mut dstv, self.scale, row),
                _ => {
                    let (sw, sh) = self.sizes[l - 1];
                    let src_bytes = head
                        .get(self.offsets[l - 1]..self.offsets[l - 1] + sw * sh)
                        .ok_or(Error::SizeMismatch)?;
                    let srcv = ImageView::packed(src_bytes, sw, sh)?;
                    downsample(&srcv, &mut dstv, self.scale, row);
                }
            }
        }
        Ok(())
    }
    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// Scale between consecutive levels.
    pub fn scale(&self) -> U16F16 {
        self.scale
    }

    /// Level `l`, or `None` when `l >= levels()`.
    pub fn level(&self, l: usize) -> Option<ImageView<'_>> {
        if l >= self.levels {
            return None;
        }
        if !F::STORES_LEVEL0 && l == 0 {
            return self.level0;
        }
        let (w, h) = self.sizes[l];
        let off = self.offsets[l];
        let bytes = self.storage.get(off..off + w * h)?;
        ImageView::packed(bytes, w, h).ok()
    }

    /// Size `(width, height)` of level `l`, or `None` when `l >= levels()`.
    pub fn level_size(&self, l: usize) -> Option<(usize, usize)> {
        (l < self.levels).then(|| self.sizes[l])
    }

    /// Maps integer pixel `(x, y)` of level `l` to level-0 pixel coordinates, aligning pixel
    /// centres: `x0 = (x + 0.5) / s^l - 0.5`.
    pub fn to_level0(&self, l: usize, x: usize, y: usize) -> (I16F16, I16F16) {
        to_level0(self.scale, l, x, y)
    }

    /// The nearest integer pixel of level `l` to the level-0 position `(x, y)`: the inverse of
    /// [`Pyramid::to_level0`], `x_l = (x + 0.5) s^l - 0.5` rounded half up. `None` for a
    /// position left of or above the image. The result may lie past the right or bottom edge;
    /// the caller's image access checks it.
    pub fn level_pixel(&self, l: usize, x: I16F16, y: I16F16) -> Option<(usize, usize)> {
        let s = i64::from(level_scale_q16(self.scale, l));
        let f = |v: I16F16| -> Option<usize> {
            let q = (((i64::from(v.to_bits()) + 32_768) * s) >> 16) - 32_768;
            usize::try_from((q + 32_768) >> 16).ok()
        };
        Some((f(x)?, f(y)?))
    }
}

/// Maps integer pixel `(x, y)` of level `l` of a pyramid at `scale` to level-0 coordinates:
/// `x0 = (x + 0.5) / s^l - 0.5`, with `1 / s^l` rounded to Q16.
pub fn to_level0(scale: U16F16, l: usize, x: usize, y: usize) -> (I16F16, I16F16) {
    let s = u64::from(level_scale_q16(scale, l).max(1));
    let inv = ((1u64 << 32) + s / 2) / s; // 1 / s^l in Q16
    let map = |v: usize| -> I16F16 {
        let v = v.min(MAX_IMAGE_DIM) as u64; // lossless: MAX_IMAGE_DIM fits every type here
        let q = ((2 * v + 1) * inv) / 2; // (v + 0.5) / s^l in Q16
        let q = i64::try_from(q).unwrap_or(i64::MAX) - 32_768;
        I16F16::from_bits(i32::try_from(q).unwrap_or(i32::MAX))
    };
    (map(x), map(y))
}

/// Sample position of destination index `i` in the source: `(i + 0.5) * inv - 0.5` in Q16.
#[inline]
fn sample_pos_q16(i: usize, inv_q16: u64) -> (usize, u32) {
    let q = (((2 * i as u64 + 1) * inv_q16) / 2).saturating_sub(32_768);
    ((q >> 16) as usize, ((q >> 8) & 0xFF) as u32)
}

/// Smooths and resamples `src` into `dst` (smaller) using `row` as scratch (one row of
/// `src.width()` 16-bit values); see the module doc.
fn downsample(src: &ImageView<'_>, dst: &mut ImageViewMut<'_>, scale: U16F16, row: &mut [u8]) {
    match kernel_radius(scale) {
        1 => downsample_121(src, dst, scale, row),
        2 => downsample_taps::<6>(src, dst, scale, row),
        3 => downsample_taps::<8>(src, dst, scale, row),
        _ => downsample_taps::<10>(src, dst, scale, row),
    }
}

/// Filter weights of `T = 2r + 2` taps for a sample at Q8 fraction `f` (blur of half-width `r` followed by linear interpolation: tap `j` applies to source index `i - r + j`, and the weights sum to the kernel sum times 256).
#[inline(always)]
fn weights<const T: usize>(f: u32, g: &[u32; 9]) -> [u32; T] {
    let mut w = [0u32; T];
    for (j, wj) in w.iter_mut().enumerate() {
        let left = if j + 1 < T { g[j] * (256 - f) } else { 0 };
        let right = if j >= 1 { g[j - 1] * f } else { 0 };
        *wj = left + right;
    }
    w
}

/// [`downsample`] for a filter of `T` taps. The vertical pass comes first: for each output
/// row, `T` source rows are combined pixel by pixel (contiguous, vectorised) into one row of
/// 16-bit values with 8 fractional bits; the horizontal pass then samples that row.
fn downsample_taps<const T: usize>(
    src: &ImageView<'_>,
    dst: &mut ImageViewMut<'_>,
    scale: U16F16,
    row: &mut [u8],
) {
    let r = (T - 2) / 2;
    let (g, gsum) = binomial(r);
    let (sw, sh) = (src.width(), src.height());
    let s = u64::from(scale.to_bits().max(1));
    let inv = ((1u64 << 32) + s / 2) / s;
    let shift_v = gsum.trailing_zeros(); // kernel sums are powers of two
    let shift_h = shift_v + 16;
    let Some(mid) = row.get_mut(..2 * sw) else {
        return;
    };
    for (dy, out) in dst.rows_mut().enumerate() {
        let (iy, fy) = sample_pos_q16(dy, inv);
        let wy = weights::<T>(fy, &g);
        let mut rows: [&[u8]; T] = [&[]; T];
        for (j, rj) in rows.iter_mut().enumerate() {
            let sy = (iy + j).saturating_sub(r).min(sh - 1);
            *rj = src.row(sy).and_then(|x| x.get(..sw)).unwrap_or(&[]);
        }
        if rows.iter().any(|rj| rj.len() != sw) {
            continue;
        }
        // Vertical: weights total gsum * 256, so the result has 8 fractional bits.
        // Largest value: 255 * 65536 + rounding < 2^32.
        let round_v = 1u32 << (shift_v - 1);
        for (x, m) in mid.chunks_exact_mut(2).enumerate() {
            let mut acc = round_v;
            for j in 0..T {
                acc += wy[j] * u32::from(rows[j][x]);
            }
            let v = (acc >> shift_v).min(u32::from(u16::MAX)) as u16;
            m.copy_from_slice(&v.to_le_bytes());
        }
        // Horizontal: largest sum 65280 * 65536 + 2^23 < 2^32.
        let round_h = 1u32 << (shift_h - 1);
        // Sample positions advance by `inv` per output pixel: q_x = x * inv + inv / 2 - 0.5,
        // the same values as sample_pos_q16, without a multiplication per pixel.
        let mut q = (inv / 2).saturating_sub(32_768);
        for o in out.iter_mut() {
            let (ix, fx) = ((q >> 16) as usize, ((q >> 8) & 0xFF) as u32);
            q += inv;
            let wx = weights::<T>(fx, &g);
            let mut acc = round_h;
            if ix >= r && ix + T - r <= sw {
                if let Some(win) = mid.get(2 * (ix - r)..2 * (ix - r + T)) {
                    for (b, &wj) in win.chunks_exact(2).zip(wx.iter()) {
                        acc += wj * u32::from(u16::from_le_bytes([b[0], b[1]]));
                    }
                }
            } else {
                for (j, &wj) in wx.iter().enumerate() {
                    let sx = (ix + j).saturating_sub(r).min(sw - 1);
                    let v = mid
                        .get(2 * sx..2 * sx + 2)
                        .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
                    acc += wj * u32::from(v);
                }
            }
            *o = (acc >> shift_h).min(255) as u8;
        }
    }
}

/// [`downsample_taps`]`::<4>` (the `[1 2 1]` blur, scales 0.58 to 0.9, the default 0.6),
/// with the same results, in fewer operations: the four weights of a sample at fraction `f`
/// are `256 - f, 512 - f, 256 + f, f`, so the filtered value of `p0..p3` is
/// `256 (p0 + 2 p1 + p2) + f (p2 + p3 - p0 - p1)`, one multiplication instead of four.
fn downsample_121(src: &ImageView<'_>, dst: &mut ImageViewMut<'_>, scale: U16F16, row: &mut [u8]) {
    // With SIMD the four weights vectorise better in the vertical pass (callgrind on x86-64:
    // 7.2M against 7.5M instructions per 640x480 build); the same values either way.
    if crate::config::VECTOR_TARGET {
        downsample_121_with::<true>(src, dst, scale, row);
    } else {
        downsample_121_with::<false>(src, dst, scale, row);
    }
}

/// [`downsample_121`], its vertical pass with the four weights (`WEIGHTED_COLUMNS`) or in the
/// `[1 2 1]` form.
fn downsample_121_with<const WEIGHTED_COLUMNS: bool>(
    src: &ImageView<'_>,
    dst: &mut ImageViewMut<'_>,
    scale: U16F16,
    row: &mut [u8],
) {
    let (sw, sh) = (src.width(), src.height());
    let s = u64::from(scale.to_bits().max(1));
    let inv = ((1u64 << 32) + s / 2) / s;
    let Some(mid) = row.get_mut(..2 * sw) else {
        return;
    };
    // The sum of 256 (p0 + 2 p1 + p2) and f (p2 + p3 - p0 - p1), which is the non-negative
    // weighted sum: computed modulo 2^32, it is exact.
    #[inline(always)]
    fn filter(p0: u32, p1: u32, p2: u32, p3: u32, f: u32) -> u32 {
        let blur = p0 + 2 * p1 + p2;
        let slope = (p2 + p3).wrapping_sub(p0 + p1);
        (blur << 8).wrapping_add(f.wrapping_mul(slope))
    }
    for (dy, out) in dst.rows_mut().enumerate() {
        let (iy, fy) = sample_pos_q16(dy, inv);
        let sy = |j: usize| (iy + j).saturating_sub(1).min(sh - 1);
        let (Some(r0), Some(r1), Some(r2), Some(r3)) = (
            src.row(sy(0)).and_then(|x| x.get(..sw)),
            src.row(sy(1)).and_then(|x| x.get(..sw)),
            src.row(sy(2)).and_then(|x| x.get(..sw)),
            src.row(sy(3)).and_then(|x| x.get(..sw)),
        ) else {
            continue;
        };
        // Vertical: 8 fractional bits, at most (255 * 1024 + 2) >> 2 = 65280.
        let wy = [256 - fy, 512 - fy, 256 + fy, fy];
        for ((((m, &a), &b), &c), &d) in mid.chunks_exact_mut(2).zip(r0).zip(r1).zip(r2).zip(r3) {
            let (a, b, c, d) = (u32::from(a), u32::from(b), u32::from(c), u32::from(d));
            let acc = if WEIGHTED_COLUMNS {
                wy[0] * a + wy[1] * b + wy[2] * c + wy[3] * d + 2
            } else {
                filter(a, b, c, d, fy) + 2
            };
            // The mask changes nothing (at most 65280) and spares a saturation.
            let v = u16::try_from((acc >> 2) & 0xFFFF).unwrap_or(u16::MAX);
            m.copy_from_slice(&v.to_le_bytes());
        }
        // Horizontal: at most (65280 * 1024 + 2^17) >> 18 = 255.
        let at = |i: usize| {
            mid.get(2 * i..2 * i + 2)
                .map_or(0, |b| u32::from(u16::from_le_bytes([b[0], b[1]])))
        };
        // q stays below 2^29 (about width * 2^16, widths up to MAX_IMAGE_DIM): u32 is enough.
        let step = u32::try_from(inv).unwrap_or(u32::MAX);
        let mut q = (step / 2).saturating_sub(32_768);
        for o in out.iter_mut() {
            let (ix, fx) = ((q >> 16) as usize, (q >> 8) & 0xFF);
            q = q.wrapping_add(step);
            let word = |b: &[u8]| <[u8; 4]>::try_from(b).map_or(0, u32::from_le_bytes);
            // The four values from column `ix - 1`; `None` at the left border (`ix == 0`, the
            // first output at most) and past the right one.
            let inner = ix
                .checked_sub(1)
                .and_then(|first| mid.get(2 * first..2 * first + 8));
            let acc = match inner {
                Some(win) => {
                    // Two 16-bit values per word.
                    let (a, b) = (word(&win[..4]), word(&win[4..]));
                    filter(a & 0xFFFF, a >> 16, b & 0xFFFF, b >> 16, fx)
                }
                _ => {
                    // Borders replicate the edge pixel.
                    let v = |j: usize| at((ix + j).saturating_sub(1).min(sw - 1));
                    filter(v(0), v(1), v(2), v(3), fx)
                }
            };
            // The mask changes nothing (at most 255) and spares a saturation.
            *o = u8::try_from(((acc + (1 << 17)) >> 18) & 0xFF).unwrap_or(u8::MAX);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conformance::test_pattern;

    #[test]
    fn level_sizes_round_half_up() {
        let s = crate::config::DEFAULT_PYRAMID_SCALE;
        assert_eq!(level_size(640, 480, s, 0), (640, 480));
        assert_eq!(level_size(640, 480, s, 1), (384, 288));
        assert_eq!(level_size(640, 480, s, 2), (230, 173)); // 230.4, 172.8
        assert_eq!(level_size(640, 480, s, 3), (138, 104)); // 138.24, 103.68
        assert_eq!(level_size(320, 240, s, 1), (192, 144));
        assert_eq!(level_size(320, 240, s, 3), (69, 52)); // 69.12, 51.84
        assert_eq!(level_size(3, 3, s, 7), (1, 1));
    }

    #[test]
    fn storage_bytes_and_errors() {
        let cfg = PyramidConfig::default();
        let n = pyramid_storage_bytes(64, 48, cfg.levels, cfg.scale);
        let img = [0u8; 64 * 48];
        let v = ImageView::packed(&img, 64, 48).unwrap();
        let mut small = [0u8; 10];
        assert!(matches!(
            Pyramid::build(&v, &cfg, &mut small),
            Err(Error::BufferTooSmall { .. })
        ));
        let mut storage = [0u8; 8192];
        assert!(Pyramid::build(&v, &cfg, &mut storage[..n]).is_ok());
        let bad_levels = PyramidConfig { levels: 9, ..cfg };
        assert_eq!(
            Pyramid::build(&v, &bad_levels, &mut storage).err(),
            Some(Error::BadLevelCount { levels: 9 })
        );
        let bad_scale = PyramidConfig {
            scale: U16F16::from_num(0.95),
            ..cfg
        };
        assert_eq!(
            Pyramid::build(&v, &bad_scale, &mut storage).err(),
            Some(Error::BadScale)
        );
        assert_eq!(pyramid_storage_bytes(0, 48, 4, cfg.scale), 0);
    }

    #[test]
    fn constant_image_stays_constant() {
        for &scale in &[0.3, 0.45, 0.5, 0.6, 0.75, 0.9] {
            let cfg = PyramidConfig {
                levels: 5,
                scale: U16F16::from_num(scale),
            };
            let img = vec![173u8; 97 * 61];
            let v = ImageView::packed(&img, 97, 61).unwrap();
            let mut storage = vec![0u8; pyramid_storage_bytes(97, 61, 5, cfg.scale)];
            let p = Pyramid::build(&v, &cfg, &mut storage).unwrap();
            for l in 0..5 {
                let lv = p.level(l).unwrap();
                assert!(
                    lv.data().iter().all(|&x| x == 173),
                    "scale {scale} level {l}"
                );
            }
        }
    }

    #[test]
    fn mean_intensity_is_kept() {
        let (w, h) = (320, 240);
        let mut img = vec![0u8; w * h];
        test_pattern::render(&mut ImageViewMut::packed(&mut img, w, h).unwrap(), 7);
        let v = ImageView::packed(&img, w, h).unwrap();
        let mean0 = v.sum() as f64 / (w * h) as f64;
        for &scale in &[0.3, 0.5, 0.6, 0.9] {
            let cfg = PyramidConfig {
                levels: 4,
                scale: U16F16::from_num(scale),
            };
            let mut storage = vec![0u8; pyramid_storage_bytes(w, h, 4, cfg.scale)];
            let p = Pyramid::build(&v, &cfg, &mut storage).unwrap();
            for l in 1..4 {
                let lv = p.level(l).unwrap();
                let mean = lv.sum() as f64 / (lv.width() * lv.height()) as f64;
                assert!(
                    (mean - mean0).abs() < 1.5,
                    "scale {scale} level {l}: mean {mean} vs {mean0}"
                );
            }
        }
    }

    #[test]
    fn linear_ramp_is_resampled_at_pixel_centres() {
        // I(x) = 2x on level 0; level 1 at scale 0.5 samples x0 = 2x + 0.5, so I = 4x + 1
        // (the blur keeps a linear ramp unchanged away from the borders).
        let (w, h) = (100, 20);
        let img: Vec<u8> = (0..w * h).map(|i| (2 * (i % w)) as u8).collect();
        let v = ImageView::packed(&img, w, h).unwrap();
        let cfg = PyramidConfig {
            levels: 2,
            scale: U16F16::from_num(0.5),
        };
        let mut storage = vec![0u8; pyramid_storage_bytes(w, h, 2, cfg.scale)];
        let p = Pyramid::build(&v, &cfg, &mut storage).unwrap();
        let l1 = p.level(1).unwrap();
        for x in 3..45 {
            let got = i32::from(l1.get(x, 5).unwrap());
            assert!((got - (4 * x as i32 + 1)).abs() <= 1, "x {x}: {got}");
        }
    }

    #[test]
    fn to_level0_aligns_centres() {
        let s = U16F16::from_num(0.5);
        let (x, y) = to_level0(s, 1, 10, 0);
        assert!((x.to_num::<f64>() - 20.5).abs() < 1e-3);
        assert!((y.to_num::<f64>() - 0.5).abs() < 1e-3);
        let (x, _) = to_level0(s, 0, 10, 0);
        assert!((x.to_num::<f64>() - 10.0).abs() < 1e-4);
    }

    /// A pyramid that borrows level 0 has the same levels as one that copies it, from a strided
    /// frame too, in a frame's bytes less storage.
    #[test]
    fn in_place_level_0_matches_the_copy() {
        let (w, h, stride) = (160, 120, 170);
        let mut frame = vec![0u8; stride * h];
        let mut packed = vec![0u8; w * h];
        test_pattern::render(&mut ImageViewMut::packed(&mut packed, w, h).unwrap(), 3);
        for y in 0..h {
            frame[y * stride..y * stride + w].copy_from_slice(&packed[y * w..(y + 1) * w]);
        }
        let view = ImageView::new(&frame, w, h, stride).unwrap();
        for levels in [1, 2, 4] {
            let cfg = PyramidConfig {
                levels,
                ..PyramidConfig::default()
            };
            let full = pyramid_storage_bytes(w, h, levels, cfg.scale);
            let part = pyramid_storage_bytes_in_place(w, h, levels, cfg.scale);
            assert_eq!(full - part, w * h);
            let mut a = vec![0u8; full];
            let mut b = vec![0u8; part];
            let copy = Pyramid::build(&view, &cfg, &mut a).unwrap();
            let mut borrowed = Pyramid::<InPlace>::new(w, h, &cfg, &mut b).unwrap();
            assert!(borrowed.level(0).is_none());
            borrowed.rebuild(view).unwrap();
            for l in 0..levels {
                let (x, y) = (copy.level(l).unwrap(), borrowed.level(l).unwrap());
                assert_eq!((x.width(), x.height()), (y.width(), y.height()));
                for r in 0..x.height() {
                    assert_eq!(x.row(r), y.row(r), "level {l} row {r}");
                }
            }
            assert!(borrowed
                .rebuild(ImageView::new(&frame, w - 1, h, stride).unwrap())
                .is_err());
        }
        let small = pyramid_storage_bytes_in_place(w, h, 4, PyramidConfig::default().scale) - 1;
        let mut d = vec![0u8; small];
        assert!(Pyramid::<InPlace>::new(w, h, &PyramidConfig::default(), &mut d).is_err());
    }

    /// Level `l` from level `l - 1` as the module doc defines it, written plainly: sample
    /// position per output index, `T` weights, clamped (edge-replicating) source indices, the
    /// vertical pass rounded to 8 fractional bits, then the horizontal pass rounded once.
    /// Level sizes come from level 0 (`level_size`), so the destination size is given.
    fn reference_level(
        src: &[u8],
        (sw, sh): (usize, usize),
        (dw, dh): (usize, usize),
        scale: U16F16,
    ) -> Vec<u8> {
        let r = kernel_radius(scale);
        let t = 2 * r + 2;
        let (g, gsum) = binomial(r);
        let s = u64::from(scale.to_bits());
        let inv = ((1u64 << 32) + s / 2) / s;
        let shift_v = u64::from(gsum.trailing_zeros());
        let shift_h = shift_v + 16;
        // Source index and the weights of output index `d`.
        let taps = |d: usize, n: usize| -> Vec<(usize, u64)> {
            let q = (((2 * d as u64 + 1) * inv) / 2).saturating_sub(32_768);
            let (i, f) = ((q >> 16) as i64, (q >> 8) & 0xFF);
            (0..t)
                .map(|j| {
                    let left = if j + 1 < t {
                        u64::from(g[j]) * (256 - f)
                    } else {
                        0
                    };
                    let right = if j >= 1 { u64::from(g[j - 1]) * f } else { 0 };
                    let at = (i - r as i64 + j as i64).clamp(0, n as i64 - 1) as usize;
                    (at, left + right)
                })
                .collect()
        };
        let mut out = vec![0u8; dw * dh];
        for dy in 0..dh {
            let ty = taps(dy, sh);
            let mid: Vec<u64> = (0..sw)
                .map(|x| {
                    let acc: u64 = ty
                        .iter()
                        .map(|&(y, w)| w * u64::from(src[y * sw + x]))
                        .sum();
                    ((acc + (1 << (shift_v - 1))) >> shift_v).min(65_535)
                })
                .collect();
            for dx in 0..dw {
                let acc: u64 = taps(dx, sw).iter().map(|&(x, w)| w * mid[x]).sum();
                out[dy * dw + dx] = ((acc + (1 << (shift_h - 1))) >> shift_h).min(255) as u8;
            }
        }
        out
    }

    /// The left border of the horizontal pass (output column 0 samples source column -1,
    /// replicated) in a debug build, where a wrapped `ix - 1` would panic: known values, then
    /// whole pyramids of small images against [`reference_level`], every scale's filter.
    #[test]
    fn left_border_matches_the_reference() {
        // One row [100, 200, 40, 0, 0] at the default scale: level 1 is 3x1. Output 0 samples
        // at Q16 position inv / 2 - 0.5 = 21845 (inv = 109226): column 0, fraction 85 / 256.
        // Its taps are columns -1, 0, 1, 2, clamped to 0, 0, 1, 2, with the weights
        // 256 - 85, 512 - 85, 256 + 85, 85 (sum 1024; every row is the same, so the vertical
        // pass gives 256 p): (171 * 100 + 427 * 100 + 341 * 200 + 85 * 40) / 1024 = 128.3.
        let img = [100u8, 200, 40, 0, 0];
        let v = ImageView::packed(&img, 5, 1).unwrap();
        let cfg = PyramidConfig {
            levels: 2,
            ..PyramidConfig::default()
        };
        let mut storage = vec![0u8; pyramid_storage_bytes(5, 1, 2, cfg.scale)];
        let p = Pyramid::build(&v, &cfg, &mut storage).unwrap();
        let l1 = p.level(1).unwrap();
        assert_eq!((l1.width(), l1.height()), (3, 1));
        assert_eq!(l1.get(0, 0), Some(128));
        assert_eq!(
            l1.data(),
            &reference_level(&img, (5, 1), (3, 1), cfg.scale)[..]
        );

        for (w, h, seed) in [
            (1, 1, 1u32),
            (2, 2, 2),
            (3, 5, 3),
            (7, 4, 4),
            (16, 9, 5),
            (33, 17, 6),
        ] {
            let mut rng =
                crate::geometry::random::XorShift32::new(seed.wrapping_mul(0x9E37_79B9) | 1);
            let img: Vec<u8> = (0..w * h).map(|_| rng.next_u32() as u8).collect();
            let v = ImageView::packed(&img, w, h).unwrap();
            for scale in [0.3, 0.4, 0.45, 0.5, 0.58, 0.6, 0.75, 0.9] {
                let cfg = PyramidConfig {
                    levels: 4,
                    scale: U16F16::from_num(scale),
                };
                let mut storage = vec![0u8; pyramid_storage_bytes(w, h, 4, cfg.scale)];
                let p = Pyramid::build(&v, &cfg, &mut storage).unwrap();
                for l in 1..4 {
                    let (prev, lv) = (p.level(l - 1).unwrap(), p.level(l).unwrap());
                    let want = reference_level(
                        prev.data(),
                        (prev.width(), prev.height()),
                        (lv.width(), lv.height()),
                        cfg.scale,
                    );
                    assert_eq!(lv.data(), &want[..], "{w}x{h} scale {scale} level {l}");
                }
            }
        }
    }

    #[test]
    fn the_121_filter_is_the_generic_four_taps() {
        for (w, h, seed) in [
            (320, 240, 1u32),
            (97, 61, 2),
            (5, 4, 3),
            (64, 3, 4),
            (2, 2, 5),
        ] {
            let mut img = vec![0u8; w * h];
            let mut state = seed.wrapping_mul(0x9E37_79B9) | 1;
            for (i, p) in img.iter_mut().enumerate() {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                // Noise, saturated patches and ramps.
                *p = match (i / 7 + seed as usize) % 4 {
                    0 => state as u8,
                    1 => 255,
                    2 => 0,
                    _ => (i % w) as u8,
                };
            }
            let src = ImageView::packed(&img, w, h).unwrap();
            for scale in [0.58, 0.6, 0.6667, 0.75, 0.8, 0.9] {
                let scale = U16F16::from_num(scale);
                assert_eq!(kernel_radius(scale), 1, "{scale}");
                let (dw, dh) = level_size(w, h, scale, 1);
                let mut a = vec![0u8; dw * dh];
                let mut b = vec![0u8; dw * dh];
                let mut row = vec![0u8; 2 * w];
                downsample_121_with::<false>(
                    &src,
                    &mut ImageViewMut::packed(&mut a, dw, dh).unwrap(),
                    scale,
                    &mut row,
                );
                let mut c = vec![0u8; dw * dh];
                downsample_121_with::<true>(
                    &src,
                    &mut ImageViewMut::packed(&mut c, dw, dh).unwrap(),
                    scale,
                    &mut row,
                );
                assert_eq!(a, c, "{w}x{h} scale {scale}: the two vertical passes");
                downsample_taps::<4>(
                    &src,
                    &mut ImageViewMut::packed(&mut b, dw, dh).unwrap(),
                    scale,
                    &mut row,
                );
                assert_eq!(a, b, "{w}x{h} scale {scale}");
            }
        }
    }
}
