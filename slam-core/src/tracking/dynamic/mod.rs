//! Dynamic-point rejection, the stage between orientation culling and the pose: the points on
//! moving objects are found by geometry, as the Xi'an study does, and removed before PnP.
//!
//! Three stages run in turn over the frame's correspondence set, each removing points:
//!
//! 1. [`remove_by_prior`]: the optional external prior ([`DynamicPrior`]: a person detector's
//!    mask, a segmenter's) removes the points it marks as moving, and gives every point its
//!    probability as a first dynamic score.
//! 2. [`remove_by_voting`]: triangle side-length voting ([`voting`]) between the keyframe and
//!    this frame, in 3-D where the points have depth; its score becomes the point's dynamic
//!    score when higher than the prior's.
//! 3. [`remove_off_epipolar`]: RANSAC on the fundamental matrix with 8-point samples drawn
//!    one per cell of a 2 x 4 grid from the lowest-scored points ([`grid`]), then the
//!    epipolar filter ([`epipolar`]) on the point-to-line distance.
//!
//! What each stage did with each point is kept in [`DynamicState`]: the record of the last
//! frame ([`PointFate`]), and the image cells where moving points were found, in which a
//! keyframe made from this frame takes no keypoint ([`DynamicCells`]).

pub mod cells;
pub mod epipolar;
pub mod grid;
pub mod prior;
pub mod record;
pub mod voting;

use fixed::types::{U0F16, U0F8};
use heapless::Vec;

pub use cells::{DynamicCells, MAX_DYNAMIC_CELLS};
pub use grid::{GridCandidates, GridSamplingConfig, MAX_GRID_CELLS};
pub use prior::{DynamicPrior, MaskPrior, NoPrior};
pub use record::{Fate, PointFate};
pub use voting::{VotingConfig, VotingScratch, VotingSummary};

use crate::geometry::camera::PinholeCamera;
use crate::geometry::fundamental::ransac_fundamental_sampled;
use crate::geometry::RansacConfig;
use crate::image::DepthView;
use crate::tracking::correspondence::CorrespondenceSet;

/// Every parameter of the dynamic-point rejection, each with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct DynamicRejectionConfig {
    /// Run the rejection. Default true.
    pub enabled: bool,
    /// A point whose prior probability is at least this is removed, and no keyframe point is
    /// made there. Default 0.5 (128 bits).
    pub prior_threshold: U0F8,
    /// The triangle voting (default [`VotingConfig::default`]).
    pub voting: VotingConfig,
    /// The grid of the RANSAC samples (default 2 x 4, [`GridSamplingConfig::default`]).
    pub grid: GridSamplingConfig,
    /// RANSAC on the fundamental matrix: Sampson distance threshold 1 px, at most 200
    /// samples, confidence 0.99.
    pub ransac: RansacConfig,
    /// The epipolar filter's largest point-to-line distance, pixels; 0 turns the RANSAC and
    /// the filter off. Default 0 (off: `docs/decisions.md` has the measurement; 2 px was tried).
    pub epipolar_threshold_px: f32,
    /// Side of the image cells in which a keyframe takes no keypoint when this frame found a
    /// moving point there, pixels. Default 32.
    pub keyframe_cell_px: usize,
    /// Frames a cell stays marked after a moving point was found in it. Default 15.
    pub cell_memory_frames: u8,
    /// Neighbouring cells, in each direction, that a marked cell also keeps free of keyframe
    /// points. Default 1.
    pub cell_dilation: u8,
    /// A cell where at least this many of the points the pose rejected lie, and no fewer than
    /// it accepted, is marked too; 0 turns this off. Default 2.
    pub min_pose_outliers_per_cell: u8,
    /// The pose's outliers mark cells only on a frame where they are at least this share of
    /// the points given to the pose. Default 0 (every frame). Where nothing moves, a few
    /// outliers a frame (a median of 0.5-0.8% on room-static, 4.4-4.8% at the 99th percentile)
    /// still gather in a cell now and then and keep it out of the next keyframe; a moving
    /// object makes many (4.6-4.9% at the 90th percentile on room-walking, up to 17%).
    pub min_pose_outlier_share: U0F16,
}

