//! `slam map`: an occupancy octree and a dense point cloud of an RGB-D dataset.
//!
//! Poses come from the tracker (`crate::run::run_dataset`, the tracker's world is its first
//! camera) or, with ground truth, from the dataset's `groundtruth.txt` (the pose nearest in
//! time, within 20 ms). Every `frame_step`-th frame with a pose is inserted into a
//! `slam_core::map::Octree` over a host buffer (the core's `insert_depth`, depth rounded to
//! millimetres as `slam run` does). The dense cloud is made of the keyframes (the tracker's,
//! or every `keyframe_every`-th frame with ground-truth poses), voxel-grid filtered. The
//! `.bt` file is written as OctoMap's `writeBinary` does: max-likelihood, pruned.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Isometry3;
use slam_core::config::{
    OctreeConfig, MAX_OCTREE_RESOLUTION_M, MAX_RAY_CELLS, MIN_OCTREE_RESOLUTION_M, OCTREE_DEPTH,
};
use slam_core::geometry::camera::PinholeCamera;
use slam_core::image::DepthView;
use slam_core::map::octree::pool::{INNER_BLOCK_BYTES, LEAF_BLOCK_BYTES};
use slam_core::map::{update_set_storage_bytes, Octree, OctreeStats, UpdateSet};

use crate::cloud::{frame_points, voxel_filter};
use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::export::octomap_bt::bt_bytes;
use crate::export::ply::{ply_bytes, CloudPoint};
use crate::output::Staged;
use crate::pose::{isometry_from_pose, pose_from_isometry};
use crate::trajectory::Trajectory;

/// A frame's pose (world from camera) and whether it is a keyframe of the cloud.
type FramePose = (Isometry3<f64>, bool);

/// Options of `slam map`.
#[derive(Debug, Clone)]
pub struct MapOptions {
    /// Octree parameters (resolution, range, OctoMap's probabilities).
    pub octree: OctreeConfig,
    /// Use the ground-truth poses instead of tracking.
    pub gt_poses: bool,
    /// Use at most this many frames of the dataset.
    pub max_frames: Option<usize>,
    /// Insert every this many frames into the octree (1 = all).
    pub frame_step: usize,
    /// Use one pixel in this many along each axis for the octree (1 = all).
    pub pixel_step: usize,
    /// With ground-truth poses, the cloud's keyframes are every this many frames.
    pub keyframe_every: usize,
    /// Voxel side of the cloud filter, metres.
    pub cloud_voxel_m: f64,
    /// Bytes of the octree's node pool.
    pub pool_bytes: usize,
    /// Entries of the scan update set.
    pub set_entries: usize,
    /// One ray per distinct end cell, to its centre, as OctoMap's `insertPointCloud` with
    /// `discretize = true` (default false, as OctoMap's).
    pub discretize: bool,
}

impl Default for MapOptions {
    fn default() -> Self {
        Self {
            octree: OctreeConfig::default(),
            gt_poses: false,
            max_frames: None,
            frame_step: 1,
            pixel_step: 1,
            keyframe_every: 10,
            cloud_voxel_m: 0.05,
            pool_bytes: 256 << 20,
            set_entries: 1 << 19,
            discretize: false,
        }
    }
}

/// What `slam map` did and measured.
#[derive(Debug, Clone)]
pub struct MapSummary {
    /// Where the poses came from.
    pub pose_source: String,
    /// Frames of the dataset looked at.
    pub frames: usize,
    /// Frames inserted into the octree.
    pub frames_inserted: usize,
    /// Points (depth pixels) inserted.
    pub points_inserted: u64,
    /// Seconds spent in octree insertion.
    pub insert_seconds: f64,
    /// Cell updates refused because the pool was full.
    pub refused: u64,
    /// The octree as built (in memory).
    pub stats: OctreeStats,
    /// The octree after max-likelihood pruning (what the `.bt` file holds).
    pub stats_ml: OctreeStats,
    /// Bytes of the `.bt` file.
    pub bt_bytes: usize,
    /// Keyframes of the cloud.
    pub keyframes: usize,
    /// Points of the unfiltered dense cloud.
    pub cloud_raw_points: usize,
    /// Points after the voxel filter.
    pub cloud_points: usize,
    /// Bytes of the PLY file, when written.
    pub ply_bytes: Option<usize>,
    /// Files written.
    pub outputs: Vec<PathBuf>,
    /// Problems met.
    pub warnings: Vec<String>,
}

