//! Runs the core's object tracker over a sequence: the first box from `--init-box` or the
//! ground truth's first row, re-detection by the template re-detector or from a box list,
//! one box a frame, and the time each frame took.

use std::path::Path;
use std::time::Instant;

use slam_core::object::detector::Detector;
use slam_core::object::{
    object_pixel_bytes, BoxList, ObjectBox, ObjectConfig, ObjectResources, ObjectState,
    ObjectTracker, TemplateRedetector,
};
use slam_core::ImageView;

use crate::error::{Error, Result, Warning};
use crate::image::load_gray;
use crate::object::sequence::{Sequence, GROUNDTRUTH};

/// Most corners an object holds (the capacity of its slot).
pub const MAX_CORNERS: usize = 128;

/// How to track a sequence.
#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// The first frame's box; `None` takes the ground truth's first row.
    pub init_box: Option<ObjectBox>,
    /// Boxes of an external detector, one a frame, asked when the object is lost (instead of
    /// the template re-detector).
    pub boxes: Option<Vec<Option<ObjectBox>>>,
    /// Track at most this many frames.
    pub max_frames: Option<usize>,
    /// Re-purification window side (odd); `None` turns re-purification off.
    pub repurify_window: Option<usize>,
    /// Margin around the box, pixels.
    pub margin_px: f32,
    /// Most corners.
    pub max_corners: usize,
    /// Half-size of the Shi-Tomasi window of corners and re-purification (1 to 3).
    pub response_half: usize,
    /// Sub-pixel refinement of re-purification.
    pub refine: slam_core::object::repurify::Refine,
    /// The camera (`fx, fy, cx, cy`, pixels) for the object's 6-DoF pose by PnP, with depth
    /// from `DIR/depth/` (the frame's name, 16-bit PNG): `None` computes no pose.
    pub camera: Option<slam_core::PinholeCamera>,
    /// Depth units per metre of `DIR/depth/`.
    pub depth_factor: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            init_box: None,
            boxes: None,
            max_frames: None,
            repurify_window: Some(11),
            margin_px: 20.0,
            max_corners: 50,
            response_half: 2,
            refine: slam_core::object::repurify::RepurifyConfig::default().refine,
            camera: None,
            depth_factor: 5000.0,
        }
    }
}

/// What a run gives.
#[derive(Debug, Clone)]
pub struct TrackResult {
    /// One box a frame; `None` where the object was lost (or the frame missing).
    pub boxes: Vec<Option<ObjectBox>>,
    /// Milliseconds of tracking (pyramid, flow, re-purification, RANSAC, re-detection) per
    /// frame, decoding excluded.
    pub ms: Vec<f64>,
    /// Re-detections.
    pub redetections: u32,
    /// Frames without a box.
    pub lost_frames: usize,
    /// The first box.
    pub init_box: ObjectBox,
    /// Corners held after each frame.
    pub corners: Vec<usize>,
    /// Problems worked around (missing frames).
    pub warnings: Vec<Warning>,
    /// Every corner of every frame: (frame from 0, corner id, x, y).
    pub corner_rows: Vec<(usize, u32, f32, f32)>,
    /// The object's pose per frame where PnP found one (with a camera and depth): frame from
    /// 0 and the pose, trusted or flagged.
    pub poses: Vec<(usize, FramePose)>,
    /// Milliseconds of the pose per frame (PnP and lifting new corners), when computed.
    pub pose_ms: Vec<f64>,
}

