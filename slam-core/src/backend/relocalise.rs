//! Relocalisation in a loaded map: where a new run's first keyframe is in the world frame of a
//! map saved by an earlier run.
//!
//! ```text
//!   the new keyframe's points (descriptors, pixels)
//!     --> every map keyframe scored by descriptor votes: how many of up to
//!         `MAX_VOTING_POINTS` of the new keyframe's descriptors find a match (distance test)
//!         among the landmarks that keyframe sees; the best `candidates` kept
//!     --> each candidate verified as a loop is (loop_closing): the new keyframe's descriptors
//!         matched against the landmarks of the candidate and its covisible neighbours
//!         (distance and ratio tests), then PnP RANSAC of its pixels on their world points,
//!         which must keep `initial_inliers`
//!     --> when that gave fewer than `min_inliers`, a second matching guided by the pose (each
//!         point takes the nearest descriptor among the landmarks projected within
//!         `search_radius_px`, as ORB-SLAM's relocalisation searches by projection), then PnP
//!         RANSAC again from the pose
//!     --> the candidate with the most inliers, at least `min_inliers`: the new keyframe's
//!         pose in the map's world
//! ```
//!
//! There is no pose prior (the new run's own frame is unrelated to the map's), so the
//! candidates come from descriptors alone; the vote costs the map's observations times
//! `MAX_VOTING_POINTS` descriptor distances, once per attempt.

use heapless::Vec;

use crate::features::matcher::{best_match, MatchConfig};
use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::PnpConfig;
use crate::geometry::se3::Pose;
use crate::map::keyframe_map::{insert_ranked, KeyframeMap};
use crate::tracking::keyframe::MapPoint;

use super::loop_closing::{
    fill_pool, match_and_solve, match_by_projection, LoopScratch, MAX_LOOP_CANDIDATES,
    MAX_LOOP_NEIGHBOURS,
};

/// Most points of the new keyframe whose descriptors vote for the map's keyframes (spread
/// evenly over its points).
pub const MAX_VOTING_POINTS: usize = 64;

/// The relocalisation's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct RelocaliseConfig {
    /// Candidates verified, the best-voted first (at most [`MAX_LOOP_CANDIDATES`]). Default 3.
    pub candidates: usize,
    /// Covisible neighbours of a candidate whose landmarks join its verification (at most
    /// [`MAX_LOOP_NEIGHBOURS`]). Default 4.
    pub neighbours: usize,
    /// Largest Hamming distance of a descriptor match, of 256 bits (the vote's, both
    /// matchings'). Default 50.
    pub max_descriptor_distance: u32,
    /// The first matching's ratio test: the nearest distance below this fraction of the second
    /// nearest. Default 0.8.
    pub ratio: f32,
    /// PnP inliers of the first matching needed to go on to the guided one (at least 4).
    /// Default 12.
    pub initial_inliers: usize,
    /// Radius of the guided matching around each point, pixels. Default 8.
    pub search_radius_px: f32,
    /// PnP inliers of the guided matching needed to accept the pose (at least 4). Default 40,
    /// as a loop needs.
    pub min_inliers: usize,
    /// Both PnP RANSACs (their `min_inliers` set as above). Default [`PnpConfig::default`].
    pub pnp: PnpConfig,
}

impl Default for RelocaliseConfig {
    fn default() -> Self {
        Self {
            candidates: 3,
            neighbours: 4,
            max_descriptor_distance: 50,
            ratio: 0.8,
            initial_inliers: 12,
            search_radius_px: 8.0,
            min_inliers: 40,
            pnp: PnpConfig::default(),
        }
    }
}

/// What one relocalisation attempt did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapRelocaliseReport {
    /// Map keyframes scored by the descriptor vote.
    pub keyframes_scored: usize,
    /// Votes of the best-scored keyframe.
    pub best_votes: usize,
    /// Candidates verified.
    pub candidates_checked: usize,
    /// The map keyframe whose neighbourhood gave the pose.
    pub matched_keyframe: Option<u32>,
    /// Matches of the accepted candidate's guided matching (of the last matching when none
    /// was accepted).
    pub matches: usize,
    /// PnP inliers of the accepted candidate's guided matching (the most seen when none was).
    pub inliers: usize,
    /// The new keyframe's pose in the map's world, when one was found.
    pub world_from_camera: Option<Pose>,
}

