//! The correspondence set: the points being tracked, each from the keyframe that saw it to
//! where it is in the current frame.
//!
//! The set is started on a keyframe's points when the keyframe is made, and carried from
//! frame to frame. Every stage of an ordinary frame works on it in turn: the prediction writes
//! each point's predicted pixel, the flow its current pixel, and each stage after that clears
//! the status of the points it rejects; [`CorrespondenceSet::retain_passed`] then drops them,
//! so that after a stage the set holds exactly the points that passed it, in their original
//! order. The columns are stored side by side (one array each), so that a stage hands the
//! geometry contiguous slices without copying.

use fixed::types::U0F8;
use heapless::Vec;

use crate::flow::TrackedPoint;
use crate::geometry::Point2;

/// The points being tracked, with capacity `N` (the keyframe's point capacity).
#[derive(Debug)]
pub struct CorrespondenceSet<const N: usize> {
    /// Index of each point in its keyframe's point list.
    landmark: Vec<u16, N>,
    /// Where the keyframe saw it, level-0 pixels.
    keyframe_px: Vec<Point2, N>,
    /// Its 3-D position in the world, metres.
    world: Vec<[f32; 3], N>,
    /// Where it is: in the previous frame until the flow has run, then in this frame.
    current_px: Vec<Point2, N>,
    /// Where the motion model predicts it in this frame (the flow's starting guess).
    predicted_px: Vec<Point2, N>,
    /// The status: whether the point has passed every stage of this frame so far.
    passed: Vec<bool, N>,
    /// Its dynamic score this frame (the prior's or the triangle voting's, 255 bits = surely
    /// moving; 0 until the dynamic-point rejection has run).
    dynamic: Vec<U0F8, N>,
    /// The flow's result for every point given to it, before any was dropped, from the last
    /// frame that ran the flow.
    flow: Vec<TrackedPoint, N>,
}

