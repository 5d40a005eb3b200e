//! Loop closure over the keyframe map, run after the local bundle adjustment of a new
//! keyframe.
//!
//! ```text
//!   newest keyframe (the query)
//!     --> candidates: keyframes at least `min_separation_keyframes` and
//!         `min_separation_frames` older, whose pose is within
//!         `max_distance_m` and `max_angle_deg` of the query's (the drift is small against
//!         these radii), that share no landmark with it, the nearest `candidates`
//!     --> verification: the query's landmark descriptors matched (distance and ratio tests)
//!         against the landmarks of the candidate and its covisible old neighbours, then PnP
//!         RANSAC of the query's pixels on the old landmarks' world points: a loop with at
//!         least `min_inliers` inliers
//!     --> correction: a pose graph of the newest `V` keyframes (odometry edges between
//!         consecutive keyframes, covisibility edges, the loop edge), the candidate and the
//!         keyframes older than it fixed; every keyframe moves to its vertex, every landmark
//!         with its reference keyframe, and the matched inlier landmarks of the query are fused
//!         into the old ones
//!     --> no search for `cooldown_keyframes` keyframes
//! ```
//!
//! Candidates are only taken from the keyframes the pose graph holds (the newest `V`), so that
//! the loop edge always has both ends. The descriptor search is brute force: the query's
//! observations times at most `M` old landmarks, once per candidate.

use heapless::Vec;

use crate::features::brief::Descriptor;
use crate::features::matcher::{best_match, MatchConfig};
use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::{solve_pnp_ransac, PnpConfig};
use crate::geometry::point::Point2;
use crate::geometry::se3::Pose;
use crate::map::keyframe_map::{insert_ranked, KeyframeMap, NO_LANDMARK};
use crate::optim::pose_graph::{Edge, PoseGraph, PoseGraphConfig, PoseGraphReport};

/// Most candidates verified per query ([`LoopConfig::candidates`] is clamped to it).
pub const MAX_LOOP_CANDIDATES: usize = 8;

/// Most covisible neighbours of a candidate whose landmarks join its verification
/// ([`LoopConfig::neighbours`] is clamped to it).
pub const MAX_LOOP_NEIGHBOURS: usize = 8;

/// Most covisibility edges a keyframe adds to the pose graph (its most covisible).
pub const MAX_COVISIBILITY_EDGES_PER_KEYFRAME: usize = 8;

/// The loop closure's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct LoopConfig {
    /// A candidate's id is at most the query's minus this. Default 30 keyframes.
    pub min_separation_keyframes: u32,
    /// A candidate was made at least this many tracker frames before the query. Default 300
    /// (10 s at 30 frames/s, the gap `slam eval --loops` asks of a revisit): a return within
    /// seconds is the local bundle adjustment's to join. On corridor-fast seed 2 (300
    /// frames, 128 keyframes) a closure 2.6 s back raised ATE from 2.81 to 7.28 cm.
    pub min_separation_frames: u32,
    /// A candidate's position is within this of the query's, metres. Default 1.0.
    pub max_distance_m: f32,
    /// A candidate's orientation is within this of the query's, degrees. Default 40.
    pub max_angle_deg: f32,
    /// Candidates verified, the nearest first (at most [`MAX_LOOP_CANDIDATES`]). Default 3.
    pub candidates: usize,
    /// Covisible neighbours of a candidate (also old enough) whose landmarks join its
    /// verification (at most [`MAX_LOOP_NEIGHBOURS`]). Default 4.
    pub neighbours: usize,
    /// Largest Hamming distance of a descriptor match, of 256 bits. Default 50.
    pub max_descriptor_distance: u32,
    /// The nearest descriptor distance must be below this fraction of the second nearest.
    /// Default 0.8.
    pub ratio: f32,
    /// PnP RANSAC inliers needed to accept a loop (at least 4). Default 40.
    pub min_inliers: usize,
    /// After a closure, no search until the query is this many keyframes newer. Default 10.
    pub cooldown_keyframes: u32,
    /// Information of each translation component of an odometry edge, 1/m^2. Default 1e4
    /// (1 cm).
    pub odometry_translation_weight: f32,
    /// Information of each rotation component of an odometry edge, 1/rad^2. Default 1e4
    /// (0.01 rad).
    pub odometry_rotation_weight: f32,
    /// Information of each translation component of a covisibility edge, 1/m^2. Default 1e4.
    pub covisibility_translation_weight: f32,
    /// Information of each rotation component of a covisibility edge, 1/rad^2. Default 1e4.
    pub covisibility_rotation_weight: f32,
    /// Information of each translation component of the loop edge, 1/m^2. Default 1e6
    /// (1 mm): a hundred times the odometry's, so that the query lands on its PnP pose in the
    /// old map (where the tracker goes on) and the chain takes up the drift.
    pub loop_translation_weight: f32,
    /// Information of each rotation component of the loop edge, 1/rad^2. Default 1e6
    /// (1 mrad).
    pub loop_rotation_weight: f32,
    /// Two non-consecutive keyframes sharing at least this many landmarks get a covisibility
    /// edge. Default 30.
    pub min_covisible_for_edge: u16,
    /// The verification's PnP RANSAC (its `min_inliers` is raised to
    /// [`LoopConfig::min_inliers`]). Default [`PnpConfig::default`].
    pub pnp: PnpConfig,
    /// The pose graph's solver. Default [`PoseGraphConfig::default`].
    pub pose_graph: PoseGraphConfig,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            min_separation_keyframes: 30,
            min_separation_frames: 300,
            max_distance_m: 1.0,
            max_angle_deg: 40.0,
            candidates: 3,
            neighbours: 4,
            max_descriptor_distance: 50,
            ratio: 0.8,
            min_inliers: 40,
            cooldown_keyframes: 10,
            odometry_translation_weight: 1e4,
            odometry_rotation_weight: 1e4,
            covisibility_translation_weight: 1e4,
            covisibility_rotation_weight: 1e4,
            loop_translation_weight: 1e6,
            loop_rotation_weight: 1e6,
            min_covisible_for_edge: 30,
            pnp: PnpConfig::default(),
            pose_graph: PoseGraphConfig::default(),
        }
    }
}

