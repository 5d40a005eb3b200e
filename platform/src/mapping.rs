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
use slam_core::config::OctreeConfig;
use slam_core::geometry::camera::PinholeCamera;
use slam_core::image::DepthView;
use slam_core::map::{update_set_storage_bytes, Octree, OctreeStats, UpdateSet};

use crate::cloud::{frame_points, voxel_filter};
use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::export::octomap_bt::write_bt;
use crate::export::ply::{write_ply, CloudPoint};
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

/// Builds the map of `dataset` and writes `bt` (and `cloud`, when given).
pub fn run_map(
    dataset: &Dataset,
    options: &MapOptions,
    bt: &Path,
    cloud: Option<&Path>,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<MapSummary> {
    let cam = &dataset.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let n = options.max_frames.unwrap_or(usize::MAX).min(dataset.len());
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
        let summary =
            crate::run::run_dataset(dataset, Some(n), &mut |i, k| progress("tracking", i, k))?;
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
            let r = tree.insert_depth(
                &view,
                &camera,
                &pose_from_isometry(pose),
                options.pixel_step,
                &mut set,
            );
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
    let stats = tree.stats();
    tree.to_max_likelihood();
    let stats_ml = tree.stats();
    let bt_bytes = write_bt(&tree, bt)?;
    let mut outputs = vec![bt.to_path_buf()];
    let cloud_raw_points = raw_cloud.len();
    let filtered = voxel_filter(&raw_cloud, options.cloud_voxel_m);
    drop(raw_cloud);
    let ply_bytes = match cloud {
        Some(p) => {
            outputs.push(p.to_path_buf());
            Some(write_ply(p, &filtered)?)
        }
        None => None,
    };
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
