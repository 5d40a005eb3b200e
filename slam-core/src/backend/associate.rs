//! Association (ORB-SLAM's `SearchByProjection` into a new keyframe): the landmarks seen by
//! the map's most recent keyframes are projected into the new keyframe, and each takes the
//! keyframe point near its projection whose descriptor is nearest, when the point's depth
//! agrees with the projection, the descriptor is close enough and clearly nearer than the
//! second nearest. A point claimed by two landmarks goes to the nearer descriptor. The points
//! are searched by row (sorted once), so a landmark costs a binary search and the points of
//! a band of `2 r` rows.

use heapless::Vec;

use crate::geometry::camera::PinholeCamera;
use crate::map::keyframe_map::{KeyframeMap, NO_LANDMARK};
use crate::tracking::keyframe::Keyframe;

/// How landmarks find their points in a new keyframe.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct AssociationConfig {
    /// The landmarks of this many of the newest keyframes are searched. Default 10.
    pub search_keyframes: u32,
    /// Search radius around a projection at level 0, pixels; times `level_scale^level` at
    /// the landmark's level. Default 3.
    pub radius_px: f32,
    /// Scale between pyramid levels (1 / the pyramid's scale). Default 1/0.6.
    pub level_scale: f32,
    /// Largest Hamming distance of a match, of 256 bits. Default 50.
    pub max_distance: u32,
    /// The nearest distance must be below this fraction of the second nearest. Default 0.8.
    pub ratio: f32,
    /// A point's depth may differ from the projection's by this much, metres, ... Default 0.01.
    pub depth_tolerance_m: f32,
    /// ... plus this fraction of the depth. Default 0.01.
    pub depth_tolerance_fraction: f32,
}

impl Default for AssociationConfig {
    fn default() -> Self {
        Self {
            search_keyframes: 10,
            radius_px: 3.0,
            level_scale: 1.0 / 0.6,
            max_distance: 50,
            ratio: 0.8,
            depth_tolerance_m: 0.01,
            depth_tolerance_fraction: 0.01,
        }
    }
}

/// Scratch of the association for keyframes of `N` points.
#[derive(Debug)]
pub struct AssociationScratch<const N: usize> {
    /// Point indices sorted by row.
    order: Vec<u16, N>,
    /// Each point's depth in the keyframe, metres.
    depth: Vec<f32, N>,
    /// Each point's claim: (landmark slot, Hamming distance).
    claims: Vec<(u32, u16), N>,
}

impl<const N: usize> Default for AssociationScratch<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> AssociationScratch<N> {
    /// Empty scratch.
    pub const fn new() -> Self {
        Self {
            order: Vec::new(),
            depth: Vec::new(),
            claims: Vec::new(),
        }
    }

    /// The landmark each point of the last association took ([`NO_LANDMARK`]: none).
    pub fn claims(&self) -> impl ExactSizeIterator<Item = u32> + '_ {
        self.claims.iter().map(|c| c.0)
    }

    /// Each point's depth in its keyframe, metres, from the last association.
    pub fn depths(&self) -> &[f32] {
        &self.depth
    }
}

/// Most keyframes one association searches: the newest `search_keyframes` and the extra ones
/// together.
pub const MAX_ASSOCIATION_KEYFRAMES: usize = 32;

