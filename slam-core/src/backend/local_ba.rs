//! Local bundle adjustment of the newest keyframe's window (ORB-SLAM's `LocalBundleAdjustment`):
//! the newest keyframe and its most covisible keyframes are optimised with the landmarks they
//! share with another keyframe; the other keyframes that see those landmarks, the most
//! covisible first, are held fixed and anchor the gauge. Landmarks seen by one keyframe only
//! add no constraint and are left out of the problem; they move rigidly with their keyframe.
//!
//! After the solve, each observation's final weight is recorded in its landmark's credibility
//! history (the AGH study's Eq. 8), observations weighted below
//! [`WindowConfig::detach_below`] leave their landmark (and become landmarks of their own),
//! and with the credibility weights a landmark whose mean over at least
//! [`WindowConfig::commit_records`] records stays below [`WindowConfig::commit_threshold`] is
//! rejected from the map.

use heapless::Vec;

use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::map::keyframe_map::{insert_ranked, KeyframeMap, NO_LANDMARK};
use crate::optim::bundle::{
    BundleConfig, BundleReport, LocalBundle, Observation as BundleObservation, Weights,
};

/// Most keyframes a window (optimised and fixed) can name.
pub const MAX_WINDOW_KEYFRAMES: usize = 32;

/// Which keyframes a local bundle adjustment optimises and holds, and what it does with
/// the weights.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct WindowConfig {
    /// Keyframes optimised: the newest and its most covisible. Default 3.
    pub keyframes: usize,
    /// Keyframes held fixed at most: the most covisible others that see the window's
    /// landmarks. Default 10.
    pub fixed_keyframes: usize,
    /// An observation whose final weight is below this leaves its landmark. Default 0.4
    /// (Huber's weight at 2.5 times its threshold).
    pub detach_below: f32,
    /// Credibility records a landmark needs before the commit rule judges it (Eq. 8's
    /// `T`). Default 12.
    pub commit_records: usize,
    /// Mean credibility a landmark needs to stay (Eq. 8). Default 0.82.
    pub commit_threshold: f32,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            keyframes: 3,
            fixed_keyframes: 10,
            detach_below: 0.4,
            commit_records: 12,
            commit_threshold: 0.82,
        }
    }
}

/// What one local bundle adjustment did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LocalBaReport {
    /// Keyframes optimised.
    pub window: usize,
    /// Keyframes held fixed.
    pub fixed: usize,
    /// Landmarks in the problem.
    pub landmarks: usize,
    /// Landmarks left out for want of capacity.
    pub landmarks_left_out: usize,
    /// Observations left out for want of capacity.
    pub observations_left_out: usize,
    /// Observations detached from their landmark.
    pub detached: usize,
    /// Landmarks rejected by the commit rule.
    pub rejected: usize,
    /// The solver's report (`None` when there was nothing to optimise).
    pub bundle: Option<BundleReport>,
}

/// The problem's scratch: which map keyframe each problem pose is, and which keyframe point
/// each problem observation is.
#[derive(Debug)]
pub struct WindowScratch<const O: usize> {
    poses: Vec<(u32, bool), MAX_WINDOW_KEYFRAMES>,
    observations: Vec<(u32, u16), O>,
    landmarks: Vec<u32, O>,
}

impl<const O: usize> Default for WindowScratch<O> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const O: usize> WindowScratch<O> {
    /// Empty scratch.
    pub const fn new() -> Self {
        Self {
            poses: Vec::new(),
            observations: Vec::new(),
            landmarks: Vec::new(),
        }
    }

    /// The map keyframes of the last problem with whether each was optimised (true) or
    /// held fixed.
    pub fn keyframes(&self) -> &[(u32, bool)] {
        &self.poses
    }
}