/// What the loop closure keeps between calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LoopState {
    /// The query keyframe of the last closure.
    pub last_closure: Option<u32>,
    /// Searches run (calls not held back by the cooldown and with a query).
    pub searches: u32,
    /// Loops closed.
    pub closures: u32,
}

impl LoopState {
    /// No closure yet.
    pub const fn new() -> Self {
        Self {
            last_closure: None,
            searches: 0,
            closures: 0,
        }
    }
}

/// What one call of [`close_loop`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LoopReport {
    /// The query keyframe (the map's newest), when there is one.
    pub query: Option<u32>,
    /// True when the cooldown held the search back.
    pub cooldown: bool,
    /// Candidates found by pose (before verification).
    pub candidates_found: usize,
    /// Candidates verified.
    pub candidates_checked: usize,
    /// The accepted candidate.
    pub matched_keyframe: Option<u32>,
    /// Descriptor matches of the accepted candidate (or of the last one checked).
    pub matches: usize,
    /// PnP inliers of the accepted candidate (or the most of those checked).
    pub inliers: usize,
    /// True when the map was corrected.
    pub corrected: bool,
    /// Keyframes moved by the correction.
    pub keyframes_moved: usize,
    /// Landmarks moved with their reference keyframe.
    pub landmarks_moved: usize,
    /// Query landmarks fused into old ones.
    pub landmarks_fused: usize,
    /// How far the query keyframe moved, metres.
    pub correction_translation_m: f32,
    /// How far the query keyframe turned, degrees.
    pub correction_rotation_deg: f32,
    /// The pose graph's optimisation, when one ran.
    pub pose_graph: Option<PoseGraphReport>,
}

/// A descriptor match of a query observation with an old landmark.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LoopMatch {
    /// The query's landmark.
    query_landmark: u32,
    /// The old landmark.
    old_landmark: u32,
}

/// An old landmark the query's descriptors are matched against.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PoolEntry {
    slot: u32,
    descriptor: Descriptor,
    world: [f32; 3],
    taken: bool,
    /// Where a pose projects it ([`match_by_projection`]; `None` behind the camera).
    projected: Option<[f32; 2]>,
}

/// Scratch of [`close_loop`]: at most `M` old landmarks per verification and `M` matches.
#[derive(Debug)]
pub struct LoopScratch<const M: usize> {
    pool: Vec<PoolEntry, M>,
    matches: Vec<LoopMatch, M>,
    world: Vec<[f32; 3], M>,
    pixels: Vec<Point2, M>,
    inliers: Vec<bool, M>,
}

impl<const M: usize> Default for LoopScratch<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const M: usize> LoopScratch<M> {
    /// Empty scratch.
    pub const fn new() -> Self {
        Self {
            pool: Vec::new(),
            matches: Vec::new(),
            world: Vec::new(),
            pixels: Vec::new(),
            inliers: Vec::new(),
        }
    }

    /// Matches of the last verification.
    pub fn match_count(&self) -> usize {
        self.matches.len()
    }

    /// Old landmarks searched by the last verification.
    pub fn pool_len(&self) -> usize {
        self.pool.len()
    }
}

/// The translation distance (m) and rotation angle (rad) between two poses.
fn pose_gap(a: &Pose, b: &Pose) -> (f32, f32) {
    let d = (a.translation - b.translation).norm();
    let r = a.inverse().compose(b).angle();
    (d, r)
}