impl MapSummary {
    /// Bytes of the unfiltered cloud in memory (`size_of::<CloudPoint>()` a point).
    pub fn cloud_raw_bytes(&self) -> usize {
        self.cloud_raw_points * std::mem::size_of::<CloudPoint>()
    }

    /// Bytes of the filtered cloud in memory.
    pub fn cloud_bytes(&self) -> usize {
        self.cloud_points * std::mem::size_of::<CloudPoint>()
    }
}

/// The pose of `traj` nearest to `stamp`, within `max_diff` seconds.
pub fn nearest_pose(traj: &Trajectory, stamp: f64, max_diff: f64) -> Option<Isometry3<f64>> {
    let p = &traj.poses;
    let i = p.partition_point(|s| s.stamp < stamp);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| p.get(j))
        .filter(|s| (s.stamp - stamp).abs() <= max_diff)
        .min_by(|a, b| (a.stamp - stamp).abs().total_cmp(&(b.stamp - stamp).abs()))
        .map(|s| s.pose)
}

/// Depth in metres as 16-bit millimetres (0 = none), as `slam run` feeds the tracker.
pub fn depth_mm(depth: &crate::image::DepthImage, out: &mut Vec<u16>) {
    out.clear();
    out.extend(depth.data.iter().map(|&m| {
        let mm = (f64::from(m) * 1000.0).round();
        if mm > 0.0 && mm < 65535.0 {
            mm as u16
        } else {
            0
        }
    }));
}

/// A zeroed buffer of `bytes`, or an error naming `what` when the memory cannot be had (instead
/// of the abort of `vec![0; n]`). The size is first reserved fallibly, then the buffer is
/// allocated zeroed (which leaves untouched pages unmapped, unlike filling the reservation).
fn zeroed_buffer(bytes: usize, what: &str) -> Result<Vec<u8>> {
    let mut probe: Vec<u8> = Vec::new();
    probe.try_reserve_exact(bytes).map_err(|e| {
        Error::data(format!(
            "{what}: cannot allocate {bytes} bytes ({} MiB): {e}; give a smaller size",
            bytes >> 20
        ))
    })?;
    drop(probe);
    Ok(vec![0u8; bytes])
}

/// Smallest and largest octree cell side the core accepts, metres
/// ([`OctreeConfig::resolution_m`]).
pub const RESOLUTION_RANGE_M: (f32, f32) = (MIN_OCTREE_RESOLUTION_M, MAX_OCTREE_RESOLUTION_M);

/// Checks `--resolution` and `--max-range` against what the octree holds: a cell side in
/// [`RESOLUTION_RANGE_M`], and rays of at most [`MAX_RAY_CELLS`] cells. The messages name the
/// flags and give the valid range.
pub fn check_resolution(octree: &OctreeConfig) -> Result<()> {
    let (r, range) = (octree.resolution_m, octree.max_range_m);
    let (lo, hi) = RESOLUTION_RANGE_M;
    if !(lo..=hi).contains(&r) {
        return Err(Error::data(format!(
            "--resolution {r}: expected a cell side from {lo} to {hi} metres"
        )));
    }
    if !(range.is_finite() && range > 0.0) {
        return Err(Error::data(format!(
            "--max-range {range}: expected a positive range in metres"
        )));
    }
    let longest = MAX_RAY_CELLS as f32 * r;
    if range > longest {
        return Err(Error::data(format!(
            "--max-range {range} m is longer than the octree walks at --resolution {r} m: rays \
             are at most {MAX_RAY_CELLS} cells ({longest} m); give --max-range up to {longest} \
             or --resolution of at least {}",
            range / MAX_RAY_CELLS as f32
        )));
    }
    Ok(())
}

