//! Loop closure over the keyframe map, run after the local bundle adjustment of a new
//! keyframe.
//!
//! ```text
//!   newest keyframe (the query)
//!     --> candidates: keyframes at least `min_separation_keyframes` older, whose pose is within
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
use crate::map::keyframe_map::{KeyframeMap, NO_LANDMARK};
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
    /// Information of each translation component of the loop edge, 1/m^2. Default 1e5
    /// (3 mm: a PnP pose over tens of inliers).
    pub loop_translation_weight: f32,
    /// Information of each rotation component of the loop edge, 1/rad^2. Default 1e5
    /// (3 mrad).
    pub loop_rotation_weight: f32,
    /// Two non-consecutive keyframes sharing at least this many landmarks get a covisibility
    /// edge. Default 30.
    pub min_covisible_for_edge: u16,
    /// The verification's PnP RANSAC (its `min_inliers` is raised to
    /// [`LoopConfig::min_inliers`]). Default [`PnpConfig::default`].
    pub pnp: PnpConfig,
    /// The pose graph's solver. Default [`PoseGraphConfig::default`] with 50 iterations.
    pub pose_graph: PoseGraphConfig,
}

impl Default for LoopConfig {
    fn default() -> Self {
        let mut pose_graph = PoseGraphConfig::default();
        pose_graph.iterations = 50;
        Self {
            min_separation_keyframes: 30,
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
            loop_translation_weight: 1e5,
            loop_rotation_weight: 1e5,
            min_covisible_for_edge: 30,
            pnp: PnpConfig::default(),
            pose_graph,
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
/// newest `V` keyframes (with at most `E` edges); `scratch` at most `M` old landmarks and
/// matches per verification. Never fails: a full buffer only limits the search.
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
    let (Some(oldest), Some(query_pose)) =
        (map.oldest_id(), map.newest().map(|k| k.world_from_camera))
    else {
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
    let stamp = map.next_mark();
    let mut marks = 0usize;
    let n_query = map
        .keyframe(query)
        .map_or(0, |k| usize::from(k.observations));
    for i in 0..n_query {
        let lm = map
            .observation(query, i)
            .map_or(NO_LANDMARK, |o| o.landmark);
        marks += usize::from(map.mark_landmark(lm, stamp));
    }
    let mut candidates: Vec<(u32, f32), MAX_LOOP_CANDIDATES> = Vec::new();
    let wanted = cfg.candidates.min(MAX_LOOP_CANDIDATES);
    for id in start..=latest_candidate {
        let Some(k) = map.keyframe(id) else {
            continue;
        };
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
        let pos = candidates
            .iter()
            .position(|c| d < c.1)
            .unwrap_or(candidates.len());
        if pos < wanted {
            if candidates.len() >= wanted {
                candidates.pop();
            }
            let _ = candidates.insert(pos, (id, d));
        }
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
    if !(pg.final_cost < pg.initial_cost) || !pg.final_cost.is_finite() {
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
    scratch.pool.clear();
    scratch.matches.clear();
    scratch.world.clear();
    scratch.pixels.clear();
    scratch.inliers.clear();
    let mut neighbours: Vec<(u32, u16), MAX_LOOP_NEIGHBOURS> = Vec::new();
    map.covisible(cand, &mut neighbours);
    // The query's landmarks are marked (after `covisible`, which takes its own stamp) and
    // left out of the pool.
    let query_stamp = map.next_mark();
    let n_query = map
        .keyframe(query)
        .map_or(0, |k| usize::from(k.observations));
    for i in 0..n_query {
        let lm = map
            .observation(query, i)
            .map_or(NO_LANDMARK, |o| o.landmark);
        map.mark_landmark(lm, query_stamp);
    }
    let pool_stamp = map.next_mark();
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
    'fill: for &id in sources.iter() {
        let n = map.keyframe(id).map_or(0, |k| usize::from(k.observations));
        for i in 0..n {
            let lm = map.observation(id, i).map_or(NO_LANDMARK, |o| o.landmark);
            // Query stamp: kept out; pool stamp: already in.
            if map.is_marked(lm, query_stamp) || !map.mark_landmark(lm, pool_stamp) {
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
            };
            if scratch.pool.push(entry).is_err() {
                break 'fill;
            }
        }
    }
    // The marks of the pool overwrote nothing of the query's: the two sets are disjoint.
    let mc = MatchConfig {
        max_distance: cfg.max_descriptor_distance,
        ratio: cfg.ratio,
    };
    for i in 0..n_query {
        let Some(o) = map.observation(query, i).copied() else {
            continue;
        };
        let Some(d) = map.landmark(o.landmark).map(|l| l.descriptor) else {
            continue;
        };
        let Some(j) = best_match(&d, scratch.pool.iter().map(|p| &p.descriptor), &mc) else {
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
            query_landmark: o.landmark,
            old_landmark: p.slot,
        };
        let world = p.world;
        if scratch.matches.push(m).is_err() {
            break;
        }
        let _ = scratch.world.push(world);
        let _ = scratch
            .pixels
            .push(Point2::from_f32(o.pixel[0], o.pixel[1]));
        let _ = scratch.inliers.push(false);
    }
    if scratch.matches.len() < pnp.min_inliers {
        return None;
    }
    let result = solve_pnp_ransac(
        &scratch.world,
        &scratch.pixels,
        camera,
        None,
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
