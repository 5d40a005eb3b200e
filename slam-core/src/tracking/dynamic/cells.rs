//! The image cells where the recent frames found moving points, so that a keyframe takes no
//! keypoint there: how recent each cell's last mark is, over a grid of square cells. A cell counts
//! as moving for `memory_frames` frames after its last mark, and so do its neighbours within
//! `dilation` cells: a moving object found a few frames ago is still nearby, and its points
//! that entered the last keyframe are the ones the rejection has just removed.
//!
//! A cell is marked where the dynamic-point rejection removed a point as moving, where the
//! prior marks a keypoint, and where most of the points the pose rejected as outliers lie
//! ([`DynamicCells::mark_where_mostly`]): a moving object's points right after they entered a
//! keyframe have moved too little for the voting but already miss the pose.

use crate::geometry::Point2;

/// Most cells of the grid (a 1280x960 frame in 32-pixel cells has 1200).
pub const MAX_DYNAMIC_CELLS: usize = 2048;

/// The recency of a cell never marked (or marked [`MARKED_NOW`] frames ago or more): 0, so
/// that a new [`DynamicCells`] is all zero bytes (a `static` of it goes to `.bss`).
const NEVER: u8 = 0;
/// The recency of a cell marked this frame; each frame takes one from it, down to [`NEVER`]:
/// a recency `r` is `MARKED_NOW - r` frames since the last mark.
const MARKED_NOW: u8 = u8::MAX;

/// The cells of a `width x height` image, each `cell_px` pixels square (made larger when the
/// image would need more than [`MAX_DYNAMIC_CELLS`]), with the frames since each was marked.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DynamicCells {
    /// Per cell: [`MARKED_NOW`] minus the frames since it was last marked, [`NEVER`] (0) when
    /// never marked.
    recency: [u8; MAX_DYNAMIC_CELLS],
    /// Frames a mark lasts.
    memory_frames: u8,
    /// Neighbouring cells a mark covers, in each direction.
    dilation: u8,
    /// Per cell: flagged and unflagged points ([`DynamicCells::mark_where_mostly`]'s scratch).
    flagged: [u8; MAX_DYNAMIC_CELLS],
    unflagged: [u8; MAX_DYNAMIC_CELLS],
    /// Cell side, pixels; 0 (no grid, every point outside it) until the first
    /// [`DynamicCells::begin_frame`].
    cell_px: usize,
    cols: usize,
    rows: usize,
    marked: usize,
}

impl Default for DynamicCells {
    fn default() -> Self {
        Self::new()
    }
}

impl DynamicCells {
    /// No cells (set up with [`DynamicCells::begin_frame`]).
    pub const fn new() -> Self {
        Self {
            recency: [NEVER; MAX_DYNAMIC_CELLS],
            memory_frames: 0,
            dilation: 0,
            flagged: [0; MAX_DYNAMIC_CELLS],
            unflagged: [0; MAX_DYNAMIC_CELLS],
            cell_px: 0,
            cols: 0,
            rows: 0,
            marked: 0,
        }
    }

    /// Starts a frame over `width x height` pixels in cells of `cell_px` (or the smallest
    /// larger size that fits [`MAX_DYNAMIC_CELLS`]), whose marks last `memory_frames` frames
    /// (0: this frame only) and cover `dilation` neighbouring cells: every mark ages by one
    /// frame, or all are cleared when the grid changed.
    pub fn begin_frame(
        &mut self,
        (width, height): (usize, usize),
        cell_px: usize,
        memory_frames: u8,
        dilation: u8,
    ) {
        self.marked = 0;
        self.memory_frames = memory_frames.min(MARKED_NOW - 1);
        self.dilation = dilation;
        let mut c = cell_px.max(1);
        let (cols, rows) = loop {
            let cols = width.div_ceil(c);
            let rows = height.div_ceil(c);
            if cols.saturating_mul(rows) <= MAX_DYNAMIC_CELLS {
                break (cols, rows);
            }
            c = c.saturating_mul(2);
        };
        if (c, cols, rows) != (self.cell_px, self.cols, self.rows) {
            (self.cell_px, self.cols, self.rows) = (c, cols, rows);
            self.recency.fill(NEVER);
        } else {
            for r in self.recency.iter_mut() {
                *r = r.saturating_sub(1);
            }
        }
    }

    /// Clears every mark (and the grid: [`DynamicCells::begin_frame`] sets it up again).
    pub fn clear(&mut self) {
        self.recency.fill(NEVER);
        self.marked = 0;
        (self.cols, self.rows) = (0, 0);
    }

    /// The cell size in use, pixels.
    pub fn cell_px(&self) -> usize {
        // 1 before the first frame, as a cell of no grid.
        self.cell_px.max(1)
    }

    fn cell(&self, p: &Point2) -> Option<(usize, usize)> {
        let [x, y] = p.to_f32();
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        // Non-negative and finite by the test above; saturating casts.
        let (cx, cy) = (
            (x as usize).checked_div(self.cell_px)?,
            (y as usize).checked_div(self.cell_px)?,
        );
        (cx < self.cols && cy < self.rows).then_some((cx, cy))
    }

    fn index(&self, p: &Point2) -> Option<usize> {
        self.cell(p).map(|(cx, cy)| cy * self.cols + cx)
    }

