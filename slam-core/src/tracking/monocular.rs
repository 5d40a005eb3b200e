//! Monocular tracking: the same tracker without depth. Keyframe points get their positions
//! from triangulation instead of the depth image.
//!
//! - **Two-view initialisation** (ORB-SLAM's `Initializer`): the first frame's keypoints are
//!   tracked by flow, as candidate points (`PendingPoints`), until their median
//!   displacement reaches [`MonocularConfig::init_min_flow_px`]. Each frame after that fits a
//!   fundamental matrix and a homography by RANSAC and scores both with ORB-SLAM's
//!   chi-square scores (symmetric transfer error for `H`, epipolar distance both ways for
//!   `F`, at a pixel sigma of 1). When `S_H / (S_H + S_F)` exceeds
//!   [`MonocularConfig::homography_ratio`], the motion is a rotation, the scene a plane, or
//!   the camera still: the tracker waits ([`InitialisationWait::Homography`]), so no map is
//!   made from a motion that does not fix the structure. Otherwise the essential matrix gives
//!   the motion ([`recover_pose`]): the one of its four under which the most points
//!   triangulate in front of both cameras with at least
//!   [`TriangulationConfig::min_parallax_deg`] of parallax. It is taken only when at least
//!   [`MonocularConfig::init_min_points`] points pass, the motion is consistent with
//!   [`MonocularConfig::min_consistent_fraction`] of the matrix's inliers, and the next-best
//!   motion with fewer than [`MonocularConfig::max_ambiguity`] times as many. The scale is then set so that the
//!   points' median depth in the first camera is 1: a monocular map has no metric scale.
//! - **Tracking**: PnP on the points with a position, as with depth. The candidates detected
//!   at the newest keyframe are tracked beside them and triangulated, keyframe ray against
//!   current ray, as soon as they pass the [`TriangulationConfig`] checks; they then join the
//!   keyframe and the tracked points.
//! - **Keyframes**: a monocular keyframe keeps the points tracked into it, with their
//!   positions, described again where it sees them, and takes new candidates from its own
//!   keypoints away from those points ([`MonocularConfig::candidate_spacing_px`]).

use heapless::Vec;
use nalgebra::Matrix3;

use crate::features::brief::{describe_keypoint, keypoint_describable};
use crate::features::orientation::intensity_centroid_angle;
use crate::features::Keypoint;
use crate::geometry::camera::PinholeCamera;
use crate::geometry::essential::{essential_from_fundamental, recover_pose};
use crate::geometry::fundamental::{ransac_fundamental, Fundamental};
use crate::geometry::se3::Pose;
use crate::geometry::triangulate::{triangulate, TriangulationConfig, TriangulationFailure};
use crate::geometry::{ransac_homography, Homography, Point2, RansacConfig};
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::keyframe::{Keyframes, MapPoint};

/// The monocular mode's parameters, each with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct MonocularConfig {
    /// Track without depth (any depth given is ignored). Default false.
    pub enabled: bool,
    /// The checks a triangulated point must pass (default 1 degree of parallax, 2 px).
    pub triangulation: TriangulationConfig,
    /// Fewest triangulated points to initialise. Default 60.
    pub init_min_points: usize,
    /// Median displacement of the candidates since the first frame before an initialisation
    /// is tried, pixels. Default 10.
    pub init_min_flow_px: f32,
    /// Frames an initialisation may wait on one first frame before it starts again from the
    /// current frame. Default 40.
    pub init_max_frames: u32,
    /// `S_H / (S_H + S_F)` above which the homography explains the motion. Default 0.45
    /// (ORB-SLAM's).
    pub homography_ratio: f32,
    /// The next-best motion of the essential matrix may triangulate at most this fraction of
    /// the best one's points. Default 0.7 (ORB-SLAM's).
    pub max_ambiguity: f32,
    /// Fewest of the fundamental matrix's inliers the chosen motion must be consistent with
    /// (in front of both cameras, reprojected within the threshold). Default 0.9 (ORB-SLAM's):
    /// a matrix fitted to a rotation, or to noise, decomposes into motions that explain
    /// far fewer.
    pub min_consistent_fraction: f32,
    /// RANSAC on the fundamental matrix (Sampson distance; default 1.5 px, 200 samples).
    pub fundamental: RansacConfig,
    /// RANSAC on the homography (transfer error; default 3 px, 200 samples).
    pub homography: RansacConfig,
    /// A new candidate must be at least this far from every point a keyframe keeps, pixels.
    /// Default 8.
    pub candidate_spacing_px: f32,
}