/// Associates the points of `keyframe` (not yet in `map`) with the landmarks of the map's
/// newest `cfg.search_keyframes` keyframes and of the keyframes `also` (a place in a loaded
/// map, say), into `scratch`; at most [`MAX_ASSOCIATION_KEYFRAMES`] in all. `size` is the
/// image's (width, height). Returns the points associated.
pub fn associate<const N: usize>(
    map: &mut KeyframeMap<'_>,
    keyframe: &Keyframe<N>,
    camera: &PinholeCamera,
    size: (usize, usize),
    cfg: &AssociationConfig,
    also: &[u32],
    scratch: &mut AssociationScratch<N>,
) -> usize {
    let camera_from_world = keyframe.world_from_camera.inverse();
    scratch.order.clear();
    scratch.depth.clear();
    scratch.claims.clear();
    for (i, mp) in keyframe.points.iter().enumerate() {
        let z = camera_from_world.transform_array(mp.world)[2];
        // The keyframe holds at most N <= u16::MAX points (checked by the tracker).
        let (Ok(i), true) = (u16::try_from(i), z.is_finite()) else {
            break;
        };
        let _ = scratch.order.push(i);
        let _ = scratch.depth.push(z);
        let _ = scratch.claims.push((NO_LANDMARK, u16::MAX));
    }
    let row = |i: &u16| {
        keyframe
            .points
            .get(usize::from(*i))
            .map_or(f32::INFINITY, |p| p.pixel.y.to_num::<f32>())
    };
    scratch
        .order
        .sort_unstable_by(|a, b| row(a).total_cmp(&row(b)));
    let Some(newest) = map.newest_id() else {
        return 0;
    };
    let (w, h) = (size.0 as f32, size.1 as f32);
    let stamp = map.next_mark();
    let mut searched: Vec<u32, MAX_ASSOCIATION_KEYFRAMES> = Vec::new();
    for back in 0..cfg.search_keyframes {
        let Some(id) = newest.checked_sub(back).filter(|&id| map.contains(id)) else {
            break;
        };
        if searched.push(id).is_err() {
            break;
        }
    }
    for &id in also {
        if map.contains(id) && !searched.contains(&id) && searched.push(id).is_err() {
            break;
        }
    }
    for &id in searched.iter() {
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for o in 0..n {
            let Some(slot) = map.observation(id, o).map(|o| o.landmark) else {
                continue;
            };
            if !map.mark_landmark(slot, stamp) {
                continue;
            }
            let Some(l) = map.landmark(slot).filter(|l| !l.rejected) else {
                continue;
            };
            let p = camera_from_world.transform_array(l.world);
            let Some([u, v]) = camera.project(p) else {
                continue;
            };
            if !(u >= 0.0 && v >= 0.0 && u < w && v < h) {
                continue;
            }
            let mut r = cfg.radius_px;
            for _ in 0..l.level {
                r *= cfg.level_scale;
            }
            let lo = scratch.order.partition_point(|i| row(i) < v - r);
            let tol = cfg.depth_tolerance_m + cfg.depth_tolerance_fraction * p[2];
            let (mut d1, mut d2, mut j1) = (u32::MAX, u32::MAX, None);
            for &j in scratch.order.get(lo..).unwrap_or(&[]) {
                let ji = usize::from(j);
                let Some(mp) = keyframe.points.get(ji) else {
                    continue;
                };
                let (x, y) = (mp.pixel.x.to_num::<f32>(), mp.pixel.y.to_num::<f32>());
                if y > v + r {
                    break;
                }
                let z = scratch.depth.get(ji).copied().unwrap_or(f32::NAN);
                let depth_agrees = (z - p[2]).abs() <= tol;
                if mp.moving || (x - u).abs() > r || !depth_agrees {
                    continue;
                }
                let d = l.descriptor.distance(&mp.descriptor);
                if d < d1 {
                    (d2, d1, j1) = (d1, d, Some(ji));
                } else if d < d2 {
                    d2 = d;
                }
            }
            let good = d1 <= cfg.max_distance && (d1 as f32) < cfg.ratio * d2 as f32;
            let Some(j) = j1.filter(|_| good) else {
                continue;
            };
            let d1 = u16::try_from(d1).unwrap_or(u16::MAX);
            if let Some(c) = scratch.claims.get_mut(j) {
                if d1 < c.1 {
                    *c = (slot, d1);
                }
            }
        }
    }
    scratch.claims.iter().filter(|c| c.0 != NO_LANDMARK).count()
}