/// An estimate of the octree pool bytes that inserting `depth` alone takes at cell side
/// `resolution` (one pixel in `pixel_step`, rays cut at `max_range`).
///
/// The pool holds blocks of 8 siblings: leaf blocks ([`LEAF_BLOCK_BYTES`]) under the nodes of
/// side `2 * resolution`, inner blocks ([`INNER_BLOCK_BYTES`]) under the nodes of side
/// `4 * resolution`, `8 * resolution`, and so on up the 16 levels. At each level, a ray's
/// nodes are its own where it is more than a node side away from its neighbouring rays
/// (one node per side of length), and shared where the rays are denser (the ray then pays its
/// share of the frustum's cross-section). On the synthetic room, from 4 mm to 5 cm cells and
/// pixel steps 1 and 4, the pools actually used were 0.7 to 1.6 times this estimate.
pub fn frame_pool_bytes(
    cam: &crate::dataset::camera::Camera,
    depth: &crate::image::DepthImage,
    resolution: f64,
    max_range: f64,
    pixel_step: usize,
) -> f64 {
    let step = pixel_step.max(1);
    let f = cam.fx.min(cam.fy);
    let mut bytes = 0.0;
    for y in (0..depth.height as usize).step_by(step) {
        for x in (0..depth.width as usize).step_by(step) {
            let d = f64::from(depth.data[y * depth.width as usize + x]);
            if d.is_nan() || d <= 0.0 {
                continue;
            }
            let (u, v) = ((x as f64 - cam.cx) / cam.fx, (y as f64 - cam.cy) / cam.fy);
            let norm = (u * u + v * v + 1.0).sqrt();
            let length = (d * norm).min(max_range);
            // The angle to a neighbouring ray, smallest across the ray (cos^2 off axis).
            let theta = step as f64 / (f * norm * norm);
            for level in 0..i32::from(OCTREE_DEPTH) {
                let side = resolution * 2f64.powi(level + 1);
                let apart = side / theta;
                let near = length.min(apart);
                let blocks = theta * theta * near.powi(3) / (3.0 * side.powi(3))
                    + (length - apart).max(0.0) / side;
                let cost = if level == 0 {
                    LEAF_BLOCK_BYTES
                } else {
                    INNER_BLOCK_BYTES
                };
                bytes += blocks * cost as f64;
            }
        }
    }
    bytes
}

/// The pool used is at least this share of [`frame_pool_bytes`] (measured: 0.52 and more).
const POOL_ESTIMATE_LOW: f64 = 0.5;
/// The pool used is at most this multiple of [`frame_pool_bytes`] (measured: 1.45 and less).
const POOL_ESTIMATE_HIGH: f64 = 1.5;