impl Default for MonocularConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            triangulation: TriangulationConfig::default(),
            init_min_points: 60,
            init_min_flow_px: 10.0,
            init_max_frames: 40,
            homography_ratio: 0.45,
            max_ambiguity: 0.7,
            min_consistent_fraction: 0.9,
            fundamental: RansacConfig {
                threshold_px: 1.5,
                ..RansacConfig::default()
            },
            homography: RansacConfig::default(),
            candidate_spacing_px: 8.0,
        }
    }
}

/// Why a monocular initialisation has not happened yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum InitialisationWait {
    /// This frame became the first view: its keypoints are tracked from now on.
    FirstView,
    /// The candidates have not moved enough yet (a still camera).
    TooLittleFlow,
    /// The homography explains the motion better (a rotation, a plane or a still camera).
    Homography,
    /// RANSAC found no fundamental matrix, or its motion did not decompose.
    NoModel,
    /// Too few points triangulated with enough parallax.
    TooFewPoints,
    /// Two of the essential matrix's motions explain the points nearly equally well.
    Ambiguous,
    /// The best motion is consistent with too few of the fundamental matrix's inliers.
    Inconsistent,
    /// Too few candidates tracked, or the wait too long: the first view starts again.
    Restarted,
}

impl InitialisationWait {
    /// The reason's name, as printed in reports.
    pub const fn name(self) -> &'static str {
        match self {
            InitialisationWait::FirstView => "first view",
            InitialisationWait::TooLittleFlow => "too little flow",
            InitialisationWait::Homography => "homography explains the motion",
            InitialisationWait::NoModel => "no fundamental matrix",
            InitialisationWait::TooFewPoints => "too few points triangulated",
            InitialisationWait::Ambiguous => "ambiguous motion",
            InitialisationWait::Inconsistent => "motion inconsistent with the points",
            InitialisationWait::Restarted => "restarted",
        }
    }
}

/// A successful two-view initialisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TwoViewStart {
    /// The current camera in the first camera's frame (the world), scaled to a median depth
    /// of 1.
    pub camera_from_world: Pose,
    /// Points triangulated.
    pub points: usize,
}

/// Views candidates can be found in and triangulated from: the first view of the
/// initialisation and the recent keyframes. A candidate whose view is retired is dropped.
pub const MAX_CANDIDATE_VIEWS: usize = 8;

/// Candidate points: seen and described in one view (a keyframe, or the first view of an
/// initialisation), tracked by flow, without a position until triangulated against that view.
#[derive(Debug)]
pub(crate) struct PendingPoints<const N: usize> {
    /// How each looked in the view it was found in (`world` unused).
    points: Vec<MapPoint, N>,
    /// The view each was found in (an index into `views`).
    view_of: Vec<u8, N>,
    /// The views: frame and `camera_from_world`, oldest first.
    views: Vec<(u32, Pose), MAX_CANDIDATE_VIEWS>,
    /// Where each is now: `landmark` indexes `points`, `keyframe_px` is where the newest
    /// keyframe (or, while initialising, the first view) saw it.
    set: CorrespondenceSet<N>,
    /// Scratch for the RANSAC inlier masks and the points that triangulate.
    mask_f: Vec<bool, N>,
    mask_h: Vec<bool, N>,
    good: Vec<bool, N>,
}

impl<const N: usize> PendingPoints<N> {
    /// No candidates.
    pub const fn new() -> Self {
        Self {
            points: Vec::new(),
            view_of: Vec::new(),
            views: Vec::new(),
            set: CorrespondenceSet::new(),
            mask_f: Vec::new(),
            mask_h: Vec::new(),
            good: Vec::new(),
        }
    }

    /// Drops every candidate and view.
    pub fn clear(&mut self) {
        self.points.clear();
        self.view_of.clear();
        self.views.clear();
        self.set.clear();
    }

    /// Candidates tracked.
    pub fn len(&self) -> usize {
        self.set.len()
    }

    /// The frame of the oldest view (0 without one).
    pub fn first_frame(&self) -> u32 {
        self.views.first().map_or(0, |v| v.0)
    }