impl Default for DynamicRejectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            prior_threshold: U0F8::from_bits(128),
            voting: VotingConfig::default(),
            grid: GridSamplingConfig::default(),
            ransac: RansacConfig {
                threshold_px: 1.0,
                max_iterations: 200,
                confidence: 0.99,
                seed: 1,
            },
            epipolar_threshold_px: 0.0,
            keyframe_cell_px: 32,
            cell_memory_frames: 15,
            cell_dilation: 1,
            min_pose_outliers_per_cell: 2,
            min_pose_outlier_share: U0F16::ZERO,
        }
    }
}

impl DynamicRejectionConfig {
    /// The settings for a tracker whose keyframes a local bundle adjustment refines, whose
    /// robust weights take the movers that reach a keyframe: a marked cell blocks only itself
    /// (`cell_dilation` 0) and the pose's outliers mark cells only on frames where they are at
    /// least 5% of the points (`min_pose_outlier_share`). With the back end, seeds 1-10, median
    /// (worst): room-walking 0.50 (0.88) cm against 0.63 (5.32) with the defaults, room-static
    /// 0.38 (0.62) against 0.36 (0.75) with the rejection off (`docs/decisions.md`).
    pub fn for_local_bundle_adjustment(self) -> Self {
        Self {
            cell_dilation: 0,
            min_pose_outlier_share: U0F16::saturating_from_num(0.05),
            ..self
        }
    }
}

/// What the RANSAC on the fundamental matrix found on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FundamentalSummary {
    /// Whether a model was fitted (otherwise the epipolar filter did not run).
    pub fitted: bool,
    /// Samples drawn.
    pub iterations: u32,
    /// Inliers of the model (Sampson distance).
    pub inliers: usize,
    /// Candidates the samples were drawn from.
    pub candidates: usize,
}

/// The rejection's buffers and what it did on the last frame, `N` points: the voting's
/// scratch, the RANSAC candidates, the per-point record and the marked cells.
#[derive(Debug)]
pub struct DynamicState<const N: usize> {
    voting: VotingScratch<N>,
    candidates: GridCandidates<N>,
    record: Vec<PointFate, N>,
    cells: DynamicCells,
}

impl<const N: usize> Default for DynamicState<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> DynamicState<N> {
    /// Empty state.
    pub const fn new() -> Self {
        Self {
            voting: VotingScratch::new(),
            candidates: GridCandidates::new(),
            record: Vec::new(),
            cells: DynamicCells::new(),
        }
    }

    /// Starts a frame over a `width x height` image: an empty record, the cells' marks one
    /// frame older.
    pub fn begin_frame(&mut self, width: usize, height: usize, cfg: &DynamicRejectionConfig) {
        self.record.clear();
        self.cells.begin_frame(
            (width, height),
            cfg.keyframe_cell_px,
            cfg.cell_memory_frames,
            cfg.cell_dilation,
        );
    }

    /// Forgets everything (a new tracker).
    pub fn clear(&mut self) {
        self.record.clear();
        self.cells.clear();
    }

    /// What the rejection did with each point of the last frame it ran on (the points
    /// removed by earlier stages are not in it).
    pub fn record(&self) -> &[PointFate] {
        &self.record
    }

    /// The cells where the recent frames found moving points.
    pub fn cells(&self) -> &DynamicCells {
        &self.cells
    }

    /// Marks the cell of `p` as seeing a moving object (a keypoint the prior marks, for
    /// example).
    pub fn mark(&mut self, p: &crate::geometry::Point2) {
        self.cells.mark(p);
    }

