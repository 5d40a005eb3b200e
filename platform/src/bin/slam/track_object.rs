//! The `slam track-object` subcommand: object tracking on an OTB/TLP sequence folder.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use platform::error::{Error, Result};
use platform::object::track::quantile;
use platform::object::{
    format_rects, otb_metrics, read_rects, track_sequence, Sequence, TrackOptions,
};
use platform::output::{prepare_file, write_file};
use slam_core::object::ObjectBox;

use crate::stderr::print_warnings;

/// Arguments of `slam track-object`.
#[derive(Debug, Clone, Args)]
pub struct TrackObjectArgs {
    /// Sequence folder: `img/` of JPEG or PNG frames in name order, `groundtruth_rect.txt`
    /// beside it (rows `x,y,w,h` or TLP's `frame,x,y,w,h,lost`).
    pub dir: PathBuf,
    /// The first frame's box, `x,y,w,h` (top-left corner and size, pixels). Default: the
    /// first row of groundtruth_rect.txt (the only row read, apart from evaluation).
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_box)]
    pub init_box: Option<ObjectBox>,
    /// Boxes of an external detector, one row a frame in the same formats (`0,0,0,0` or NaN:
    /// none), asked when the object is lost. Default: the built-in template re-detector.
    #[arg(long, value_name = "FILE")]
    pub boxes: Option<PathBuf>,
    /// Tracked boxes, one `x,y,w,h` row a frame; a frame where the object is lost is written
    /// as `0,0,0,0`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Track at most this many frames.
    #[arg(long, value_name = "N")]
    pub frames: Option<usize>,
    /// Re-purification window side, pixels (odd, 1 to 21); 0 turns re-purification off.
    #[arg(long, value_name = "N", default_value_t = 11)]
    pub window: usize,
    /// Margin added around the box on every side before corners are searched, pixels.
    #[arg(long, value_name = "PX", default_value_t = 20.0)]
    pub margin: f32,
    /// Most corners tracked.
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub max_corners: usize,
    /// Half-size of the Shi-Tomasi response window of the corners and of re-purification
    /// (1 to 3: 3x3 to 7x7).
    #[arg(long, value_name = "H", default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub response_half: u8,
    /// Where re-purification puts a corner: `junction`, the corner of the image structure
    /// nearest the flow's prediction (Forstner's point of the gradient lines; a corner whose
    /// lines do not meet is lost), or `response`, the highest Shi-Tomasi response in the
    /// window, refined by a parabola (the study's).
    #[arg(long, value_name = "HOW", default_value = "junction", value_parser = ["junction", "response"])]
    pub refine: String,
    /// Also write every corner of every frame, one `frame id x y` row each (frames from 1),
    /// to follow corners through the video (matching accuracy on `slam synth --preset block`).
    #[arg(long, value_name = "FILE")]
    pub corners_out: Option<PathBuf>,
    /// The camera, `fx,fy,cx,cy` (pixels): with depth in DIR/depth/ (16-bit PNG, named as the
    /// frames), the object's 6-DoF pose by PnP from its corners, relative to the camera (the
    /// object frame is the first frame's camera frame).
    #[arg(long, value_name = "FX,FY,CX,CY", value_parser = parse_camera)]
    pub camera: Option<slam_core::PinholeCamera>,
    /// Depth units per metre of DIR/depth/.
    #[arg(long, value_name = "F", default_value_t = 5000.0)]
    pub depth_factor: f64,
    /// Write the poses (with --camera), one `frame tx ty tz qx qy qz qw inliers points rms_px
    /// sigma_cm sigma_deg trust` row a frame where PnP found one: camera_from_object, metres; `sigma_cm` and `sigma_deg` are the pose's predicted standard deviations (inliers'
    /// centroid, rotation) at 0.5 px of pixel noise; `trust` is
    /// `trusted` or why the pose is not to be trusted (`few-inliers`, `low-ratio`,
    /// `residual`, `spread`, `ill-conditioned`).
    #[arg(long, value_name = "FILE", requires = "camera")]
    pub poses_out: Option<PathBuf>,
    /// Print JSON (metrics, re-detections, time per frame) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `x,y,w,h` with commas (spaces around them allowed).
fn parse_box(s: &str) -> std::result::Result<ObjectBox, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|f| f.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("expected x,y,w,h (four numbers), found `{s}` ({e})"))?;
    match v.as_slice() {
        [x, y, w, h] => Ok(ObjectBox::new(*x, *y, *w, *h)),
        _ => Err(format!("expected x,y,w,h (four numbers), found `{s}`")),
    }
}

/// `fx,fy,cx,cy`.
fn parse_camera(s: &str) -> std::result::Result<slam_core::PinholeCamera, String> {
    let b =
        parse_box(s).map_err(|_| format!("expected fx,fy,cx,cy (four numbers), found `{s}`"))?;
    let c = slam_core::PinholeCamera::new(b.x, b.y, b.width, b.height);
    if c.is_valid() {
        Ok(c)
    } else {
        Err(format!("expected fx,fy > 0 and finite cx,cy, found `{s}`"))
    }
}