/// The loop closure with the map's newest keyframe as the query (see the module
/// documentation): finds, verifies and corrects a loop, or does nothing. `graph` holds the
/// newest `V` keyframes with at most `E` edges (`E >= V`: the `V - 1` odometry edges and the
/// loop edge come first, the covisibility edges take the rest); `scratch` at most `M` old
/// landmarks and `M` matches per verification. Never fails: a full buffer only limits the
/// search, and a graph that cannot hold the loop leaves the map as it was. The cooldown is
/// set only by a correction.
pub fn close_loop<const V: usize, const E: usize, const M: usize>(
    map: &mut KeyframeMap<'_>,
    camera: &PinholeCamera,
    cfg: &LoopConfig,
    state: &mut LoopState,
    graph: &mut PoseGraph<V, E>,
    scratch: &mut LoopScratch<M>,
) -> LoopReport {
    let mut report = LoopReport::default();
    let Some(query) = map.newest_id() else {
        return report;
    };
    report.query = Some(query);
    if let Some(last) = state.last_closure {
        if query >= last && query - last < cfg.cooldown_keyframes {
            report.cooldown = true;
            return report;
        }
    }
    state.searches = state.searches.saturating_add(1);
    let (Some(oldest), Some((query_pose, query_frame))) = (
        map.oldest_id(),
        map.newest().map(|k| (k.world_from_camera, k.frame)),
    ) else {
        return report;
    };
    let Some(latest_candidate) = query.checked_sub(cfg.min_separation_keyframes) else {
        return report;
    };
    // The pose graph's window: the newest V keyframes.
    let window = u32::try_from(V).unwrap_or(u32::MAX);
    let start = oldest.max(query.saturating_sub(window.saturating_sub(1)));
    if V == 0 || latest_candidate < start {
        return report;
    }

    // 1. Candidates by pose that share no landmark with the query.
    let max_angle = cfg.max_angle_deg.to_radians();
    let (stamp, marks) = map.mark_landmarks_of(query);
    let mut candidates: Vec<(u32, f32), MAX_LOOP_CANDIDATES> = Vec::new();
    let wanted = cfg.candidates.min(MAX_LOOP_CANDIDATES);
    for id in start..=latest_candidate {
        let Some(k) = map.keyframe(id) else {
            continue;
        };
        if query_frame.saturating_sub(k.frame) < cfg.min_separation_frames {
            continue;
        }
        let (d, r) = pose_gap(&k.world_from_camera, &query_pose);
        if !(d <= cfg.max_distance_m && r <= max_angle) {
            continue;
        }
        let shares = marks > 0
            && map
                .observations_of(id)
                .any(|o| map.is_marked(o.landmark, stamp));
        if shares {
            continue;
        }
        report.candidates_found += 1;
        // Nearest first.
        insert_ranked(&mut candidates, (id, d), wanted, |a, b| a.1 < b.1);
    }

    // 2. Verification.
    let mut pnp = cfg.pnp;
    pnp.min_inliers = cfg.min_inliers.max(4);
    let mut accepted: Option<(u32, Pose)> = None;
    for &(cand, _) in candidates.iter() {
        report.candidates_checked += 1;
        let Some((inliers, measured)) = verify(
            map,
            camera,
            cfg,
            &pnp,
            query,
            cand,
            latest_candidate,
            scratch,
        ) else {
            report.matches = scratch.matches.len();
            continue;
        };
        report.matches = scratch.matches.len();
        report.inliers = report.inliers.max(inliers);
        let Some(measured) = measured else {
            continue;
        };
        // The measured pose must be as near as the candidates were sought.
        let (d, r) = pose_gap(&measured, &query_pose);
        if d <= cfg.max_distance_m && r <= max_angle {
            report.inliers = inliers;
            accepted = Some((cand, measured));
            break;
        }
    }
    let Some((cand, measured)) = accepted else {
        return report;
    };
    report.matched_keyframe = Some(cand);

    // 3. Correction.
    let Some(pg) = build_graph(map, cfg, graph, start, query, cand, &measured) else {
        return report;
    };
    report.pose_graph = Some(pg);
    let improved = pg.final_cost.is_finite() && pg.final_cost < pg.initial_cost;
    if !improved {
        return report;
    }
    // Landmarks first (they need the keyframes' old poses), then the keyframes.
    for slot in 0..map.landmark_capacity() {
        let Ok(slot) = u32::try_from(slot) else {
            break;
        };
        let Some(reference) = map.landmark(slot).map(|l| l.reference_keyframe) else {
            continue;
        };
        let Some(delta) = vertex_delta(map, graph, start, reference) else {
            continue;
        };
        if let Some(l) = map.landmark_mut(slot) {
            l.world = delta.transform_array(l.world);
            report.landmarks_moved += 1;
        }
    }
    for id in start..=query {
        let Some(i) = usize::try_from(id - start).ok() else {
            continue;
        };
        if graph.is_fixed(i) {
            continue;
        }
        if let Some(p) = graph.vertex(i) {
            if id == query {
                let (d, r) = pose_gap(&p, &query_pose);
                report.correction_translation_m = d;
                report.correction_rotation_deg = r.to_degrees();
            }
            report.keyframes_moved += usize::from(map.set_pose(id, p));
        }
    }
    report.corrected = true;

    // 4. Fusion of the matched inliers.
    for (m, &inlier) in scratch.matches.iter().zip(scratch.inliers.iter()) {
        if inlier && map.fuse(m.old_landmark, m.query_landmark) > 0 {
            report.landmarks_fused += 1;
        }
    }
    state.last_closure = Some(query);
    state.closures = state.closures.saturating_add(1);
    report
}