    /// Records the points of `set` whose status is cleared as removed by `fate` (and marks
    /// their cells when `fate` is a moving one), then drops them; returns how many are left.
    fn retire<const M: usize>(&mut self, set: &mut CorrespondenceSet<M>, fate: Fate) -> usize {
        let (c, scores, status) = set.columns_scores_mut();
        for (((&landmark, px), score), &s) in c
            .landmark
            .iter()
            .zip(c.current_px)
            .zip(scores.iter())
            .zip(status.iter())
        {
            if !s {
                // At most N points were given to the stage: the record holds them.
                let _ = self.record.push(PointFate {
                    landmark,
                    pixel: *px,
                    score: *score,
                    fate,
                });
                if fate.moving() {
                    self.cells.mark(px);
                }
            }
        }
        set.retain_passed()
    }

    /// Marks the cells where most of the points of `set` lie that the pose rejected (its
    /// status, after PnP: cleared for an outlier), as `cfg.min_pose_outliers_per_cell` says.
    pub fn mark_pose_outliers<const M: usize>(
        &mut self,
        set: &CorrespondenceSet<M>,
        cfg: &DynamicRejectionConfig,
    ) -> usize {
        if cfg.min_pose_outliers_per_cell == 0 {
            return 0;
        }
        // outliers / points < share, in integers (a share under 2^16).
        let status = set.status();
        let outliers = status.iter().filter(|&&s| !s).count();
        let share = usize::from(cfg.min_pose_outlier_share.to_bits());
        if outliers.saturating_mul(1 << 16) < share.saturating_mul(status.len()) {
            return 0;
        }
        let mut outlier: Vec<bool, M> = Vec::new();
        for &s in status {
            let _ = outlier.push(!s);
        }
        self.cells.mark_where_mostly(
            set.current_pixels(),
            &outlier,
            cfg.min_pose_outliers_per_cell,
        )
    }

    /// Records every point left in `set` as kept.
    pub fn keep_rest<const M: usize>(&mut self, set: &CorrespondenceSet<M>) {
        for ((&landmark, px), score) in set
            .landmarks()
            .iter()
            .zip(set.current_pixels())
            .zip(set.dynamic_scores())
        {
            let _ = self.record.push(PointFate {
                landmark,
                pixel: *px,
                score: *score,
                fate: Fate::Kept,
            });
        }
    }
}

/// Stage 1: gives each point of `set` its probability under `prior` as its dynamic score and
/// removes those at or above `cfg.prior_threshold`; returns how many are left.
pub fn remove_by_prior<const N: usize>(
    prior: &impl DynamicPrior,
    cfg: &DynamicRejectionConfig,
    state: &mut DynamicState<N>,
    set: &mut CorrespondenceSet<N>,
) -> usize {
    let (c, scores, status) = set.columns_scores_mut();
    for ((px, score), s) in c
        .current_px
        .iter()
        .zip(scores.iter_mut())
        .zip(status.iter_mut())
    {
        *score = prior.probability_at(px);
        *s = *score < cfg.prior_threshold;
    }
    state.retire(set, Fate::Prior)
}

/// Stage 2: the triangle voting ([`voting::vote`]) over the points of `set`, tracked from a
/// keyframe whose camera centre is `keyframe_centre`, with this frame's `depth`
/// back-projected through `camera` (depth within `depth_range_m`); a point's dynamic score
/// becomes the higher of its prior's and its vote's. Returns the voting's summary.
pub fn remove_by_voting<const N: usize>(
    cfg: &DynamicRejectionConfig,
    depth: Option<&DepthView<'_>>,
    camera: &PinholeCamera,
    keyframe_centre: [f32; 3],
    depth_range_m: (f32, f32),
    state: &mut DynamicState<N>,
    set: &mut CorrespondenceSet<N>,
) -> VotingSummary {
    let (c, scores, status) = set.columns_scores_mut();
    let input = voting::VotingInput {
        keyframe_px: c.keyframe_px,
        world: c.world,
        current_px: c.current_px,
        depth,
        camera,
        keyframe_centre,
        depth_range_m,
    };
    // The voting writes its own scores; the prior's are kept where higher.
    let mut prior_scores: Vec<U0F8, N> = Vec::new();
    for s in scores.iter() {
        let _ = prior_scores.push(*s);
    }
    status.fill(true);
    let summary = voting::vote(&input, &cfg.voting, &mut state.voting, scores, status);
    for (s, p) in scores.iter_mut().zip(prior_scores.iter()) {
        *s = (*s).max(*p);
    }
    state.retire(set, Fate::Voting);
    summary
}