    /// Marks cell `i` this frame.
    fn mark_index(&mut self, i: usize) {
        if let Some(r) = self.recency.get_mut(i) {
            if *r != MARKED_NOW {
                self.marked += 1;
            }
            *r = MARKED_NOW;
        }
    }

    /// Marks the cell of `p` (nothing when `p` is outside the image).
    pub fn mark(&mut self, p: &Point2) {
        if let Some(i) = self.index(p) {
            self.mark_index(i);
        }
    }

    /// Whether the cell of `p`, or one within the dilation of it, was marked within the last
    /// `memory_frames` frames.
    pub fn contains(&self, p: &Point2) -> bool {
        let Some((cx, cy)) = self.cell(p) else {
            return false;
        };
        let d = usize::from(self.dilation);
        let (x0, y0) = (cx.saturating_sub(d), cy.saturating_sub(d));
        let (x1, y1) = ((cx + d).min(self.cols - 1), (cy + d).min(self.rows - 1));
        (y0..=y1).any(|y| {
            (x0..=x1).any(|x| {
                // Marked at most `memory_frames` (below MARKED_NOW) frames ago; NEVER never.
                self.recency
                    .get(y * self.cols + x)
                    .is_some_and(|&r| r >= MARKED_NOW - self.memory_frames)
            })
        })
    }

    /// Cells marked this frame.
    pub fn marked(&self) -> usize {
        self.marked
    }

    /// Marks the cells where at least `min_flagged` of the points at `pixels` are flagged and
    /// no fewer are flagged than not (`flagged[i]` for `pixels[i]`); returns how many cells it
    /// marked that were not marked before.
    pub fn mark_where_mostly(
        &mut self,
        pixels: &[Point2],
        flagged: &[bool],
        min_flagged: u8,
    ) -> usize {
        self.flagged.fill(0);
        self.unflagged.fill(0);
        for (p, &f) in pixels.iter().zip(flagged) {
            let Some(i) = self.index(p) else { continue };
            let counts = if f {
                &mut self.flagged
            } else {
                &mut self.unflagged
            };
            if let Some(c) = counts.get_mut(i) {
                *c = c.saturating_add(1);
            }
        }
        let before = self.marked;
        for i in 0..self.cols.saturating_mul(self.rows).min(MAX_DYNAMIC_CELLS) {
            let (Some(&f), Some(&u)) = (self.flagged.get(i), self.unflagged.get(i)) else {
                continue;
            };
            if f >= min_flagged.max(1) && f >= u {
                self.mark_index(i);
            }
        }
        self.marked - before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_marked_remembered_dilated_and_grown_to_fit() {
        let mut c = DynamicCells::new();
        c.begin_frame((640, 480), 32, 0, 0);
        assert_eq!(c.cell_px(), 32);
        c.mark(&Point2::from_f32(40.0, 70.0));
        c.mark(&Point2::from_f32(63.0, 95.0)); // the same cell (1, 2)
        assert_eq!(c.marked(), 1);
        assert!(c.contains(&Point2::from_f32(33.0, 64.0)));
        assert!(!c.contains(&Point2::from_f32(64.0, 64.0)));
        assert!(!c.contains(&Point2::from_f32(-1.0, 64.0)));
        c.mark(&Point2::from_f32(700.0, 10.0)); // outside
        assert_eq!(c.marked(), 1);
        // Next frame, memory 0: forgotten. Memory 2 keeps it two more frames; dilation 1
        // covers the neighbours.
        c.begin_frame((640, 480), 32, 0, 0);
        assert!(!c.contains(&Point2::from_f32(40.0, 70.0)));
        c.mark(&Point2::from_f32(40.0, 70.0));
        for frame in 1..=3 {
            c.begin_frame((640, 480), 32, 2, 1);
            let remembered = frame <= 2;
            assert_eq!(
                c.contains(&Point2::from_f32(40.0, 70.0)),
                remembered,
                "{frame}"
            );
            assert_eq!(
                c.contains(&Point2::from_f32(70.0, 100.0)),
                remembered,
                "{frame}"
            );
            assert!(!c.contains(&Point2::from_f32(100.0, 70.0)));
        }
        // Mostly flagged: cell (0, 0) has 2 of 3, cell (1, 0) 1 of 1 (under the minimum of 2),
        // cell (2, 0) 2 of 5.
        c.begin_frame((640, 480), 32, 0, 0);
        let p = |x: f32| Point2::from_f32(x, 5.0);
        let pts = [
            p(1.0),
            p(2.0),
            p(3.0),
            p(40.0),
            p(70.0),
            p(71.0),
            p(72.0),
            p(73.0),
            p(74.0),
        ];
        let flags = [true, true, false, true, true, true, false, false, false];
        assert_eq!(c.mark_where_mostly(&pts, &flags, 2), 1);
        assert!(c.contains(&p(10.0)) && !c.contains(&p(40.0)) && !c.contains(&p(70.0)));
        // 4096 x 4096 in 32-pixel cells would be 16384 cells: grown to 128 pixels, and a new
        // grid forgets every mark.
        c.begin_frame((4096, 4096), 32, 5, 0);
        assert_eq!(c.cell_px(), 128);
        assert!(!c.contains(&p(10.0)));
    }
}
