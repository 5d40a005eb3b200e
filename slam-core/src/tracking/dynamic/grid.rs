//! The candidates and samples of the grid-guided RANSAC on the fundamental matrix (the Xi'an
//! study's second stage).
//!
//! The image is divided into `rows x cols` cells (2 x 4 by default). In each cell the points
//! are ranked by a combined score, their dynamic score plus `quality_weight` times their match
//! quality, and the best `candidate_fraction` of them (at least `min_candidates_per_cell`, or
//! all the cell has) are the cell's candidates. An 8-point sample takes one candidate from
//! each cell in turn; when a cell has none, from a non-empty cell drawn at random, so that a
//! sample always has 8 distinct points when there are 8 candidates. Samples spread over the
//! image are better conditioned, and drawing from the likeliest static points needs fewer of
//! them.
//!
//! The match quality of a point is how far the flow put it from where the motion model
//! predicted it, `d`, relative to the set's mean: `min(1, d / (2 mean(d) + 0.5 px))`. A point
//! on a moving object is found away from where the camera's motion alone would put it.

use fixed::types::U0F8;
use heapless::Vec;

use crate::geometry::random::XorShift32;
use crate::geometry::Point2;

/// Most grid cells ([`GridSamplingConfig::rows`] times [`GridSamplingConfig::cols`]).
pub const MAX_GRID_CELLS: usize = 16;

/// Parameters of the grid-guided sampling, each with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct GridSamplingConfig {
    /// Rows of the grid. Default 2.
    pub rows: usize,
    /// Columns of the grid. Default 4.
    pub cols: usize,
    /// Share of each cell's points, best first, that are candidates. Default 0.5.
    pub candidate_fraction: f32,
    /// Fewest candidates of a cell (or all its points, when it has fewer). Default 2.
    pub min_candidates_per_cell: usize,
    /// Weight of the match quality in the combined score. Default 0.5.
    pub quality_weight: f32,
}

impl Default for GridSamplingConfig {
    fn default() -> Self {
        Self {
            rows: 2,
            cols: 4,
            candidate_fraction: 0.5,
            min_candidates_per_cell: 2,
            quality_weight: 0.5,
        }
    }
}

/// The candidates of each cell, `N` points at most: indices into the point columns, grouped
/// by cell, each cell's best first.
#[derive(Debug)]
pub struct GridCandidates<const N: usize> {
    /// `(combined score, index)` of every point, grouped by cell.
    ranked: Vec<(u16, u16), N>,
    /// Start of each cell's points in `ranked`, and one past the last cell's.
    start: [u16; MAX_GRID_CELLS + 1],
    /// Candidates of each cell (its first points in `ranked`).
    chosen: [u16; MAX_GRID_CELLS],
    /// Cells in use.
    cells: usize,
    /// Cells with at least one candidate.
    non_empty: [u8; MAX_GRID_CELLS],
    non_empty_len: usize,
}

impl<const N: usize> Default for GridCandidates<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> GridCandidates<N> {
    /// No candidates.
    pub const fn new() -> Self {
        Self {
            ranked: Vec::new(),
            start: [0; MAX_GRID_CELLS + 1],
            chosen: [0; MAX_GRID_CELLS],
            cells: 0,
            non_empty: [0; MAX_GRID_CELLS],
            non_empty_len: 0,
        }
    }