/// Runs a local bundle adjustment of the window of `map`'s newest keyframe, in `bundle`,
/// and writes the result back into the map.
pub fn local_bundle_adjustment<const P: usize, const L: usize, const O: usize>(
    map: &mut KeyframeMap<'_>,
    camera: &PinholeCamera,
    window_cfg: &WindowConfig,
    bundle_cfg: &BundleConfig,
    bundle: &mut LocalBundle<P, L, O>,
    scratch: &mut WindowScratch<O>,
) -> LocalBaReport {
    let mut report = LocalBaReport::default();
    bundle.clear();
    scratch.poses.clear();
    scratch.observations.clear();
    scratch.landmarks.clear();
    let Some(newest) = map.newest_id() else {
        return report;
    };
    // The window: the newest and its most covisible keyframes.
    let mut cov: Vec<(u32, u16), MAX_WINDOW_KEYFRAMES> = Vec::new();
    map.covisible(newest, &mut cov);
    let n_window = window_cfg.keyframes.clamp(1, P.min(MAX_WINDOW_KEYFRAMES));
    let _ = scratch.poses.push((newest, true));
    for &(id, _) in cov.iter().take(n_window - 1) {
        let _ = scratch.poses.push((id, true));
    }
    // The landmarks the window sees that another keyframe sees too.
    let stamp = map.next_mark();
    for w in 0..scratch.poses.len() {
        let Some(&(id, _)) = scratch.poses.get(w) else {
            break;
        };
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for o in 0..n {
            let Some(slot) = map.observation(id, o).map(|o| o.landmark) else {
                continue;
            };
            let Some(l) = map.landmark(slot) else {
                continue;
            };
            if l.observations < 2 || l.rejected || map.is_marked(slot, stamp) {
                continue;
            }
            let world = l.world;
            map.mark_landmark(slot, stamp);
            match bundle.add_point(world) {
                Some(j) if scratch.landmarks.push(slot).is_ok() => {
                    map.set_scratch(slot, u32::try_from(j).unwrap_or(u32::MAX));
                }
                _ => {
                    report.landmarks_left_out += 1;
                    map.set_scratch(slot, u32::MAX);
                }
            }
        }
    }
    report.landmarks = scratch.landmarks.len();
    if scratch.landmarks.is_empty() {
        return report;
    }
    // The fixed keyframes: the others that see those landmarks, most first.
    let mut fixed: Vec<(u32, u16), MAX_WINDOW_KEYFRAMES> = Vec::new();
    let n_fixed = window_cfg
        .fixed_keyframes
        .min(P.saturating_sub(scratch.poses.len()))
        .min(MAX_WINDOW_KEYFRAMES - scratch.poses.len());
    let ids: Vec<u32, MAX_WINDOW_KEYFRAMES> = scratch.poses.iter().map(|p| p.0).collect();
    if n_fixed > 0 {
        let mut ranked: Vec<(u32, u16), MAX_WINDOW_KEYFRAMES> = Vec::new();
        let (first, count) = (map.oldest_id().unwrap_or(0), map.len());
        for i in 0..count {
            let id = first.wrapping_add(u32::try_from(i).unwrap_or(u32::MAX));
            if ids.contains(&id) {
                continue;
            }
            let shared = map
                .observations_of(id)
                .filter(|o| {
                    map.scratch_if_marked(o.landmark, stamp)
                        .is_some_and(|j| j != u32::MAX)
                })
                .count();
            if shared > 0 {
                let item = (id, u16::try_from(shared).unwrap_or(u16::MAX));
                insert_ranked(&mut ranked, item, MAX_WINDOW_KEYFRAMES, |a, b| a.1 > b.1);
            }
        }
        for &r in ranked.iter().take(n_fixed) {
            let _ = fixed.push(r);
        }
    }
    // Without a fixed keyframe the oldest of the window anchors the gauge.
    let anchor_in_window = fixed.is_empty();
    let oldest_in_window = scratch.poses.iter().map(|p| p.0).min().unwrap_or(newest);
    for p in scratch.poses.iter_mut() {
        if anchor_in_window && p.0 == oldest_in_window {
            p.1 = false;
        }
    }
    for &(id, _) in fixed.iter() {
        let _ = scratch.poses.push((id, false));
    }
    for &(id, optimised) in scratch.poses.iter() {
        let pose = map
            .keyframe(id)
            .map_or(Pose::IDENTITY, |k| k.world_from_camera);
        if bundle.add_pose(pose, !optimised).is_none() {
            break;
        }
    }
    // Every observation of a problem landmark by a problem keyframe.
    for (pi, &(id, _)) in scratch.poses.iter().enumerate() {
        let Ok(pose) = u16::try_from(pi) else {
            break;
        };
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for o in 0..n {
            let Some(obs) = map.observation(id, o).copied() else {
                continue;
            };
            let Some(j) = map
                .scratch_if_marked(obs.landmark, stamp)
                .filter(|&j| j != u32::MAX)
                .and_then(|j| u16::try_from(j).ok())
            else {
                continue;
            };
            let bo = BundleObservation {
                pose,
                point: j,
                pixel: obs.pixel,
                depth_m: (obs.depth_m > 0.0).then_some(obs.depth_m),
                level: obs.level,
                dynamic_probability: obs.dynamic_probability.to_num::<f32>(),
            };
            let point = u16::try_from(o).unwrap_or(u16::MAX);
            if scratch.observations.is_full() || !bundle.add_observation(bo) {
                report.observations_left_out += 1;
                continue;
            }
            let _ = scratch.observations.push((id, point));
        }
    }
    report.window = scratch.poses.iter().filter(|p| p.1).count();
    report.fixed = scratch.poses.len() - report.window;
    if report.window == 0 {
        return report;
    }
    let solved = bundle.solve(camera, bundle_cfg);
    report.bundle = Some(solved);
    write_back(
        map,
        camera,
        window_cfg,
        bundle_cfg,
        bundle,
        scratch,
        &mut report,
    );
    report
}