/// `T_new * T_old^-1` of keyframe `id`'s vertex when it is a free vertex of the graph.
fn vertex_delta<const V: usize, const E: usize>(
    map: &KeyframeMap<'_>,
    graph: &PoseGraph<V, E>,
    start: u32,
    id: u32,
) -> Option<Pose> {
    let i = usize::try_from(id.checked_sub(start)?).ok()?;
    if graph.is_fixed(i) {
        return None;
    }
    let new = graph.vertex(i)?;
    let old = map.keyframe(id)?.world_from_camera;
    Some(new.compose(&old.inverse()))
}

/// Matches the query's landmarks against those of `cand` and its old covisible neighbours and
/// solves the query's pose on them: the inliers and the measured `world_from_camera`, or
/// `None` when too few matches were found or PnP failed.
#[allow(clippy::too_many_arguments)]
fn verify<const M: usize>(
    map: &mut KeyframeMap<'_>,
    camera: &PinholeCamera,
    cfg: &LoopConfig,
    pnp: &PnpConfig,
    query: u32,
    cand: u32,
    latest_candidate: u32,
    scratch: &mut LoopScratch<M>,
) -> Option<(usize, Option<Pose>)> {
    let mut neighbours: Vec<(u32, u16), MAX_LOOP_NEIGHBOURS> = Vec::new();
    map.covisible(cand, &mut neighbours);
    // The query's landmarks are marked (after `covisible`, which takes its own stamp) and
    // left out of the pool.
    let (query_stamp, _) = map.mark_landmarks_of(query);
    let wanted = cfg.neighbours.min(MAX_LOOP_NEIGHBOURS);
    let others = neighbours
        .iter()
        .map(|n| n.0)
        .filter(|&id| id <= latest_candidate)
        .take(wanted);
    let mut sources: Vec<u32, { MAX_LOOP_NEIGHBOURS + 1 }> = Vec::new();
    let _ = sources.push(cand);
    for id in others {
        let _ = sources.push(id);
    }
    fill_pool(map, &sources, Some(query_stamp), scratch);
    let n_query = map
        .keyframe(query)
        .map_or(0, |k| usize::from(k.observations));
    let map = &*map;
    let points = (0..n_query).filter_map(|i| {
        let o = map.observation(query, i)?;
        let d = map.landmark(o.landmark)?.descriptor;
        Some((o.landmark, d, o.pixel))
    });
    let mc = MatchConfig {
        max_distance: cfg.max_descriptor_distance,
        ratio: cfg.ratio,
    };
    match_and_solve(points, camera, &mc, pnp, scratch)
}

/// Fills the scratch's pool with the landmarks seen by the keyframes `sources`, each once,
/// leaving out those marked with `exclude` (a stamp of [`KeyframeMap::mark_landmarks_of`]);
/// clears the matches. Stops when the pool is full.
pub(crate) fn fill_pool<const M: usize>(
    map: &mut KeyframeMap<'_>,
    sources: &[u32],
    exclude: Option<u32>,
    scratch: &mut LoopScratch<M>,
) {
    scratch.pool.clear();
    scratch.matches.clear();
    scratch.world.clear();
    scratch.pixels.clear();
    scratch.inliers.clear();
    let pool_stamp = map.next_mark();
    'fill: for &id in sources {
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for i in 0..n {
            let lm = map.observation(id, i).map_or(NO_LANDMARK, |o| o.landmark);
            // Excluded, or already in (the pool's stamp).
            let excluded = exclude.is_some_and(|stamp| map.is_marked(lm, stamp));
            if excluded || !map.mark_landmark(lm, pool_stamp) {
                continue;
            }
            let Some(l) = map.landmark(lm) else {
                continue;
            };
            let entry = PoolEntry {
                slot: lm,
                descriptor: l.descriptor,
                world: l.world,
                taken: false,
                projected: None,
            };
            if scratch.pool.push(entry).is_err() {
                break 'fill;
            }
        }
    }
}