    /// Adds the `keypoints` of `frame`, seen from `camera_from_world`, as candidates, leaving
    /// out those nearer than `spacing_px` to any of `taken` or to a candidate, up to
    /// `capacity` candidates in all. The current frame becomes the candidates' keyframe
    /// (their keyframe pixels are their pixels now). When all views are held, the oldest
    /// view's candidates are dropped first.
    #[allow(clippy::too_many_arguments)]
    pub fn add<F: FrameAccess>(
        &mut self,
        keypoints: &[Keypoint],
        pyramid: &Pyramid<'_, F>,
        frame: u32,
        camera_from_world: Pose,
        taken: &[MapPoint],
        spacing_px: f32,
        capacity: usize,
    ) {
        if self.views.is_full() {
            self.retire_oldest_view();
        }
        self.compact();
        self.set.rebase_keyframe_pixels();
        let Ok(view) = u8::try_from(self.views.len()) else {
            return;
        };
        if self.views.push((frame, camera_from_world)).is_err() {
            return;
        }
        let spacing2 = spacing_px * spacing_px;
        for k in keypoints {
            if self.set.len() >= capacity {
                break;
            }
            let p = Point2::new(k.x, k.y);
            let near = |q: &Point2| q.distance_sq(&p) < spacing2;
            if taken.iter().any(|t| near(&t.pixel)) || self.set.current_pixels().iter().any(near) {
                continue;
            }
            let Some(descriptor) = keypoint_describable(pyramid, k)
                .then(|| describe_keypoint(pyramid, k))
                .flatten()
            else {
                continue;
            };
            let Ok(index) = u16::try_from(self.points.len()) else {
                break;
            };
            let point = MapPoint {
                world: [0.0; 3],
                pixel: p,
                angle: k.angle,
                level: k.level,
                descriptor,
                moving: false,
            };
            if self.points.is_full()
                || self.view_of.is_full()
                || !self.set.push(index, p, p, [0.0; 3])
            {
                break;
            }
            let _ = self.points.push(point);
            let _ = self.view_of.push(view);
        }
    }

    /// Drops the oldest view and its candidates.
    fn retire_oldest_view(&mut self) {
        if self.views.is_empty() {
            return;
        }
        self.views.remove(0);
        let (c, status) = self.set.columns_mut();
        for (&i, s) in c.landmark.iter().zip(status.iter_mut()) {
            *s = self.view_of.get(usize::from(i)).is_some_and(|&v| v > 0);
        }
        self.set.retain_passed();
        for v in self.view_of.iter_mut() {
            *v = v.saturating_sub(1);
        }
    }

    /// Renumbers the candidates still tracked `0..len` in set order, so that `points` and
    /// `view_of` hold only them (the set keeps its points in the order they were added, so
    /// each moves down or stays).
    fn compact(&mut self) {
        let mut kept = 0;
        for &i in self.set.landmarks() {
            let i = usize::from(i);
            if let (Some(&p), Some(&v)) = (self.points.get(i), self.view_of.get(i)) {
                if let (Some(dp), Some(dv)) =
                    (self.points.get_mut(kept), self.view_of.get_mut(kept))
                {
                    *dp = p;
                    *dv = v;
                    kept += 1;
                }
            }
        }
        self.points.truncate(kept);
        self.view_of.truncate(kept);
        self.set.renumber();
    }

    /// The correspondence set of the candidates, for the flow.
    pub fn set_mut(&mut self) -> &mut CorrespondenceSet<N> {
        &mut self.set
    }

    /// Each candidate's flow starts where it was in the previous frame.
    pub fn predict_in_place(&mut self) {
        let (_, previous, out) = self.set.prediction_io();
        for (o, p) in out.iter_mut().zip(previous) {
            *o = *p;
        }
    }

    /// The median displacement of the candidates since they were found, pixels.
    fn median_flow_px(&self) -> f32 {
        let mut d: Vec<f32, N> = Vec::new();
        for (a, b) in self
            .set
            .keyframe_pixels()
            .iter()
            .zip(self.set.current_pixels())
        {
            let _ = d.push(a.distance_sq(b));
        }
        d.sort_unstable_by(f32::total_cmp);
        d.get(d.len() / 2)
            .map_or(0.0, |&m| crate::arch::sqrt_f32(m))
    }