/// Runs `slam track-object`.
pub fn run(args: &TrackObjectArgs) -> Result<()> {
    let out_dirs = prepare_file(&args.out, "--out")?;
    let seq = Sequence::open(&args.dir)?;
    let boxes = args.boxes.as_deref().map(read_rects).transpose()?;
    let repurify_window = match args.window {
        0 => None,
        w if w % 2 == 1 && w <= 21 => Some(w),
        w => {
            return Err(Error::data(format!(
                "--window {w}: expected an odd side from 1 to 21, or 0 for none"
            )))
        }
    };
    let opts = TrackOptions {
        init_box: args.init_box,
        boxes,
        max_frames: args.frames,
        repurify_window,
        margin_px: args.margin,
        max_corners: args.max_corners,
        response_half: usize::from(args.response_half),
        refine: if args.refine == "response" {
            slam_core::object::repurify::Refine::Parabola
        } else {
            slam_core::object::repurify::Refine::GradientLines
        },
        camera: args.camera,
        depth_factor: args.depth_factor,
    };
    let r = track_sequence(&seq, &opts)?;
    print_warnings(&r.warnings, 10);
    write_file(&args.out, format_rects(&r.boxes).as_bytes())?;
    if let Some(p) = &args.corners_out {
        let mut text = String::from("# frame id x y (frames from 1)\n");
        for (k, id, x, y) in &r.corner_rows {
            text.push_str(&format!("{} {id} {x:.4} {y:.4}\n", k + 1));
        }
        write_file(p, text.as_bytes())?;
    }
    if let Some(p) = &args.poses_out {
        let mut text =
            String::from("# frame tx ty tz qx qy qz qw inliers points rms_px sigma_cm sigma_deg trust (camera_from_object, metres)\n");
        for (k, fp) in &r.poses {
            let iso = platform::pose::isometry_from_pose(&fp.pose);
            let (t, q) = (iso.translation.vector, iso.rotation);
            text.push_str(&format!(
                "{} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {} {} {:.3} {:.3} {:.3} {}\n",
                k + 1,
                t[0],
                t[1],
                t[2],
                q.i,
                q.j,
                q.k,
                q.w,
                fp.inliers,
                fp.points,
                fp.rms_px,
                fp.sigma_m * 100.0,
                fp.sigma_deg,
                fp.trust.name()
            ));
        }
        write_file(p, text.as_bytes())?;
    }
    out_dirs.keep();
    let metrics = seq
        .groundtruth
        .as_ref()
        .and_then(|gt| otb_metrics(&r.boxes, gt));
    let median = quantile(&r.ms, 0.5);
    let p99 = quantile(&r.ms, 0.99);
    let mean = r.ms.iter().sum::<f64>() / r.ms.len().max(1) as f64;
    let median_inliers = {
        let mut v: Vec<usize> = r.poses.iter().map(|p| p.1.inliers).collect();
        v.sort_unstable();
        v.get(v.len() / 2).copied()
    };
    let mut stdout = std::io::stdout().lock();
    if args.json {
        let m = metrics.map(|m| {
            json!({
                "frames": m.frames,
                "precision_20px": m.precision_20px,
                "success_auc": m.success_auc,
                "mean_iou": m.mean_iou,
                "median_centre_error_px": if m.median_centre_error_px.is_finite() { json!(m.median_centre_error_px) } else { json!(null) },
            })
        });
        let v = json!({
            "sequence": args.dir.display().to_string(),
            "frames": r.boxes.len(),
            "lost_frames": r.lost_frames,
            "redetections": r.redetections,
            "redetector": if args.boxes.is_some() { "box list" } else { "template" },
            "repurify_window": repurify_window,
            "init_box": [r.init_box.x, r.init_box.y, r.init_box.width, r.init_box.height],
            "ms_per_frame": { "median": median, "p99": p99, "mean": mean },
            "metrics": m,
            "pose": args.camera.map(|_| json!({
                "frames": r.poses.len(),
                "trusted": r.poses.iter().filter(|p| p.1.trust == slam_core::object::pose::PoseTrust::Trusted).count(),
                "median_inliers": median_inliers,
                "ms_median": quantile(&r.pose_ms, 0.5),
            })),
            "out": args.out.display().to_string(),
        });
        let _ = writeln!(
            stdout,
            "{}",
            serde_json::to_string_pretty(&v).unwrap_or_default()
        );
    } else {
        let _ = writeln!(stdout, "frames           {}", r.boxes.len());
        let _ = writeln!(stdout, "lost frames      {}", r.lost_frames);
        let _ = writeln!(stdout, "re-detections    {}", r.redetections);
        let _ = writeln!(
            stdout,
            "ms per frame     median {median:.2}, p99 {p99:.2}, mean {mean:.2}"
        );
        match metrics {
            Some(m) => {
                let _ = writeln!(stdout, "precision@20px   {:.3}", m.precision_20px);
                let _ = writeln!(stdout, "success AUC      {:.3}", m.success_auc);
                let _ = writeln!(stdout, "mean IoU         {:.3}", m.mean_iou);
            }
            None => {
                let _ = writeln!(stdout, "metrics          none (no ground truth)");
            }
        }
    }
    Ok(())
}