/// Finds where the keyframe of `points` (seen by `camera`) is in `map`'s world (see the module
/// documentation), with at most `M` landmarks and matches per verification. Never fails: no
/// pose is a report without `world_from_camera`.
pub fn relocalise_in_map<const M: usize>(
    map: &mut KeyframeMap<'_>,
    points: &[MapPoint],
    camera: &PinholeCamera,
    cfg: &RelocaliseConfig,
    scratch: &mut LoopScratch<M>,
) -> MapRelocaliseReport {
    let mut report = MapRelocaliseReport::default();
    let (Some(oldest), Some(newest)) = (map.oldest_id(), map.newest_id()) else {
        return report;
    };
    if points.is_empty() {
        return report;
    }

    // 1. Candidates by descriptor votes.
    let step = points.len().div_ceil(MAX_VOTING_POINTS).max(1);
    let voters = points.iter().step_by(step).filter(|mp| !mp.moving);
    let mc = MatchConfig {
        max_distance: cfg.max_descriptor_distance,
        // The vote counts near descriptors; the ratio test is the verification's.
        ratio: f32::INFINITY,
    };
    let wanted = cfg.candidates.min(MAX_LOOP_CANDIDATES);
    let mut candidates: Vec<(u32, usize), MAX_LOOP_CANDIDATES> = Vec::new();
    for id in oldest..=newest {
        if map.keyframe(id).is_none() {
            continue;
        }
        report.keyframes_scored += 1;
        let votes = voters
            .clone()
            .filter(|mp| {
                let seen = map
                    .observations_of(id)
                    .filter_map(|o| map.landmark(o.landmark))
                    .map(|l| &l.descriptor);
                best_match(&mp.descriptor, seen, &mc).is_some()
            })
            .count();
        if votes > 0 {
            insert_ranked(&mut candidates, (id, votes), wanted, |a, b| a.1 > b.1);
        }
    }
    report.best_votes = candidates.first().map_or(0, |c| c.1);

    // 2. Verification of each candidate; the most inliers wins.
    let mut first = cfg.pnp;
    first.min_inliers = cfg.initial_inliers.max(4);
    let mut guided = cfg.pnp;
    guided.min_inliers = cfg.min_inliers.max(4);
    let ratio_test = MatchConfig {
        max_distance: cfg.max_descriptor_distance,
        ratio: cfg.ratio,
    };
    let query = || {
        // Points found on moving objects are not matched.
        points
            .iter()
            .enumerate()
            .filter(|(_, mp)| !mp.moving)
            .filter_map(|(i, mp)| {
                let id = u32::try_from(i).ok()?;
                Some((id, mp.descriptor, mp.pixel.to_f32()))
            })
    };
    let mut best: Option<(u32, usize, usize, Pose)> = None;
    for &(cand, _) in candidates.iter() {
        report.candidates_checked += 1;
        let mut neighbours: Vec<(u32, u16), MAX_LOOP_NEIGHBOURS> = Vec::new();
        map.covisible(cand, &mut neighbours);
        let mut sources: Vec<u32, { MAX_LOOP_NEIGHBOURS + 1 }> = Vec::new();
        let _ = sources.push(cand);
        for n in neighbours
            .iter()
            .take(cfg.neighbours.min(MAX_LOOP_NEIGHBOURS))
        {
            let _ = sources.push(n.0);
        }
        fill_pool(map, &sources, None, scratch);
        let initial = match_and_solve(query(), camera, &ratio_test, &first, scratch);
        report.matches = scratch.match_count();
        let Some((inliers, Some(pose))) = initial else {
            continue;
        };
        report.inliers = report.inliers.max(inliers);
        // Enough already: no guided matching (as ORB-SLAM's relocalisation).
        let solved = if inliers >= guided.min_inliers {
            initial
        } else {
            match_by_projection(
                query(),
                camera,
                &pose,
                cfg.search_radius_px,
                cfg.max_descriptor_distance,
                &guided,
                scratch,
            )
        };
        report.matches = scratch.match_count();
        let Some((inliers, Some(pose))) = solved else {
            continue;
        };
        report.inliers = report.inliers.max(inliers);
        if best.is_none_or(|b| inliers > b.1) {
            best = Some((cand, inliers, scratch.match_count(), pose));
        }
    }
    if let Some((cand, inliers, matches, pose)) = best {
        report.matched_keyframe = Some(cand);
        report.inliers = inliers;
        report.matches = matches;
        report.world_from_camera = Some(pose);
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::point::Point2;
    use crate::geometry::random::XorShift32;
    use crate::map::keyframe_map::{KeyframeRecord, Landmark, MapObservation, NewObservation};
    use fixed::types::{I4F12, U0F8};
    use nalgebra::{Matrix3, Rotation3, Vector3};
    use std::boxed::Box;
    use std::vec;
    use std::vec::Vec as StdVec;

    const CAMERA: PinholeCamera = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
    const KEYFRAMES: usize = 24;
    const POINTS: usize = 1500;

    fn descriptor(rng: &mut XorShift32) -> crate::features::brief::Descriptor {
        crate::features::brief::Descriptor(core::array::from_fn(|_| rng.next_u32()))
    }

    fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
    }

    /// A camera on a circle of radius 0.5 m at angle `theta`, looking outward.
    fn pose_at(theta: f32) -> Pose {
        let (s, c) = theta.sin_cos();
        let z = Vector3::new(c, s, 0.0);
        let y = Vector3::new(0.0, 0.0, -1.0);
        let x = y.cross(&z);
        Pose::new(
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])),
            Vector3::new(0.5 * c, 0.5 * s, 0.0),
        )
    }

    /// Points on a cylinder of radius 3 m, each with a descriptor; the map of keyframes
    /// around the circle (every 15 degrees), each observing what it sees as new landmarks
    /// (no association: every keyframe's landmarks are its own).
    fn scene(
        map: &mut KeyframeMap<'_>,
    ) -> (StdVec<[f32; 3]>, StdVec<crate::features::brief::Descriptor>) {
        let mut rng = XorShift32::new(7);
        let points: StdVec<[f32; 3]> = (0..POINTS)
            .map(|_| {
                let phi = uniform(&mut rng, 0.0, core::f32::consts::TAU);
                [
                    3.0 * phi.cos(),
                    3.0 * phi.sin(),
                    uniform(&mut rng, -1.0, 1.0),
                ]
            })
            .collect();
        let descriptors: StdVec<_> = (0..POINTS).map(|_| descriptor(&mut rng)).collect();
        for i in 0..KEYFRAMES {
            let pose = pose_at(i as f32 * core::f32::consts::TAU / KEYFRAMES as f32);
            let obs = visible(&pose, &points)
                .into_iter()
                .map(|(p, px, z)| NewObservation {
                    landmark: None,
                    world: points[p],
                    pixel: px,
                    depth_m: z,
                    level: 0,
                    descriptor: descriptors[p],
                    dynamic_probability: U0F8::ZERO,
                });
            let frame = u32::try_from(10 * i).unwrap();
            map.insert_keyframe(frame, pose, obs).unwrap();
        }
        (points, descriptors)
    }

    /// The points `world_from_camera` sees in a 640x480 image: index, pixel, depth.
    fn visible(world_from_camera: &Pose, points: &[[f32; 3]]) -> StdVec<(usize, [f32; 2], f32)> {
        let cfw = world_from_camera.inverse();
        points
            .iter()
            .enumerate()
            .filter_map(|(p, w)| {
                let c = cfw.transform_array(*w);
                let px = CAMERA.project(c)?;
                let inside =
                    c[2] > 0.1 && (0.0..640.0).contains(&px[0]) && (0.0..480.0).contains(&px[1]);
                inside.then_some((p, px, c[2]))
            })
            .collect()
    }

    /// The query keyframe's points at the true pose `truth`: every visible point with its
    /// descriptor (up to 12 bits flipped) and a 0.3 px pixel error, plus `outliers` points
    /// with random descriptors; their world positions in an unrelated frame (not used).
    fn query(
        truth: &Pose,
        points: &[[f32; 3]],
        descriptors: &[crate::features::brief::Descriptor],
        outliers: usize,
        seed: u32,
    ) -> StdVec<MapPoint> {
        let mut rng = XorShift32::new(seed);
        let mut out = StdVec::new();
        for (p, px, _) in visible(truth, points) {
            let mut d = descriptors[p];
            for _ in 0..rng.below(13) {
                let bit = rng.below(256) as usize;
                d.0[bit / 32] ^= 1 << (bit % 32);
            }
            let e = [uniform(&mut rng, -0.3, 0.3), uniform(&mut rng, -0.3, 0.3)];
            out.push(point([px[0] + e[0], px[1] + e[1]], d));
        }
        for _ in 0..outliers {
            let px = [uniform(&mut rng, 0.0, 640.0), uniform(&mut rng, 0.0, 480.0)];
            out.push(point(px, descriptor(&mut rng)));
        }
        out
    }

    /// A query point at `pixel` with `descriptor` (its world position unused).
    fn point(pixel: [f32; 2], descriptor: crate::features::brief::Descriptor) -> MapPoint {
        MapPoint {
            world: [0.0; 3],
            pixel: Point2::from_f32(pixel[0], pixel[1]),
            angle: I4F12::ZERO,
            level: 0,
            descriptor,
            moving: false,
        }
    }

    /// [`relocalise_in_map`] with the default configuration.
    fn locate<const M: usize>(
        map: &mut KeyframeMap<'_>,
        query: &[MapPoint],
        scratch: &mut LoopScratch<M>,
    ) -> MapRelocaliseReport {
        relocalise_in_map(map, query, &CAMERA, &RelocaliseConfig::default(), scratch)
    }

    struct Storage {
        k: StdVec<KeyframeRecord>,
        l: StdVec<Landmark>,
        o: StdVec<MapObservation>,
    }

    fn storage() -> Storage {
        Storage {
            k: vec![KeyframeRecord::EMPTY; 32],
            l: vec![Landmark::EMPTY; 16384],
            o: vec![MapObservation::EMPTY; 16384],
        }
    }

    #[test]
    fn finds_the_pose_between_two_keyframes_in_the_maps_world() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let (points, descriptors) = scene(&mut map);
        let mut scratch: Box<LoopScratch<2048>> = Box::default();
        // Half-way between keyframes 7 and 8, 5 cm off the circle.
        let step = core::f32::consts::TAU / KEYFRAMES as f32;
        let mut truth = pose_at(7.5 * step);
        truth.translation += Vector3::new(0.0, 0.0, 0.05);
        let q = query(&truth, &points, &descriptors, 150, 3);
        let r = locate(&mut map, &q, &mut scratch);
        let pose = r.world_from_camera.expect("relocalised");
        let dt = (pose.translation - truth.translation).norm();
        let dr = pose.inverse().compose(&truth).angle().to_degrees();
        assert!(matches!(r.matched_keyframe, Some(7 | 8)), "{r:?}");
        assert!(r.inliers >= 100, "{r:?}");
        assert!(dt < 0.003 && dr < 0.1, "off by {dt} m, {dr} deg: {r:?}");
        assert_eq!(r.keyframes_scored, KEYFRAMES);
    }

    #[test]
    fn unknown_descriptors_give_no_pose() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let (points, _) = scene(&mut map);
        let mut rng = XorShift32::new(11);
        let other: StdVec<_> = (0..POINTS).map(|_| descriptor(&mut rng)).collect();
        let mut scratch: Box<LoopScratch<2048>> = Box::default();
        let q = query(&pose_at(1.0), &points, &other, 100, 5);
        let r = locate(&mut map, &q, &mut scratch);
        assert_eq!(r.world_from_camera, None, "{r:?}");
        assert_eq!(r.matched_keyframe, None);
    }

    #[test]
    fn points_on_moving_objects_are_not_matched() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let (points, descriptors) = scene(&mut map);
        let mut scratch: Box<LoopScratch<2048>> = Box::default();
        let mut q = query(&pose_at(2.0), &points, &descriptors, 0, 9);
        for mp in q.iter_mut() {
            mp.moving = true;
        }
        let r = locate(&mut map, &q, &mut scratch);
        assert_eq!(r.world_from_camera, None, "{r:?}");
        assert_eq!(r.best_votes, 0);
    }

    #[test]
    fn an_empty_map_or_query_gives_an_empty_report() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let mut scratch: Box<LoopScratch<64>> = Box::default();
        let r = locate(&mut map, &[], &mut scratch);
        assert_eq!(r, MapRelocaliseReport::default());
        scene(&mut map);
        let r = locate(&mut map, &[], &mut scratch);
        assert_eq!(r, MapRelocaliseReport::default());
    }
}