/// Writes the solved poses and landmarks into the map, moves the single-observation
/// landmarks of the optimised keyframes with them, records the weights and detaches the
/// outliers.
fn write_back<const P: usize, const L: usize, const O: usize>(
    map: &mut KeyframeMap<'_>,
    camera: &PinholeCamera,
    window_cfg: &WindowConfig,
    bundle_cfg: &BundleConfig,
    bundle: &LocalBundle<P, L, O>,
    scratch: &WindowScratch<O>,
    report: &mut LocalBaReport,
) {
    for (pi, &(id, optimised)) in scratch.poses.iter().enumerate() {
        if !optimised {
            continue;
        }
        let (Some(new), Some(old)) = (
            bundle.pose(pi).filter(|p| p.is_finite()),
            map.keyframe(id).map(|k| k.world_from_camera),
        ) else {
            continue;
        };
        let delta = new.compose(&old.inverse());
        map.set_pose(id, new);
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for o in 0..n {
            let Some(slot) = map.observation(id, o).map(|o| o.landmark) else {
                continue;
            };
            if let Some(l) = map.landmark_mut(slot) {
                if l.observations == 1 {
                    l.world = delta.transform_array(l.world);
                }
            }
        }
    }
    for (j, &slot) in scratch.landmarks.iter().enumerate() {
        if let (Some(w), Some(l)) = (bundle.point(j), map.landmark_mut(slot)) {
            if w.iter().all(|v| v.is_finite()) {
                l.world = w;
            }
        }
    }
    let credibility = matches!(bundle_cfg.weights, Weights::Credibility(_));
    for (k, &(id, point)) in scratch.observations.iter().enumerate() {
        let Some(weight) = bundle.observation_weight(k) else {
            continue;
        };
        let Some(obs) = map.observation(id, usize::from(point)).copied() else {
            continue;
        };
        if obs.landmark == NO_LANDMARK {
            continue;
        }
        if let Some(l) = map.landmark_mut(obs.landmark) {
            l.credibility.record(weight);
        }
        if weight < window_cfg.detach_below {
            let world = map.keyframe(id).map(|kf| {
                kf.world_from_camera
                    .transform_array(camera.unproject(obs.pixel, obs.depth_m))
            });
            if let Some(w) = world {
                if map.detach(id, usize::from(point), w) {
                    report.detached += 1;
                }
            }
        }
        if credibility {
            let judged = map.landmark(obs.landmark).is_some_and(|l| {
                l.credibility.len() >= window_cfg.commit_records
                    && l.credibility.mean() < window_cfg.commit_threshold
            });
            if judged && map.reject(obs.landmark) {
                report.rejected += 1;
            }
        }
    }
}