/// Matches each query point `(id, descriptor, pixel)` with the pool (`mc`'s distance and
/// ratio tests, each pool landmark taken once) and solves the query camera's pose on the
/// matches by PnP RANSAC: the inliers and the measured `world_from_camera`, or `None` when
/// fewer than `pnp.min_inliers` matches were found or PnP failed. The matches keep `id` as
/// their query landmark.
pub(crate) fn match_and_solve<const M: usize>(
    points: impl Iterator<Item = (u32, Descriptor, [f32; 2])>,
    camera: &PinholeCamera,
    mc: &MatchConfig,
    pnp: &PnpConfig,
    scratch: &mut LoopScratch<M>,
) -> Option<(usize, Option<Pose>)> {
    clear_matches(scratch);
    for (id, d, pixel) in points {
        let Some(j) = best_match(&d, scratch.pool.iter().map(|p| &p.descriptor), mc) else {
            continue;
        };
        let Some(p) = scratch.pool.get_mut(j) else {
            continue;
        };
        if p.taken {
            continue;
        }
        p.taken = true;
        let m = LoopMatch {
            query_landmark: id,
            old_landmark: p.slot,
        };
        let world = p.world;
        if scratch.matches.push(m).is_err() {
            break;
        }
        let _ = scratch.world.push(world);
        let _ = scratch.pixels.push(Point2::from_f32(pixel[0], pixel[1]));
        let _ = scratch.inliers.push(false);
    }
    solve_matches(camera, None, pnp, scratch)
}

/// Matches again, guided by a pose: each query point `(id, descriptor, pixel)` takes the pool
/// landmark, not yet taken, that `world_from_camera` projects within `radius_px` of it and
/// whose descriptor is nearest within `max_distance` (ORB-SLAM's search by projection); then
/// PnP RANSAC from that pose. As [`match_and_solve`] otherwise.
pub(crate) fn match_by_projection<const M: usize>(
    points: impl Iterator<Item = (u32, Descriptor, [f32; 2])>,
    camera: &PinholeCamera,
    world_from_camera: &Pose,
    radius_px: f32,
    max_distance: u32,
    pnp: &PnpConfig,
    scratch: &mut LoopScratch<M>,
) -> Option<(usize, Option<Pose>)> {
    clear_matches(scratch);
    let camera_from_world = world_from_camera.inverse();
    for p in scratch.pool.iter_mut() {
        p.projected = camera.project(camera_from_world.transform_array(p.world));
        p.taken = false;
    }
    let r2 = radius_px * radius_px;
    for (id, d, pixel) in points {
        let mut best: Option<(usize, u32)> = None;
        for (j, p) in scratch.pool.iter().enumerate() {
            let Some(q) = p.projected.filter(|_| !p.taken) else {
                continue;
            };
            let (dx, dy) = (q[0] - pixel[0], q[1] - pixel[1]);
            if dx * dx + dy * dy > r2 {
                continue;
            }
            let dist = d.distance(&p.descriptor);
            if dist <= max_distance && best.is_none_or(|b| dist < b.1) {
                best = Some((j, dist));
            }
        }
        let Some(p) = best.and_then(|(j, _)| scratch.pool.get_mut(j)) else {
            continue;
        };
        p.taken = true;
        let (m, world) = (
            LoopMatch {
                query_landmark: id,
                old_landmark: p.slot,
            },
            p.world,
        );
        if scratch.matches.push(m).is_err() {
            break;
        }
        let _ = scratch.world.push(world);
        let _ = scratch.pixels.push(Point2::from_f32(pixel[0], pixel[1]));
        let _ = scratch.inliers.push(false);
    }
    solve_matches(camera, Some(camera_from_world), pnp, scratch)
}

/// Empties the matches (the pool stays).
fn clear_matches<const M: usize>(scratch: &mut LoopScratch<M>) {
    scratch.matches.clear();
    scratch.world.clear();
    scratch.pixels.clear();
    scratch.inliers.clear();
}

/// PnP RANSAC of the scratch's matches (from `prior`, a `camera_from_world`, when given): the
/// inliers and the measured `world_from_camera`, or `None` when there are fewer than
/// `pnp.min_inliers` matches or PnP failed.
fn solve_matches<const M: usize>(
    camera: &PinholeCamera,
    prior: Option<Pose>,
    pnp: &PnpConfig,
    scratch: &mut LoopScratch<M>,
) -> Option<(usize, Option<Pose>)> {
    if scratch.matches.len() < pnp.min_inliers {
        return None;
    }
    let result = solve_pnp_ransac(
        &scratch.world,
        &scratch.pixels,
        camera,
        prior,
        pnp,
        &mut scratch.inliers,
    )
    .ok()??;
    let inliers = scratch.inliers.iter().filter(|&&b| b).count();
    let pose = result.camera_from_world.inverse();
    Some((inliers, pose.is_finite().then_some(pose)))
}