/// Checks up front that the first frame to insert (the first of the first `n` with depth) can
/// fit the octree pool at the chosen resolution ([`frame_pool_bytes`]): refused when even the
/// low end of the estimate is more than the pool; the message gives a `--resolution` and a
/// `--pool-mib` at which the high end fits.
fn check_pool(dataset: &Dataset, options: &MapOptions, n: usize) -> Result<()> {
    let Some(i) = (0..n).find(|&i| dataset.frames[i].depth.is_some()) else {
        return Ok(());
    };
    let frame = dataset.load_frame(i, true)?;
    let Some(depth) = &frame.depth else {
        return Ok(());
    };
    let cam = &dataset.camera;
    let range = f64::from(options.octree.max_range_m);
    let need = |r: f64| frame_pool_bytes(cam, depth, r, range, options.pixel_step);
    let r = f64::from(options.octree.resolution_m);
    let pool = options.pool_bytes as f64;
    let bytes = need(r);
    if bytes * POOL_ESTIMATE_LOW <= pool {
        return Ok(());
    }
    // The estimate falls as the cells grow: bisect for the smallest side that fits.
    let (mut lo, mut hi) = (r, f64::from(RESOLUTION_RANGE_M.1));
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if need(mid) * POOL_ESTIMATE_HIGH <= pool {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let mib = |b: f64| (b / f64::from(1u32 << 20)).ceil();
    // Three significant digits, rounded up so that the value given fits.
    let decimals = (2 - hi.log10().floor() as i32).max(0);
    let unit = 10f64.powi(-decimals);
    let smallest = (hi / unit).ceil() * unit;
    Err(Error::data(format!(
        "--resolution {} m: frame {i} alone needs about {} MiB of octree nodes at this cell \
         side (at least {} MiB), more than --pool-mib {}; give --resolution from \
         {smallest:.*} to {} m, or --pool-mib of at least {} (or a larger --pixel-step)",
        options.octree.resolution_m,
        mib(bytes),
        mib(bytes * POOL_ESTIMATE_LOW),
        options.pool_bytes >> 20,
        decimals as usize,
        RESOLUTION_RANGE_M.1,
        mib(bytes * POOL_ESTIMATE_HIGH)
    )))
}

/// Checks the counts of `options` (`--frames`, `--frame-step`, `--pixel-step`,
/// `--keyframe-every` at least 1) and the octree's resolution and range ([`check_resolution`]).
pub fn check_options(options: &MapOptions) -> Result<()> {
    let counts = [
        ("--frames", options.max_frames.unwrap_or(1)),
        ("--frame-step", options.frame_step),
        ("--pixel-step", options.pixel_step),
        ("--keyframe-every", options.keyframe_every),
    ];
    for (flag, n) in counts {
        if n == 0 {
            return Err(Error::data(format!(
                "{flag} 0: expected an integer of at least 1"
            )));
        }
    }
    check_resolution(&options.octree)
}

/// Builds the map of `dataset` and writes `bt` (and `cloud`, when given), both or neither.
///
/// Before any work, the options are checked ([`check_options`]), the output paths too
/// ([`crate::output::prepare_file`], which creates their folders), the dataset must have depth,
/// and the first frame must fit the pool ([`frame_pool_bytes`]). A map into which no
/// point could be inserted is an error, not an empty file.
pub fn run_map(
    dataset: &Dataset,
    options: &MapOptions,
    bt: &Path,
    cloud: Option<&Path>,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<MapSummary> {
    let cam = &dataset.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    check_options(options)?;
    let bt_folders = crate::output::prepare_file(bt, "--out")?;
    let cloud_folders = crate::output::prepare_optional(cloud, "--cloud")?;
    crate::run::require_depth(
        dataset,
        "slam map needs a depth image per frame, so this folder cannot be mapped",
    )?;
    let n = options.max_frames.unwrap_or(usize::MAX).min(dataset.len());
    check_pool(dataset, options, n)?;
    // Before the tracking, so that a pool too large fails at once.
    let mut pool = zeroed_buffer(options.pool_bytes, "the octree pool (--pool-mib)")?;
    let mut warnings = Vec::new();
    // Per frame: the pose (world from camera) and whether it is a cloud keyframe.
    let (poses, pose_source): (Vec<Option<FramePose>>, String) = if options.gt_poses {
        if dataset.ground_truth.is_empty() {
            return Err(Error::data(format!(
                "{}: --gt-poses given, but the dataset has no ground truth",
                dataset.root.display()
            )));
        }
        let every = options.keyframe_every.max(1);
        let poses = (0..n)
            .map(|i| {
                nearest_pose(&dataset.ground_truth, dataset.frames[i].stamp, 0.02)
                    .map(|p| (p, i % every == 0))
            })
            .collect();
        (poses, "ground truth".to_string())
    } else {
        let summary = crate::run::run_dataset(
            dataset,
            &crate::run::RunOptions {
                max_frames: Some(n),
                ..Default::default()
            },
            &mut |i, k| progress("tracking", i, k),
        )?;
        warnings.extend(summary.warnings.iter().cloned());
        let mut poses = vec![None; n];
        for f in &summary.frames {
            if let (Some(p), Some(slot)) = (&f.output.world_from_camera, poses.get_mut(f.index)) {
                *slot = Some((isometry_from_pose(p), f.output.keyframe));
            }
        }
        (poses, "tracker (world = first camera)".to_string())
    };
    let missing = poses.iter().filter(|p| p.is_none()).count();
    if missing > 0 {
        warnings.push(format!(
            "{missing} of {n} frames have no pose and are not mapped"
        ));
    }

    let mut tree =
        Octree::new(&mut pool, &options.octree).map_err(|e| Error::data(format!("octree: {e}")))?;
    let mut set_buf = vec![0u8; update_set_storage_bytes(options.set_entries)];
    let mut set =
        UpdateSet::new(&mut set_buf).map_err(|e| Error::data(format!("update set: {e}")))?;
    // The distinct end cells of a discretized scan (none needed otherwise).
    let mut ends_buf = vec![
        0u8;
        if options.discretize {
            update_set_storage_bytes(options.set_entries)
        } else {
            update_set_storage_bytes(16)
        }
    ];
    let mut ends =
        UpdateSet::new(&mut ends_buf).map_err(|e| Error::data(format!("update set: {e}")))?;
    let camera = PinholeCamera::new(cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let (mut frames_inserted, mut points, mut seconds, mut refused) = (0usize, 0u64, 0.0f64, 0u64);
    let mut raw_cloud: Vec<CloudPoint> = Vec::new();
    let mut keyframes = 0usize;
    let mut mm = Vec::new();
    let step = options.frame_step.max(1);
    for (i, pose) in poses.iter().enumerate() {
        progress("mapping", i + 1, n);
        let Some((pose, keyframe)) = pose else {
            continue;
        };
        let insert = i % step == 0;
        if !insert && !keyframe {
            continue;
        }
        // Sizes are checked there: the colour image (which colours the cloud) as the camera,
        // the depth as the colour image.
        let f = dataset.load_frame(i, true)?;
        let Some(depth) = &f.depth else { continue };
        if *keyframe {
            keyframes += 1;
            frame_points(cam, &f.gray, depth, pose, 1, &mut raw_cloud);
        }
        if insert {
            depth_mm(depth, &mut mm);
            let view = DepthView::new(&mm, w, h, w, 1000, None)
                .map_err(|e| Error::data(format!("frame {i}: {e}")))?;
            let t0 = Instant::now();
            let world_from_camera = pose_from_isometry(pose);
            let r = if options.discretize {
                tree.insert_depth_discretized(
                    &view,
                    &camera,
                    &world_from_camera,
                    options.pixel_step,
                    &mut ends,
                    &mut set,
                )
            } else {
                tree.insert_depth(
                    &view,
                    &camera,
                    &world_from_camera,
                    options.pixel_step,
                    &mut set,
                )
            };
            seconds += t0.elapsed().as_secs_f64();
            frames_inserted += 1;
            match r {
                Ok(r) => points += u64::from(r.points),
                Err(slam_core::Error::MapFull { refused: k }) => refused += u64::from(k),
                Err(e) => return Err(Error::data(format!("frame {i}: {e}"))),
            }
        }
    }
    if refused > 0 {
        warnings.push(format!(
            "the octree pool ({} MiB) filled: {refused} cell updates refused; raise --pool-mib",
            options.pool_bytes >> 20
        ));
    }
    if points == 0 {
        let why = if refused > 0 {
            format!(
                "the octree pool (--pool-mib {}) filled on every frame ({refused} cell updates \
                 refused); raise --pool-mib or --resolution",
                options.pool_bytes >> 20
            )
        } else if frames_inserted == 0 {
            format!("none of the {n} frames had both a pose and a depth image")
        } else {
            format!(
                "the {frames_inserted} inserted frames had no depth within --max-range {} m",
                options.octree.max_range_m
            )
        };
        return Err(Error::data(format!(
            "{}: nothing was mapped: {why}; no file written",
            dataset.root.display()
        )));
    }
    let stats = tree.stats();
    tree.to_max_likelihood();
    let stats_ml = tree.stats();
    let cloud_raw_points = raw_cloud.len();
    let filtered = voxel_filter(&raw_cloud, options.cloud_voxel_m);
    drop(raw_cloud);
    let mut staged = Staged::new();
    let bt_file = bt_bytes(&tree);
    staged.write(bt, &bt_file)?;
    let ply_bytes = match cloud {
        Some(p) => {
            let bytes = ply_bytes(&filtered);
            staged.write(p, &bytes)?;
            Some(bytes.len())
        }
        None => None,
    };
    let bt_bytes = bt_file.len();
    let outputs = staged.commit()?;
    bt_folders.keep();
    cloud_folders.keep();
    Ok(MapSummary {
        pose_source,
        frames: n,
        frames_inserted,
        points_inserted: points,
        insert_seconds: seconds,
        refused,
        stats,
        stats_ml,
        bt_bytes,
        keyframes,
        cloud_raw_points,
        cloud_points: filtered.len(),
        ply_bytes,
        outputs,
        warnings,
    })
}