/// Tracks `seq` (see the module documentation). Fails on an unreadable frame, a frame of
/// another size than the first, or a first box the tracker refuses, naming the file.
pub fn track_sequence(seq: &Sequence, opts: &TrackOptions) -> Result<TrackResult> {
    let gt_path = seq.dir.join(GROUNDTRUTH);
    let init_box = match (opts.init_box, &seq.groundtruth) {
        (Some(b), _) => b,
        (None, Some(gt)) => gt.first().copied().flatten().ok_or_else(|| {
            Error::invalid(
                &gt_path,
                "line 1 has no box (NaN, zero size or lost) to start the tracker: give --init-box x,y,w,h",
            )
        })?,
        (None, None) => {
            return Err(Error::data(format!(
                "no --init-box and no {} in {}: the tracker needs the first frame's box",
                GROUNDTRUTH,
                seq.dir.display()
            )))
        }
    };
    let n = opts
        .max_frames
        .map_or(seq.frames.len(), |m| m.min(seq.frames.len()));
    let first_path = seq.frames.first().cloned().flatten().ok_or_else(|| {
        Error::data(format!(
            "{}: the first frame is missing",
            seq.dir.join("img").display()
        ))
    })?;
    let first = load_gray(&first_path)?;
    let (w, h) = (first.width as usize, first.height as usize);
    let mut cfg = ObjectConfig::new(w, h);
    cfg.margin_px = opts.margin_px;
    cfg.corners.max_corners = opts.max_corners;
    cfg.corners.half_window = opts.response_half;
    cfg.repurify = match opts.repurify_window {
        Some(win) => {
            let mut r = slam_core::object::repurify::RepurifyConfig::default();
            r.window = win;
            r.half_window = opts.response_half;
            r.refine = opts.refine;
            Some(r)
        }
        None => None,
    };
    let bytes = object_pixel_bytes(w, h, &cfg.pyramid);
    let mut res: Box<ObjectResources<MAX_CORNERS, 1, Vec<u8>>> =
        Box::new(ObjectResources::with_pixels(vec![0u8; bytes]));
    let mut tracker = ObjectTracker::new(&mut *res, cfg)
        .map_err(|e| Error::invalid(&first_path, format!("{e} (for {w}x{h} frames)")))?;
    match &opts.boxes {
        Some(list) => {
            let mut det =
                BoxList::new(list, 1).map_err(|e| Error::data(format!("--boxes: {e}")))?;
            run(
                seq,
                opts,
                n,
                init_box,
                &first_path,
                &mut tracker,
                &mut det,
                (w, h),
            )
        }
        None => {
            let mut det = TemplateRedetector::<1>::default();
            run(
                seq,
                opts,
                n,
                init_box,
                &first_path,
                &mut tracker,
                &mut det,
                (w, h),
            )
        }
    }
}

/// The object's pose from depth: model points of the corners, lifted when first seen (at a
/// trusted pose, and only where the corner's depth is not on a depth edge).
struct PoseState {
    camera: slam_core::PinholeCamera,
    factor: f64,
    cfg: slam_core::object::pose::ObjectPoseConfig,
    model: std::collections::HashMap<u32, [f32; 3]>,
    /// The last trusted pose: PnP's prior.
    last: Option<slam_core::Pose>,
}

impl PoseState {
    /// PnP on the corners with model points, then lifts the new corners with the pose when it
    /// is trusted. `None` when PnP found no pose.
    fn frame(
        &mut self,
        depth_path: &Path,
        corners: &[slam_core::object::TrackedCorner],
        first: bool,
    ) -> Result<Option<FramePose>> {
        use slam_core::object::pose::{
            corner_depth, model_point_from_depth, object_pose_checked, DepthEdgeConfig, PoseTrust,
        };
        let mut world = Vec::new();
        let mut pixels = Vec::new();
        for c in corners {
            if let Some(m) = self.model.get(&c.id) {
                world.push(*m);
                pixels.push(c.position);
            }
        }
        let pose = if first {
            Some(FramePose {
                pose: slam_core::Pose::IDENTITY,
                inliers: corners.len(),
                points: corners.len(),
                rms_px: 0.0,
                sigma_m: 0.0,
                sigma_deg: 0.0,
                trust: PoseTrust::Trusted,
            })
        } else if world.len() >= self.cfg.pnp.min_inliers {
            let mut inl = vec![false; world.len()];
            object_pose_checked(
                &world,
                &pixels,
                &self.camera,
                self.last,
                &self.cfg,
                &mut inl,
            )
            .map_err(|e| Error::data(format!("PnP: {e}")))?
            .map(|r| FramePose {
                pose: r.camera_from_object,
                inliers: r.inliers,
                points: r.points,
                rms_px: r.rms_px,
                sigma_m: r.sigma_m,
                sigma_deg: r.sigma_deg,
                trust: r.trust,
            })
        } else {
            None
        };
        let Some(fp) = pose else {
            return Ok(None);
        };
        if fp.trust != PoseTrust::Trusted {
            return Ok(Some(fp));
        }
        self.last = Some(fp.pose);
        if corners.iter().any(|c| !self.model.contains_key(&c.id)) {
            let depth = crate::image::load_depth(depth_path, self.factor, None)?;
            let sample = |x: usize, y: usize| {
                let (x, y) = (u32::try_from(x).ok()?, u32::try_from(y).ok()?);
                depth.get(x, y)
            };
            let edge = DepthEdgeConfig::default();
            for c in corners {
                if self.model.contains_key(&c.id) {
                    continue;
                }
                let Some(z) = corner_depth(sample, c.position, &edge) else {
                    continue;
                };
                if let Some(m) = model_point_from_depth(&self.camera, &fp.pose, c.position, z) {
                    self.model.insert(c.id, m);
                }
            }
        }
        Ok(Some(fp))
    }
}