    /// Tries the two-view initialisation between the candidates' view and now. On success
    /// [`PendingPoints::initial_points`] gives the points that triangulated.
    pub fn initialise(
        &mut self,
        camera: &PinholeCamera,
        cfg: &MonocularConfig,
    ) -> Result<TwoViewStart, InitialisationWait> {
        if self.median_flow_px() < cfg.init_min_flow_px {
            return Err(InitialisationWait::TooLittleFlow);
        }
        let a = self.set.keyframe_pixels();
        let b = self.set.current_pixels();
        let n = a.len();
        self.mask_f.clear();
        self.mask_h.clear();
        self.good.clear();
        for _ in 0..n {
            let _ = self.mask_f.push(false);
            let _ = self.mask_h.push(false);
            let _ = self.good.push(false);
        }
        let f = ransac_fundamental(a, b, &cfg.fundamental, &mut self.mask_f)
            .ok()
            .flatten();
        let Some((f, _)) = f else {
            return Err(InitialisationWait::NoModel);
        };
        let h = ransac_homography(a, b, &cfg.homography, &mut self.mask_h)
            .ok()
            .flatten();
        let s_f = fundamental_score(&f, a, b);
        let s_h = h.map_or(0.0, |(h, _)| homography_score(&h, a, b));
        if s_h + s_f > 0.0 && s_h / (s_h + s_f) > cfg.homography_ratio {
            return Err(InitialisationWait::Homography);
        }
        let e = essential_from_fundamental(&f, camera);
        let r = recover_pose(
            &e,
            camera,
            a,
            b,
            &self.mask_f,
            &cfg.triangulation,
            &mut self.good,
        )
        .ok_or(InitialisationWait::NoModel)?;
        // The counts are below 2^24, so they convert to f32 exactly.
        if r.second_best as f32 > cfg.max_ambiguity * r.consistent as f32 {
            return Err(InitialisationWait::Ambiguous);
        }
        let inliers = self.mask_f.iter().filter(|&&m| m).count();
        if (r.consistent as f32) < cfg.min_consistent_fraction * inliers as f32 {
            return Err(InitialisationWait::Inconsistent);
        }
        if r.good < cfg.init_min_points {
            return Err(InitialisationWait::TooFewPoints);
        }
        // Triangulate again with the chosen motion, then scale to a median depth of 1.
        let mut depths: Vec<f32, N> = Vec::new();
        for (((&pa, &pb), g), &index) in a
            .iter()
            .zip(b)
            .zip(self.good.iter_mut())
            .zip(self.set.landmarks())
        {
            if !*g {
                continue;
            }
            let t = triangulate(
                camera,
                &Pose::IDENTITY,
                pa.to_f32(),
                &r.b_from_a,
                pb.to_f32(),
                &cfg.triangulation,
            );
            match (t, self.points.get_mut(usize::from(index))) {
                (Ok(t), Some(p)) => {
                    p.world = t.world;
                    let _ = depths.push(t.world[2]);
                }
                _ => *g = false,
            }
        }
        depths.sort_unstable_by(f32::total_cmp);
        let median = depths.get(depths.len() / 2).copied().unwrap_or(0.0);
        if depths.len() < cfg.init_min_points || !(median > 0.0 && median.is_finite()) {
            return Err(InitialisationWait::TooFewPoints);
        }
        let scale = 1.0 / median;
        for p in self.points.iter_mut() {
            p.world = p.world.map(|v| v * scale);
        }
        let mut camera_from_world = r.b_from_a;
        camera_from_world.translation *= scale;
        Ok(TwoViewStart {
            camera_from_world,
            points: depths.len(),
        })
    }

    /// After a successful [`PendingPoints::initialise`]: each point that triangulated, with
    /// its position (how the first view saw it otherwise) and its pixel now.
    pub fn initial_points(&self) -> impl Iterator<Item = (MapPoint, Point2)> + '_ {
        self.set
            .landmarks()
            .iter()
            .zip(self.set.current_pixels())
            .zip(self.good.iter())
            .filter(|(_, &g)| g)
            .filter_map(|((&i, &px), _)| Some((*self.points.get(usize::from(i))?, px)))
    }

    /// After a successful [`PendingPoints::initialise`]: drops the points that triangulated
    /// (they became the first keyframe's).
    pub fn drop_initial_points(&mut self) {
        let (_, status) = self.set.columns_mut();
        for (s, &g) in status.iter_mut().zip(self.good.iter()) {
            *s = !g;
        }
        self.set.retain_passed();
    }

    /// Triangulates each candidate between the view it was found in (the pose of that
    /// keyframe in `keyframes` when it is still held, for the back end may have moved it)
    /// and the current camera `camera_from_world`; each that passes joins `newest` (the
    /// newest keyframe, seen there at its keyframe pixel) and `set`. Candidates that fail
    /// for any reason but too little parallax are dropped. Returns how many joined.
    pub fn triangulate_into<const K: usize>(
        &mut self,
        camera: &PinholeCamera,
        camera_from_world: &Pose,
        cfg: &TriangulationConfig,
        keyframes: &mut Keyframes<N, K>,
        set: &mut CorrespondenceSet<N>,
    ) -> usize {
        let mut poses = [Pose::IDENTITY; MAX_CANDIDATE_VIEWS];
        for (p, &(frame, stored)) in poses.iter_mut().zip(self.views.iter()) {
            *p = keyframes
                .iter()
                .find(|k| k.frame == frame)
                .map_or(stored, |k| k.world_from_camera.inverse());
        }
        let Some(newest) = keyframes.newest_mut() else {
            return 0;
        };
        let mut joined = 0;
        let (c, status) = self.set.columns_mut();
        for (((&index, kpx), px), s) in c
            .landmark
            .iter()
            .zip(c.keyframe_px)
            .zip(c.current_px)
            .zip(status.iter_mut())
        {
            let i = usize::from(index);
            let (Some(seen), Some(birth)) = (
                self.points.get(i),
                self.view_of.get(i).and_then(|&v| poses.get(usize::from(v))),
            ) else {
                *s = false;
                continue;
            };
            let t = triangulate(
                camera,
                birth,
                seen.pixel.to_f32(),
                camera_from_world,
                px.to_f32(),
                cfg,
            );
            match t {
                Err(TriangulationFailure::LowParallax) => *s = true,
                Err(_) => *s = false,
                Ok(t) => {
                    *s = false;
                    let Ok(new_index) = u16::try_from(newest.points.len()) else {
                        continue;
                    };
                    let mut p = *seen;
                    p.world = t.world;
                    p.pixel = *kpx;
                    if newest.points.push(p).is_ok() && set.push(new_index, *kpx, *px, t.world) {
                        joined += 1;
                    }
                }
            }
        }
        self.set.retain_passed();
        joined
    }
}