    /// Ranks the points at `current_px` (in a `width x height` image) of dynamic score
    /// `scores`, predicted at `predicted_px`, into the cells of `cfg`, and picks each cell's
    /// candidates. Points beyond `N` are left out; a grid of more than [`MAX_GRID_CELLS`]
    /// cells is cut to that many rows.
    pub fn build(
        &mut self,
        current_px: &[Point2],
        predicted_px: &[Point2],
        scores: &[U0F8],
        (width, height): (usize, usize),
        cfg: &GridSamplingConfig,
    ) {
        let cols = cfg.cols.clamp(1, MAX_GRID_CELLS);
        let rows = cfg.rows.clamp(1, MAX_GRID_CELLS / cols);
        self.cells = rows * cols;
        self.ranked.clear();
        self.start = [0; MAX_GRID_CELLS + 1];
        self.chosen = [0; MAX_GRID_CELLS];
        self.non_empty_len = 0;
        let n = current_px
            .len()
            .min(predicted_px.len())
            .min(scores.len())
            .min(N);
        let deviation = |i: usize| -> f32 {
            match (current_px.get(i), predicted_px.get(i)) {
                (Some(c), Some(p)) => crate::arch::sqrt_f32(c.distance_sq(p)),
                _ => 0.0,
            }
        };
        let mean = if n > 0 {
            (0..n).map(deviation).sum::<f32>() / n as f32
        } else {
            0.0
        };
        let scale = 2.0 * mean + 0.5;
        let weight = cfg.quality_weight.max(0.0);
        let cell_of = |p: &Point2| -> usize {
            let [x, y] = p.to_f32();
            let cx = (x.max(0.0) * cols as f32 / width.max(1) as f32) as usize;
            let cy = (y.max(0.0) * rows as f32 / height.max(1) as f32) as usize;
            cy.min(rows - 1) * cols + cx.min(cols - 1)
        };
        // Count per cell, then place each point in its cell's range (a counting sort).
        let mut count = [0u16; MAX_GRID_CELLS];
        for p in current_px.iter().take(n) {
            if let Some(c) = count.get_mut(cell_of(p)) {
                *c = c.saturating_add(1);
            }
        }
        let mut next = [0u16; MAX_GRID_CELLS];
        let mut acc = 0u16;
        for c in 0..self.cells {
            if let (Some(s), Some(x), Some(k)) =
                (self.start.get_mut(c), next.get_mut(c), count.get(c))
            {
                *s = acc;
                *x = acc;
                acc = acc.saturating_add(*k);
            }
        }
        if let Some(s) = self.start.get_mut(self.cells) {
            *s = acc;
        }
        for _ in 0..n {
            let _ = self.ranked.push((0, 0));
        }
        for (i, (p, s)) in current_px.iter().zip(scores).take(n).enumerate() {
            let q = (deviation(i) / scale).min(1.0);
            // At most 1 + weight, scaled to u16 with room to spare.
            let combined = (s.to_num::<f32>() + weight * q) * 16_000.0;
            let combined = combined.clamp(0.0, f32::from(u16::MAX)) as u16;
            let c = cell_of(p);
            let (Some(slot), Ok(index)) = (next.get_mut(c), u16::try_from(i)) else {
                continue;
            };
            if let Some(r) = self.ranked.get_mut(usize::from(*slot)) {
                *r = (combined, index);
            }
            *slot = slot.saturating_add(1);
        }
        // Rank each cell (insertion sort: a cell holds a few dozen points) and choose.
        for c in 0..self.cells {
            let (Some(&a), Some(&b)) = (self.start.get(c), self.start.get(c + 1)) else {
                continue;
            };
            let Some(cell) = self.ranked.get_mut(usize::from(a)..usize::from(b)) else {
                continue;
            };
            for i in 1..cell.len() {
                let mut j = i;
                while j > 0 && cell.get(j - 1) > cell.get(j) {
                    cell.swap(j - 1, j);
                    j -= 1;
                }
            }
            let len = cell.len();
            let by_fraction = (len as f32 * cfg.candidate_fraction.clamp(0.0, 1.0)) as usize;
            let k = by_fraction.max(cfg.min_candidates_per_cell).min(len);
            if let Some(ch) = self.chosen.get_mut(c) {
                *ch = u16::try_from(k).unwrap_or(u16::MAX);
            }
            if k > 0 {
                if let Some(slot) = self.non_empty.get_mut(self.non_empty_len) {
                    *slot = u8::try_from(c).unwrap_or(u8::MAX);
                    self.non_empty_len += 1;
                }
            }
        }
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.chosen
            .iter()
            .take(self.cells)
            .map(|&k| usize::from(k))
            .sum()
    }