/// Stage 3: RANSAC on the fundamental matrix between the keyframe pixels and the pixels now of
/// `set`, drawing each 8-point sample one per grid cell from the lowest-scored points
/// ([`GridCandidates`]) over a `size` image, then the epipolar filter at
/// `cfg.epipolar_threshold_px`. Nothing is removed when no model is fitted or the threshold is
/// 0.
pub fn remove_off_epipolar<const N: usize>(
    cfg: &DynamicRejectionConfig,
    size: (usize, usize),
    state: &mut DynamicState<N>,
    set: &mut CorrespondenceSet<N>,
) -> FundamentalSummary {
    let mut summary = FundamentalSummary::default();
    if cfg.epipolar_threshold_px <= 0.0 {
        return summary;
    }
    let (c, scores, status) = set.columns_scores_mut();
    state
        .candidates
        .build(c.current_px, c.predicted_px, scores, size, &cfg.grid);
    summary.candidates = state.candidates.len();
    let candidates = &state.candidates;
    let run = ransac_fundamental_sampled(
        c.keyframe_px,
        c.current_px,
        &cfg.ransac,
        |rng| candidates.sample(rng),
        |_, mask| candidates.inlier_ratio(mask),
        status,
    );
    match run {
        Ok(Some(r)) => {
            summary.fitted = true;
            summary.iterations = r.iterations;
            summary.inliers = r.inliers;
            status.fill(true);
            epipolar::epipolar_filter(
                &r.model,
                c.keyframe_px,
                c.current_px,
                cfg.epipolar_threshold_px,
                status,
            );
        }
        _ => status.fill(true),
    }
    state.retire(set, Fate::Epipolar);
    summary
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;

    /// 100 points on a 640x480 frame, 4 of them pose outliers in one 32-pixel cell: they mark
    /// it when the share gate is off or below 4%, and mark nothing when it asks for 5%.
    #[test]
    fn pose_outliers_mark_cells_only_past_the_share() {
        let marked = |share: f32| -> (usize, bool) {
            let mut set = CorrespondenceSet::<100>::new();
            for i in 0..100u16 {
                let (x, y) = if i < 4 {
                    (100.0 + f32::from(i), 100.0)
                } else {
                    (
                        f32::from(i % 20) * 32.0 + 8.0,
                        200.0 + f32::from(i / 20) * 32.0,
                    )
                };
                assert!(set.push(i, Point2::from_f32(x, y), Point2::from_f32(x, y), [0.0; 3]));
            }
            let (_, status) = set.columns_mut();
            for s in status.iter_mut().take(4) {
                *s = false;
            }
            let cfg = DynamicRejectionConfig {
                min_pose_outlier_share: U0F16::from_num(share),
                ..DynamicRejectionConfig::default()
            };
            let mut state = DynamicState::<100>::new();
            state.begin_frame(640, 480, &cfg);
            let n = state.mark_pose_outliers(&set, &cfg);
            (n, state.cells().contains(&Point2::from_f32(101.0, 100.0)))
        };
        let (n, hit) = marked(0.0);
        assert!(n >= 1 && hit, "gate off: {n} cells");
        let (n, hit) = marked(0.035);
        assert!(n >= 1 && hit, "share 3.5%: {n} cells");
        assert_eq!(marked(0.05), (0, false));
    }
}