/// The object's pose in one frame (see [`TrackResult::poses`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePose {
    /// `camera_from_object` (the object frame is the first frame's camera frame).
    pub pose: slam_core::Pose,
    /// PnP inliers.
    pub inliers: usize,
    /// Corners with model points given to PnP.
    pub points: usize,
    /// RMS reprojection error of the inliers, pixels.
    pub rms_px: f32,
    /// Predicted standard deviation of the inliers' centroid, metres (at 0.5 px noise).
    pub sigma_m: f32,
    /// Predicted standard deviation of the rotation, degrees (at 0.5 px noise).
    pub sigma_deg: f32,
    /// Whether the pose can be trusted; a flagged pose is reported but not used as the next
    /// prior nor to lift new corners.
    pub trust: slam_core::object::pose::PoseTrust,
}

#[allow(clippy::too_many_arguments)]
fn run<D: Detector>(
    seq: &Sequence,
    opts: &TrackOptions,
    n: usize,
    init_box: ObjectBox,
    first_path: &Path,
    tracker: &mut ObjectTracker<'_, MAX_CORNERS, 1>,
    det: &mut D,
    (w, h): (usize, usize),
) -> Result<TrackResult> {
    let mut boxes = Vec::with_capacity(n);
    let mut ms = Vec::with_capacity(n);
    let mut corners = Vec::with_capacity(n);
    let mut warnings = Vec::new();
    let mut corner_rows = Vec::new();
    let mut poses = Vec::new();
    let mut pose_ms = Vec::new();
    let mut pose_state = opts.camera.map(|camera| PoseState {
        camera,
        factor: opts.depth_factor,
        cfg: slam_core::object::pose::ObjectPoseConfig::default(),
        model: std::collections::HashMap::new(),
        last: None,
    });
    for (k, frame) in seq.frames.iter().take(n).enumerate() {
        let Some(path) = frame else {
            warnings.push(Warning::file(
                &seq.dir.join("img"),
                format!(
                    "frame {} is missing from the numbering: written as lost (0,0,0,0)",
                    k + 1
                ),
            ));
            tracker.skip_frame();
            boxes.push(None);
            ms.push(0.0);
            corners.push(0);
            continue;
        };
        let img = load_gray(path)?;
        if (img.width as usize, img.height as usize) != (w, h) {
            return Err(Error::invalid(
                path,
                format!(
                    "frame {} is {}x{}, expected {w}x{h} like the first frame {}",
                    k + 1,
                    img.width,
                    img.height,
                    first_path.display()
                ),
            ));
        }
        let view =
            ImageView::packed(&img.data, w, h).map_err(|e| Error::invalid(path, e.to_string()))?;
        let t0 = Instant::now();
        tracker
            .process(&view, det)
            .map_err(|e| Error::invalid(path, format!("frame {}: {e}", k + 1)))?;
        if k == 0 {
            tracker.start(0, init_box, det).map_err(|e| {
                Error::invalid(
                    path,
                    format!(
                        "first box {:.1},{:.1},{:.1},{:.1} refused: {e}",
                        init_box.x, init_box.y, init_box.width, init_box.height
                    ),
                )
            })?;
        }
        ms.push(t0.elapsed().as_secs_f64() * 1000.0);
        let out = tracker.output(0);
        boxes.push(out.and_then(|o| o.bbox));
        corners.push(out.map_or(0, |o| o.corners));
        for c in tracker.corners(0) {
            let [x, y] = c.position.to_f32();
            corner_rows.push((k, c.id, x, y));
        }
        if let Some(ps) = pose_state.as_mut() {
            let depth_path = path
                .parent()
                .and_then(|p| p.parent())
                .map(|d| d.join("depth").join(path.file_name().unwrap_or_default()))
                .unwrap_or_default();
            let t1 = Instant::now();
            if let Some(fp) = ps.frame(&depth_path, tracker.corners(0), k == 0)? {
                poses.push((k, fp));
            }
            pose_ms.push(t1.elapsed().as_secs_f64() * 1000.0);
        }
    }
    let out = tracker.output(0);
    let lost_frames = boxes.iter().filter(|b| b.is_none()).count();
    let _ = out.map(|o| o.state == ObjectState::Lost);
    Ok(TrackResult {
        boxes,
        ms,
        redetections: out.map_or(0, |o| o.redetections),
        lost_frames,
        init_box,
        corners,
        warnings,
        corner_rows,
        poses,
        pose_ms,
    })
}

/// The `p`-quantile (0 to 1, nearest rank) of `values` (0 for none).
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return 0.0;
    }
    let rank = (p * v.len() as f64).ceil().max(1.0) as usize;
    v[rank.min(v.len()) - 1]
}