    /// True when there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The candidates of cell `c`, best first (point indices).
    pub fn cell(&self, c: usize) -> impl Iterator<Item = usize> + '_ {
        let a = self.start.get(c).copied().unwrap_or(0);
        let k = self.chosen.get(c).copied().unwrap_or(0);
        let range = usize::from(a)..usize::from(a).saturating_add(usize::from(k));
        self.ranked
            .get(range)
            .unwrap_or(&[])
            .iter()
            .map(|&(_, i)| usize::from(i))
    }

    /// Every candidate (point indices).
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.cells).flat_map(move |c| self.cell(c))
    }

    /// The inlier share among the candidates, given the inlier mask of all points.
    pub fn inlier_ratio(&self, inliers: &[bool]) -> f32 {
        let n = self.len();
        if n == 0 {
            return 0.0;
        }
        let k = self
            .iter()
            .filter(|&i| inliers.get(i).copied().unwrap_or(false))
            .count();
        k as f32 / n as f32
    }

    /// One 8-point sample: draw `d` from cell `d mod cells`, or from a random non-empty cell
    /// when that one has no candidate, each a candidate drawn at random; `None` with fewer
    /// than 8 candidates or when the draws keep repeating a point.
    pub fn sample(&self, rng: &mut XorShift32) -> Option<[usize; 8]> {
        if self.len() < 8 || self.cells == 0 {
            return None;
        }
        let mut out = [0usize; 8];
        let mut filled = 0;
        let mut draws = 0;
        while filled < 8 && draws < 128 {
            draws += 1;
            let mut c = filled % self.cells;
            if self.chosen.get(c).copied().unwrap_or(0) == 0 {
                let ne = u32::try_from(self.non_empty_len).ok()?;
                let pick = usize::try_from(rng.below(ne)).ok()?;
                c = usize::from(*self.non_empty.get(pick)?);
            }
            let k = u32::from(self.chosen.get(c).copied().unwrap_or(0));
            let j = usize::try_from(rng.below(k)).ok()?;
            let Some(i) = self.cell(c).nth(j) else {
                continue;
            };
            if !out.get(..filled)?.contains(&i) {
                *out.get_mut(filled)? = i;
                filled += 1;
            }
        }
        (filled == 8).then_some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fixed::types::I16F16;

    fn px(x: f32, y: f32) -> Point2 {
        Point2::new(I16F16::from_num(x), I16F16::from_num(y))
    }

    #[test]
    fn candidates_are_each_cells_best_and_samples_span_the_grid() {
        // 4 points in each of the 8 cells of a 400x200 image; in every cell, the point with
        // index 4c + 3 has the worst score and 4c + 2 the worst match.
        let mut cur = std::vec::Vec::new();
        let mut pred = std::vec::Vec::new();
        let mut scores = std::vec::Vec::new();
        for c in 0..8 {
            let (cx, cy) = ((c % 4) as f32 * 100.0 + 50.0, (c / 4) as f32 * 100.0 + 50.0);
            for k in 0..4 {
                cur.push(px(cx + k as f32, cy));
                let off = if k == 2 { 30.0 } else { 0.0 };
                pred.push(px(cx + k as f32 + off, cy));
                scores.push(U0F8::from_bits(if k == 3 { 200 } else { 10 * k }));
            }
        }
        let mut g = GridCandidates::<64>::new();
        g.build(
            &cur,
            &pred,
            &scores,
            (400, 200),
            &GridSamplingConfig::default(),
        );
        assert_eq!(g.len(), 16);
        for c in 0..8 {
            let chosen: std::vec::Vec<usize> = g.cell(c).collect();
            assert_eq!(chosen, [4 * c, 4 * c + 1], "cell {c}");
        }
        let mut rng = XorShift32::new(3);
        for _ in 0..50 {
            let s = g.sample(&mut rng).unwrap();
            for (d, i) in s.iter().enumerate() {
                assert_eq!(i / 4, d, "draw {d} comes from cell {d}");
            }
        }
        let mut mask = [false; 32];
        mask[0] = true;
        mask[5] = true;
        mask[3] = true; // not a candidate
        assert!((g.inlier_ratio(&mask) - 2.0 / 16.0).abs() < 1e-6);
    }

    #[test]
    fn empty_cells_are_filled_from_others() {
        // All 12 points in the top-left cell.
        let cur: std::vec::Vec<Point2> = (0..12).map(|i| px(i as f32, 5.0)).collect();
        let scores = [U0F8::ZERO; 12];
        let mut g = GridCandidates::<16>::new();
        let cfg = GridSamplingConfig {
            candidate_fraction: 1.0,
            ..GridSamplingConfig::default()
        };
        g.build(&cur, &cur, &scores, (400, 200), &cfg);
        assert_eq!(g.len(), 12);
        let s = g.sample(&mut XorShift32::new(9)).unwrap();
        let mut sorted = s;
        sorted.sort_unstable();
        assert!(sorted.windows(2).all(|w| w[0] < w[1]), "distinct: {s:?}");
        let few = GridCandidates::<16>::new();
        assert!(few.sample(&mut XorShift32::new(1)).is_none());
    }
}