/// Builds and optimises the pose graph of keyframes `start..=query`: vertices fixed up to
/// `cand`, odometry edges, the loop edge `cand -> query` at `measured` (the query's
/// `world_from_camera`), then covisibility edges while room is left. `None` when a vertex or
/// the loop edge does not fit.
fn build_graph<const V: usize, const E: usize>(
    map: &mut KeyframeMap<'_>,
    cfg: &LoopConfig,
    graph: &mut PoseGraph<V, E>,
    start: u32,
    query: u32,
    cand: u32,
    measured: &Pose,
) -> Option<PoseGraphReport> {
    graph.clear();
    for id in start..=query {
        let pose = map.keyframe(id)?.world_from_camera;
        graph.add_vertex(pose, id <= cand)?;
    }
    let index = |id: u32| id.checked_sub(start).and_then(|d| u16::try_from(d).ok());
    let pose_of = |map: &KeyframeMap<'_>, id: u32| map.keyframe(id).map(|k| k.world_from_camera);
    for id in start..query {
        let (Some(a), Some(b)) = (pose_of(map, id), pose_of(map, id + 1)) else {
            continue;
        };
        let (Some(from), Some(to)) = (index(id), index(id + 1)) else {
            continue;
        };
        graph.add_edge(Edge {
            from,
            to,
            from_from_to: a.inverse().compose(&b),
            translation_weight: cfg.odometry_translation_weight,
            rotation_weight: cfg.odometry_rotation_weight,
        });
    }
    let cand_pose = pose_of(map, cand)?;
    let looped = graph.add_edge(Edge {
        from: index(cand)?,
        to: index(query)?,
        from_from_to: cand_pose.inverse().compose(measured),
        translation_weight: cfg.loop_translation_weight,
        rotation_weight: cfg.loop_rotation_weight,
    });
    if !looped {
        return None;
    }
    let mut covisible: Vec<(u32, u16), MAX_COVISIBILITY_EDGES_PER_KEYFRAME> = Vec::new();
    'edges: for id in start..=query {
        map.covisible(id, &mut covisible);
        for &(other, shared) in covisible.iter() {
            if other <= id.saturating_add(1) || other > query || shared < cfg.min_covisible_for_edge
            {
                continue;
            }
            let (Some(a), Some(b)) = (pose_of(map, id), pose_of(map, other)) else {
                continue;
            };
            let (Some(from), Some(to)) = (index(id), index(other)) else {
                continue;
            };
            if graph.edge_count() >= E {
                break 'edges;
            }
            graph.add_edge(Edge {
                from,
                to,
                from_from_to: a.inverse().compose(&b),
                translation_weight: cfg.covisibility_translation_weight,
                rotation_weight: cfg.covisibility_rotation_weight,
            });
        }
    }
    Some(graph.optimise(&cfg.pose_graph))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::keyframe_map::{KeyframeRecord, Landmark, MapObservation, NewObservation};
    use fixed::types::U0F8;
    use nalgebra::{Matrix3, Rotation3, Vector3};
    use std::boxed::Box;
    use std::collections::HashMap;
    use std::println;
    use std::vec;
    use std::vec::Vec as StdVec;

    const CAMERA: PinholeCamera = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
    const WIDTH: f32 = 640.0;
    const HEIGHT: f32 = 480.0;
    /// Keyframes per turn of the circle, and in all (the last four return to the start).
    const PER_TURN: usize = 44;
    const KEYFRAMES: usize = 48;
    const POINTS: usize = 2000;
    /// The synthetic "association" joins a landmark last seen at most this many keyframes ago.
    const ASSOCIATION_GAP: usize = 10;

    struct Storage {
        k: StdVec<KeyframeRecord>,
        l: StdVec<Landmark>,
        o: StdVec<MapObservation>,
    }

    fn storage() -> Storage {
        Storage {
            k: vec![KeyframeRecord::EMPTY; 64],
            l: vec![Landmark::EMPTY; 4096],
            o: vec![MapObservation::EMPTY; 32768],
        }
    }

    struct Rng(u64);

    impl Rng {
        fn next_u32(&mut self) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 16) as u32
        }
        fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
            lo + (hi - lo) * (self.next_u32() as f32 / u32::MAX as f32)
        }
        fn descriptor(&mut self) -> Descriptor {
            let mut d = Descriptor::default();
            for w in d.0.iter_mut() {
                *w = self.next_u32();
            }
            d
        }
    }

    /// The scene's truth: the keyframes' true poses, the points, and which point each
    /// landmark slot is.
    struct Truth {
        poses: StdVec<Pose>,
        points: StdVec<[f32; 3]>,
        slot_point: HashMap<u32, usize>,
    }

    /// The true pose of keyframe `i`: on a circle of radius 0.5 m (0.55 m on the return),
    /// looking outward, the image's rows down the world's `-z`.
    fn true_pose(i: usize) -> Pose {
        let theta = i as f32 * core::f32::consts::TAU / PER_TURN as f32;
        let r = if i >= PER_TURN { 0.55 } else { 0.5 };
        let (s, c) = theta.sin_cos();
        let z = Vector3::new(c, s, 0.0);
        let y = Vector3::new(0.0, 0.0, -1.0);
        let x = y.cross(&z);
        Pose::new(
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])),
            Vector3::new(r * c, r * s, 0.0),
        )
    }

    /// The drift of keyframe `i`'s stored pose (a world-frame motion): none up to keyframe 5,
    /// then growing linearly to about 0.19 m and 3.4 degrees at the last.
    fn drift(i: usize) -> Pose {
        let s = ((i as f32 - 5.0) / (KEYFRAMES as f32 - 6.0)).clamp(0.0, 1.0);
        let xi = [0.15, -0.1, 0.05, 0.01, -0.01, 0.06];
        Pose::exp(&xi.map(|v| v * s))
    }

    /// Fills `map` with the drifted circle. With `unrelated_return`, the points seen again
    /// after a gap (the return) get new descriptors, so the loop cannot be recognised.
    fn fill(map: &mut KeyframeMap<'_>, unrelated_return: bool) -> Truth {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let points: StdVec<[f32; 3]> = (0..POINTS)
            .map(|_| {
                let phi = rng.uniform(0.0, core::f32::consts::TAU);
                [3.0 * phi.cos(), 3.0 * phi.sin(), rng.uniform(-1.0, 1.0)]
            })
            .collect();
        let mut descriptors: StdVec<Descriptor> = (0..POINTS).map(|_| rng.descriptor()).collect();
        // Per point: its landmark slot and the last keyframe that saw it.
        let mut seen: StdVec<Option<(u32, usize)>> = vec![None; POINTS];
        let mut truth = Truth {
            poses: StdVec::new(),
            points: points.clone(),
            slot_point: HashMap::new(),
        };
        for i in 0..KEYFRAMES {
            let t_true = true_pose(i);
            let t_est = drift(i).compose(&t_true);
            let camera_from_world = t_true.inverse();
            let mut visible = StdVec::new();
            for (p, w) in points.iter().enumerate() {
                let c = camera_from_world.transform_array(*w);
                let Some(px) = CAMERA.project(c) else {
                    continue;
                };
                if c[2] < 0.1 || px[0] < 0.0 || px[1] < 0.0 || px[0] >= WIDTH || px[1] >= HEIGHT {
                    continue;
                }
                let landmark = match seen[p] {
                    Some((slot, last)) if i - last <= ASSOCIATION_GAP => Some(slot),
                    Some(_) => {
                        if unrelated_return {
                            descriptors[p] = rng.descriptor();
                        }
                        None
                    }
                    None => None,
                };
                visible.push((
                    p,
                    NewObservation {
                        landmark,
                        world: t_est.transform_array(c),
                        pixel: px,
                        depth_m: c[2],
                        level: 0,
                        descriptor: descriptors[p],
                        dynamic_probability: U0F8::ZERO,
                    },
                ));
            }
            // A keyframe every 10 tracker frames.
            let frame = u32::try_from(10 * i).unwrap();
            let r = map
                .insert_keyframe(frame, t_est, visible.iter().map(|v| v.1))
                .unwrap();
            assert_eq!(r.refused, 0);
            let slots: StdVec<u32> = map.observations_of(r.id).map(|o| o.landmark).collect();
            for ((p, _), slot) in visible.iter().zip(slots) {
                seen[*p] = Some((slot, i));
                truth.slot_point.entry(slot).or_insert(*p);
            }
            truth.poses.push(t_true);
        }
        truth
    }

    fn position_error(map: &KeyframeMap<'_>, truth: &Truth, id: u32) -> f32 {
        let k = map.keyframe(id).unwrap();
        (k.world_from_camera.translation - truth.poses[id as usize].translation).norm()
    }

    fn mean_error(map: &KeyframeMap<'_>, truth: &Truth, ids: core::ops::Range<u32>) -> f32 {
        let n = ids.len() as f32;
        ids.map(|id| position_error(map, truth, id)).sum::<f32>() / n
    }

    /// Mean distance of the landmarks made by keyframes `ids` from their true points.
    fn landmark_error(map: &KeyframeMap<'_>, truth: &Truth, ids: core::ops::Range<u32>) -> f32 {
        let (mut sum, mut n) = (0.0, 0);
        for (slot, l) in map.landmarks() {
            if !ids.contains(&l.reference_keyframe) {
                continue;
            }
            let p = truth.points[truth.slot_point[&slot]];
            sum += (Vector3::from(l.world) - Vector3::from(p)).norm();
            n += 1;
        }
        sum / n as f32
    }

    type Graph = PoseGraph<64, 512>;

    fn snapshot(map: &KeyframeMap<'_>) -> (StdVec<Pose>, StdVec<[f32; 3]>) {
        (
            map.keyframes().map(|k| k.world_from_camera).collect(),
            map.landmarks().map(|(_, l)| l.world).collect(),
        )
    }

    #[test]
    fn drifted_return_closes_the_loop_and_the_cooldown_holds() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let truth = fill(&mut map, false);
        let query = map.newest_id().unwrap();
        assert_eq!(query, KEYFRAMES as u32 - 1);
        let before_newest = position_error(&map, &truth, query);
        let before_middle = mean_error(&map, &truth, 15..36);
        let before_landmarks = landmark_error(&map, &truth, 30..48);
        let alive_before = map.landmark_count();
        let cfg = LoopConfig::default();
        let mut state = LoopState::new();
        let mut graph: Box<Graph> = Box::default();
        let mut scratch: Box<LoopScratch<1024>> = Box::default();
        let r = close_loop(
            &mut map,
            &CAMERA,
            &cfg,
            &mut state,
            &mut graph,
            &mut scratch,
        );
        let after_newest = position_error(&map, &truth, query);
        let after_middle = mean_error(&map, &truth, 15..36);
        let after_landmarks = landmark_error(&map, &truth, 30..48);
        println!("{r:?}");
        println!(
            "newest keyframe error {before_newest:.4} m -> {after_newest:.4} m; keyframes 15-35 \
             mean {before_middle:.4} m -> {after_middle:.4} m; landmarks of keyframes 30-47 \
             {before_landmarks:.4} m -> {after_landmarks:.4} m; landmarks {alive_before} -> {}",
            map.landmark_count()
        );
        // Keyframe 47 is where keyframe 3 was (5 cm further out).
        let matched = r.matched_keyframe.unwrap();
        assert!((1..=5).contains(&matched), "matched {matched}");
        assert!(r.corrected);
        assert!(r.inliers >= cfg.min_inliers);
        assert!(before_newest > 0.15);
        assert!(after_newest < 0.005);
        assert!(after_middle < 0.5 * before_middle);
        assert!(after_landmarks < 0.5 * before_landmarks);
        assert!(r.landmarks_fused >= 40);
        assert_eq!(map.landmark_count(), alive_before - r.landmarks_fused);
        assert_eq!(map.stats().fused as usize, r.landmarks_fused);
        assert_eq!(r.keyframes_moved, (query - matched) as usize);
        assert!((r.correction_translation_m - before_newest).abs() < 0.05);
        assert_eq!(state.last_closure, Some(query));
        assert_eq!(state.closures, 1);

        // The cooldown: the same query again searches nothing and moves nothing.
        let snap = snapshot(&map);
        let searches = state.searches;
        let again = close_loop(
            &mut map,
            &CAMERA,
            &cfg,
            &mut state,
            &mut graph,
            &mut scratch,
        );
        assert!(again.cooldown);
        assert_eq!(again.candidates_checked, 0);
        assert_eq!(again.matched_keyframe, None);
        assert_eq!(state.searches, searches);
        assert_eq!(snapshot(&map), snap);
    }

    #[test]
    fn a_return_with_unrelated_descriptors_closes_nothing() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        fill(&mut map, true);
        let snap = snapshot(&map);
        let stats = map.stats();
        let mut state = LoopState::new();
        let mut graph: Box<Graph> = Box::default();
        let mut scratch: Box<LoopScratch<1024>> = Box::default();
        let r = close_loop(
            &mut map,
            &CAMERA,
            &LoopConfig::default(),
            &mut state,
            &mut graph,
            &mut scratch,
        );
        println!("{r:?}");
        assert!(r.candidates_checked > 0);
        assert_eq!(r.matched_keyframe, None);
        assert!(!r.corrected);
        assert_eq!((r.keyframes_moved, r.landmarks_fused), (0, 0));
        assert_eq!(snapshot(&map), snap);
        assert_eq!(map.stats(), stats);
        assert_eq!(state.last_closure, None);
    }

    #[test]
    fn an_empty_or_one_keyframe_map_does_nothing() {
        let mut s = storage();
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let mut state = LoopState::new();
        let mut graph: Box<PoseGraph<4, 8>> = Box::default();
        let mut scratch: Box<LoopScratch<16>> = Box::default();
        let cfg = LoopConfig::default();
        let r = close_loop(
            &mut map,
            &CAMERA,
            &cfg,
            &mut state,
            &mut graph,
            &mut scratch,
        );
        assert_eq!(r, LoopReport::default());
        assert_eq!(state, LoopState::new());
        let pts = (0..50).map(|i| NewObservation {
            landmark: None,
            world: [i as f32 * 0.01, 0.0, 2.0],
            pixel: [320.0 + i as f32, 240.0],
            depth_m: 2.0,
            level: 0,
            descriptor: Descriptor([i; 8]),
            dynamic_probability: U0F8::ZERO,
        });
        map.insert_keyframe(0, Pose::IDENTITY, pts).unwrap();
        let snap = snapshot(&map);
        let r = close_loop(
            &mut map,
            &CAMERA,
            &cfg,
            &mut state,
            &mut graph,
            &mut scratch,
        );
        assert_eq!(r.query, Some(0));
        assert_eq!((r.candidates_found, r.candidates_checked), (0, 0));
        assert!(!r.corrected);
        assert_eq!(snapshot(&map), snap);
        // A zero separation makes the query its own candidate by pose, but it shares all its
        // landmarks with itself.
        let mut cfg0 = cfg;
        cfg0.min_separation_keyframes = 0;
        let r = close_loop(
            &mut map,
            &CAMERA,
            &cfg0,
            &mut state,
            &mut graph,
            &mut scratch,
        );
        assert_eq!(r.candidates_found, 0);
        assert_eq!(snapshot(&map), snap);
    }
}