/// A keyframe point of `pixel` as the current frame sees it: its angle and descriptor on
/// `level` of `pyramid`. `None` when the disc or the pattern does not fit there.
pub(crate) fn describe_at<F: FrameAccess>(
    pyramid: &Pyramid<'_, F>,
    pixel: Point2,
    level: u8,
    radius_px: usize,
    world: [f32; 3],
) -> Option<MapPoint> {
    let l = usize::from(level);
    let img = pyramid.level(l)?;
    let (x, y) = pyramid.level_pixel(l, pixel.x, pixel.y)?;
    let angle = intensity_centroid_angle(&img, x, y, radius_px)?;
    let k = Keypoint {
        x: pixel.x,
        y: pixel.y,
        angle,
        level,
        score: 0,
    };
    let descriptor = keypoint_describable(pyramid, &k)
        .then(|| describe_keypoint(pyramid, &k))
        .flatten()?;
    Some(MapPoint {
        world,
        pixel,
        angle,
        level,
        descriptor,
        moving: false,
    })
}

/// Chi-square at 95% with 1 and 2 degrees of freedom (ORB-SLAM's `th` and `thScore`).
const CHI2_1DOF: f32 = 3.841;
const CHI2_2DOF: f32 = 5.991;

/// ORB-SLAM's homography score: for each correspondence and each direction whose squared
/// transfer error (pixel sigma 1) is under the 2-dof chi-square bound, the bound minus the
/// error.
fn homography_score(h: &Homography, a: &[Point2], b: &[Point2]) -> f32 {
    let m = Matrix3::from_fn(|i, j| h.0[i][j]);
    let Some(inv) = m.try_inverse() else {
        return 0.0;
    };
    let hinv = Homography(core::array::from_fn(|i| {
        core::array::from_fn(|j| inv[(i, j)])
    }));
    let mut score = 0.0;
    for (pa, pb) in a.iter().zip(b) {
        let (xa, xb) = (pa.to_f32(), pb.to_f32());
        for (map, from, to) in [(h, xa, xb), (&hinv, xb, xa)] {
            if let Some((u, v)) = map.apply((from[0], from[1])) {
                let d = (u - to[0]) * (u - to[0]) + (v - to[1]) * (v - to[1]);
                if d < CHI2_2DOF {
                    score += CHI2_2DOF - d;
                }
            }
        }
    }
    score
}

/// ORB-SLAM's fundamental-matrix score: for each correspondence and each direction whose
/// squared epipolar distance is under the 1-dof bound, the 2-dof bound minus the distance
/// (so that both models are scored on the same scale).
fn fundamental_score(f: &Fundamental, a: &[Point2], b: &[Point2]) -> f32 {
    let ft = Fundamental(f.0.transpose());
    let mut score = 0.0;
    for (pa, pb) in a.iter().zip(b) {
        let (xa, xb) = (pa.to_f32(), pb.to_f32());
        for (m, from, to) in [(f, xa, xb), (&ft, xb, xa)] {
            if let Some(d) = m.epipolar_distance((from[0], from[1]), (to[0], to[1])) {
                let d2 = d * d;
                if d2 < CHI2_1DOF {
                    score += CHI2_2DOF - d2;
                }
            }
        }
    }
    score
}