impl<const N: usize> Default for CorrespondenceSet<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> CorrespondenceSet<N> {
    /// An empty set.
    pub const fn new() -> Self {
        Self {
            landmark: Vec::new(),
            keyframe_px: Vec::new(),
            world: Vec::new(),
            current_px: Vec::new(),
            predicted_px: Vec::new(),
            passed: Vec::new(),
            dynamic: Vec::new(),
            flow: Vec::new(),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.landmark.len()
    }

    /// True when no point is tracked.
    pub fn is_empty(&self) -> bool {
        self.landmark.is_empty()
    }

    /// Drops every point (tracking was lost, or a keyframe starts the set anew). The flow
    /// results of the last frame that ran the flow stay.
    pub fn clear(&mut self) {
        self.landmark.clear();
        self.keyframe_px.clear();
        self.world.clear();
        self.current_px.clear();
        self.predicted_px.clear();
        self.passed.clear();
        self.dynamic.clear();
    }

    /// Adds a point with index `landmark` in its keyframe, seen at `keyframe_px` there and at
    /// `current_px` now, at world position `world`. Returns false, adding nothing, when the
    /// set is full.
    pub(crate) fn push(
        &mut self,
        landmark: u16,
        keyframe_px: Point2,
        current_px: Point2,
        world: [f32; 3],
    ) -> bool {
        if self.landmark.is_full() {
            return false;
        }
        // Every column has capacity N and the same length, so none of these can fail.
        let _ = self.landmark.push(landmark);
        let _ = self.keyframe_px.push(keyframe_px);
        let _ = self.world.push(world);
        let _ = self.current_px.push(current_px);
        let _ = self.predicted_px.push(current_px);
        let _ = self.passed.push(true);
        let _ = self.dynamic.push(U0F8::ZERO);
        true
    }

    /// Sets each point's world position to that of its keyframe point in `points` (after the
    /// back end moved the keyframe's points); points without one keep theirs.
    pub(crate) fn refresh_world(&mut self, points: &[crate::tracking::keyframe::MapPoint]) {
        for (w, &i) in self.world.iter_mut().zip(self.landmark.iter()) {
            if let Some(mp) = points.get(usize::from(i)) {
                *w = mp.world;
            }
        }
    }

    /// Index of each point in its keyframe.
    pub fn landmarks(&self) -> &[u16] {
        &self.landmark
    }

    /// Where the keyframe saw each point, level-0 pixels.
    pub fn keyframe_pixels(&self) -> &[Point2] {
        &self.keyframe_px
    }

    /// The world position of each point, metres.
    pub fn world_points(&self) -> &[[f32; 3]] {
        &self.world
    }

    /// Where each point is (in the previous frame before the flow, in this frame after it).
    pub fn current_pixels(&self) -> &[Point2] {
        &self.current_px
    }

    /// Where the motion model predicted each point in this frame.
    pub fn predicted_pixels(&self) -> &[Point2] {
        &self.predicted_px
    }

    /// The status of each point: whether it has passed the stages of this frame so far.
    pub fn status(&self) -> &[bool] {
        &self.passed
    }

    /// The dynamic score of each point this frame (255 bits = surely moving), from the
    /// dynamic-point rejection (0 before it has run, or when it is off).
    pub fn dynamic_scores(&self) -> &[U0F8] {
        &self.dynamic
    }

    /// The flow's result for every point given to it in the last frame that ran the flow, in
    /// that order (the points it lost too).
    pub fn flow_results(&self) -> &[TrackedPoint] {
        &self.flow
    }

    /// The prediction's inputs (world points, where each point was) and its output.
    pub(crate) fn prediction_io(&mut self) -> (&[[f32; 3]], &[Point2], &mut [Point2]) {
        (&self.world, &self.current_px, &mut self.predicted_px)
    }

    /// The flow's inputs (where each point was, where it is predicted) and its output buffer,
    /// one result per point.
    pub(crate) fn flow_io(&mut self) -> (&[Point2], &[Point2], &mut [TrackedPoint]) {
        self.flow.clear();
        for p in self.current_px.iter() {
            // At most N points, each with one result: the capacity suffices.
            let _ = self.flow.push(TrackedPoint {
                position: *p,
                status: crate::flow::TrackStatus::OutOfImage,
            });
        }
        (&self.current_px, &self.predicted_px, &mut self.flow)
    }

    /// Numbers the points `0..len` in their order (after the caller compacted what the
    /// indices point to the same way).
    pub(crate) fn renumber(&mut self) {
        for (k, l) in self.landmark.iter_mut().enumerate() {
            // At most N <= u16::MAX points.
            *l = u16::try_from(k).unwrap_or(u16::MAX);
        }
    }

    /// Makes each point's current pixel its keyframe pixel (the current frame became the
    /// keyframe the points are now seen from).
    pub(crate) fn rebase_keyframe_pixels(&mut self) {
        for (k, c) in self.keyframe_px.iter_mut().zip(self.current_px.iter()) {
            *k = *c;
        }
    }

    /// Takes the flow's results: each point's current pixel becomes where the flow put it,
    /// and its status whether the flow tracked it.
    pub(crate) fn accept_flow(&mut self) {
        for ((c, s), t) in self
            .current_px
            .iter_mut()
            .zip(self.passed.iter_mut())
            .zip(self.flow.iter())
        {
            *c = t.position;
            *s = t.status == crate::flow::TrackStatus::Tracked;
        }
    }

    /// The columns a stage reads, with the statuses it writes.
    pub(crate) fn columns_mut(&mut self) -> (Columns<'_>, &mut [bool]) {
        let (columns, _, status) = self.columns_scores_mut();
        (columns, status)
    }

    /// The columns a stage reads, with the statuses and the dynamic scores it writes.
    pub(crate) fn columns_scores_mut(&mut self) -> (Columns<'_>, &mut [U0F8], &mut [bool]) {
        (
            Columns {
                landmark: &self.landmark,
                keyframe_px: &self.keyframe_px,
                world: &self.world,
                current_px: &self.current_px,
                predicted_px: &self.predicted_px,
            },
            &mut self.dynamic,
            &mut self.passed,
        )
    }

    /// Drops the points whose status was cleared, keeping the order of the others; returns how
    /// many are left.
    pub fn retain_passed(&mut self) -> usize {
        let mut kept = 0;
        for i in 0..self.passed.len() {
            if self.passed.get(i).copied().unwrap_or(false) {
                if kept != i {
                    move_row(&mut self.landmark, i, kept);
                    move_row(&mut self.keyframe_px, i, kept);
                    move_row(&mut self.world, i, kept);
                    move_row(&mut self.current_px, i, kept);
                    move_row(&mut self.predicted_px, i, kept);
                    move_row(&mut self.passed, i, kept);
                    move_row(&mut self.dynamic, i, kept);
                }
                kept += 1;
            }
        }
        self.landmark.truncate(kept);
        self.keyframe_px.truncate(kept);
        self.world.truncate(kept);
        self.current_px.truncate(kept);
        self.predicted_px.truncate(kept);
        self.passed.truncate(kept);
        self.dynamic.truncate(kept);
        kept
    }
}

/// The read-only columns of a [`CorrespondenceSet`], as one stage sees them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Columns<'a> {
    /// Index of each point in its keyframe.
    pub landmark: &'a [u16],
    /// Where the keyframe saw each point.
    pub keyframe_px: &'a [Point2],
    /// World positions.
    pub world: &'a [[f32; 3]],
    /// Where each point is now.
    pub current_px: &'a [Point2],
    /// Where the motion model predicted each point.
    pub predicted_px: &'a [Point2],
}

/// Copies element `from` of `v` to `to` (`to < from`; both in range by the caller's loop).
fn move_row<T: Copy, const N: usize>(v: &mut Vec<T, N>, from: usize, to: usize) {
    if let Some(x) = v.get(from).copied() {
        if let Some(slot) = v.get_mut(to) {
            *slot = x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fixed::types::I16F16;

    fn px(x: i32) -> Point2 {
        Point2::new(I16F16::from_num(x), I16F16::ZERO)
    }

    #[test]
    fn retain_keeps_order_and_columns_together() {
        let mut s = CorrespondenceSet::<8>::new();
        for i in 0..6u16 {
            assert!(s.push(i, px(i32::from(i)), px(0), [f32::from(i), 0.0, 1.0]));
        }
        {
            let (_, status) = s.columns_mut();
            status[1] = false;
            status[4] = false;
        }
        assert_eq!(s.retain_passed(), 4);
        assert_eq!(s.landmarks(), &[0, 2, 3, 5]);
        assert_eq!(s.keyframe_pixels(), &[px(0), px(2), px(3), px(5)]);
        assert_eq!(s.world_points()[3], [5.0, 0.0, 1.0]);
        assert_eq!(s.status(), &[true; 4]);
        // Full: the ninth point is refused, not a panic.
        let mut full = CorrespondenceSet::<2>::new();
        assert!(full.push(0, px(0), px(0), [0.0; 3]) && full.push(1, px(1), px(1), [0.0; 3]));
        assert!(!full.push(2, px(2), px(2), [0.0; 3]));
        assert_eq!(full.len(), 2);
    }
}
