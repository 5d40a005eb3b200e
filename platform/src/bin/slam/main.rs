//! The `slam` command: `slam run`, `slam eval GT EST`, `slam info DIR`, `slam synth`,
//! `slam map`, `slam sweep` and `slam track-object`.

mod dataset_args;
mod stderr;
mod sweep;
mod synth;
mod track_object;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use platform::dataset::info::DatasetInfo;
use platform::eval::loops::{
    MATCH_ANGLE_DEG, MATCH_DISTANCE, REVISIT_ANGLE_DEG, REVISIT_DISTANCE, REVISIT_MIN_GAP_S,
};
use platform::eval::{
    evaluate, loop_closures, read_latency, AteOptions, DeltaUnit, EvalOptions, IncrementOptions,
    LoopOptions, LoopResult, Loops, RpdConsecutiveOptions, RpdOptions, RpeConvention, RpeOptions,
    DEFAULT_MIN_DISTANCE, DEFAULT_POSE_JUMP_THRESHOLD,
};
use platform::export::plot::write_svg;
use platform::output::{prepare_file, prepare_optional};
use platform::trajectory::Trajectory;
use platform::Result;

use dataset_args::DatasetArgs;
use stderr::{print_warnings, progress_bar};
use sweep::BackendArg;

/// Visual SLAM on TUM RGB-D, KITTI and 7-Scenes data: evaluation and dataset tools.
#[derive(Debug, Parser)]
#[command(name = "slam", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate an estimated trajectory against ground truth (ATE, RPE, RPD over KITTI
    /// segments and AGH Eq. 10, consecutive-pose jumps, gaps and AirSim pose jumps; TUM format
    /// files), loop-closure precision and recall (--loops), and/or the frame latency and
    /// stage times of a `slam run` stats.csv (--stats).
    Eval(EvalArgs),
    /// Summarise a dataset folder: frames, duration, rate, gaps, ground-truth coverage.
    Info(InfoArgs),
    /// Render a synthetic RGB-D sequence with exact ground truth into a TUM folder.
    Synth(synth::SynthArgs),
    /// Track an RGB-D dataset (or, with no dataset, a built-in synthetic room): trajectory,
    /// keyframes, per-frame statistics, and ATE/RPE when there is ground truth.
    Run(RunArgs),
    /// Build an occupancy octree (OctoMap .bt) and a dense point cloud (PLY) of an RGB-D
    /// dataset, with tracked or ground-truth poses.
    Map(MapArgs),
    /// Render and track synthetic presets over many seeds and sizes: ATE median, worst and
    /// spread, frames lost, wrong poses and jumps per preset (a benchmark).
    Sweep(sweep::SweepArgs),
    /// Track an object in an OTB/TLP sequence folder (corners in its box, LK with
    /// re-purification, re-detection): boxes per frame, precision@20px, success AUC, time.
    TrackObject(track_object::TrackObjectArgs),
}

#[derive(Debug, clap::Args)]
struct MapArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// The octree, as an OctoMap binary tree file.
    #[arg(long, value_name = "FILE.bt")]
    out: PathBuf,
    /// Also write the voxel-filtered dense cloud of the keyframes (binary PLY).
    #[arg(long, value_name = "FILE.ply")]
    cloud: Option<PathBuf>,
    /// Octree cell side (and cloud voxel side), metres.
    #[arg(long, default_value_t = 0.05)]
    resolution: f32,
    /// Map with the dataset's ground-truth poses instead of tracking.
    #[arg(long)]
    gt_poses: bool,
    /// Rays longer than this only clear space, metres.
    #[arg(long, value_name = "M", default_value_t = 8.0)]
    max_range: f32,
    /// Use at most this many frames (N >= 1).
    #[arg(long, value_name = "N", value_parser = at_least_one)]
    frames: Option<usize>,
    /// Insert every K-th frame into the octree (K >= 1).
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = at_least_one)]
    frame_step: usize,
    /// Insert one pixel in S along each axis (S >= 1).
    #[arg(long, value_name = "S", default_value_t = 1, value_parser = at_least_one)]
    pixel_step: usize,
    /// Cast one ray per distinct end cell, to its centre, as OctoMap's insertPointCloud with
    /// discretize = true (faster on dense depth; default off, as OctoMap's).
    #[arg(long)]
    discretize: bool,
    /// With --gt-poses, the cloud's keyframes are every K-th frame (K >= 1).
    #[arg(long, value_name = "K", default_value_t = 10, value_parser = at_least_one)]
    keyframe_every: usize,
    /// Size of the octree's node pool, MiB (1 to 1048576).
    #[arg(long, value_name = "MIB", default_value_t = 256, value_parser = pool_mib)]
    pool_mib: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Output folder for trajectory.txt, keyframes.txt and stats.csv.
    #[arg(long, value_name = "DIR", default_value = "slam-run-out")]
    out: PathBuf,
    /// Process at most this many frames (N >= 1).
    #[arg(long, value_name = "N", value_parser = at_least_one)]
    frames: Option<usize>,
    /// Dynamic-point rejection (prior, triangle voting, grid-guided RANSAC on F, epipolar
    /// filter) between orientation culling and the gate.
    #[arg(long, value_enum, value_name = "on|off", default_value_t = OnOff::On)]
    dynamic_rejection: OnOff,
    /// The dynamic prior given to the tracker: none, or the dataset's masks of moving objects
    /// (mask.txt, as `slam synth` writes). Masks, when present, always measure the rejection.
    #[arg(long, value_enum, default_value_t = PriorArg::None)]
    dynamic_prior: PriorArg,
    /// The geometric gate between the rejection and the pose (default: homography, 8 px).
    #[arg(long, value_enum)]
    gate: Option<sweep::GateArg>,
    /// Frames a cell where a moving point was found stays free of keyframe points (default 15).
    #[arg(long, value_name = "FRAMES")]
    dynamic_cell_memory: Option<u8>,
    /// Neighbouring cells, in each direction, that such a cell also keeps free (default 0 with
    /// the local BA of `--backend local-ba` or `full`, else 1).
    #[arg(long, value_name = "CELLS")]
    dynamic_cell_dilation: Option<u8>,
    /// The share of the points given to the pose that must be its outliers on a frame before
    /// they mark cells free of keyframe points, 0 to 1 (default 0.05 with the local BA of
    /// `--backend local-ba` or `full`, else 0: every frame).
    #[arg(long, value_name = "FRACTION", value_parser = share_arg)]
    dynamic_outlier_share: Option<f64>,
    /// Keypoints a keyframe keeps at most, as ORB-SLAM's `nFeatures` (default 500 at 640x480
    /// with the full tracker, 200 with the embedded one; at most 1000 and 200).
    #[arg(long, value_name = "N")]
    features: Option<usize>,
    /// Also write every point the rejection saw, per frame, to this CSV file (frame,
    /// landmark, x, y, score, fate, on_mask).
    #[arg(long, value_name = "FILE.csv")]
    dynamic_points: Option<PathBuf>,
    /// The tracker: `full`, the host's at the dataset's size, or `embedded`, the Cortex-M7
    /// firmware's (320x240, 200 points per keyframe, 2 keyframes, 7x7 LK window), on frames
    /// scaled to 320x240 (640x480 datasets are halved, intrinsics too).
    #[arg(long, value_enum, default_value_t = ProfileArg::Full)]
    profile: ProfileArg,
    /// The back end, per keyframe: `off` (the tracker alone), `map` (keyframes share
    /// landmarks, nothing optimised), `local-ba` (the map and a local bundle adjustment of
    /// the newest keyframe's window) or `full` (local BA and loop closing; loops.txt lists
    /// the loops closed). Default `full`, or `off` with `--profile embedded` (the firmware
    /// runs the tracker alone). With the back end, trajectory.txt holds the
    /// refined poses, each frame placed by its keyframe's final pose (as ORB-SLAM2 writes it).
    #[arg(long, value_enum)]
    backend: Option<BackendArg>,
    /// Where the back end's keyframe work runs (association, local BA, loop closing): `on`,
    /// on a thread of its own while the next frame is read (as ORB-SLAM's local mapping; the
    /// results reach the tracker before it takes that frame), or `off`, on the frame path.
    /// Both give the same trajectory; the time per frame counts any wait for the thread.
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    backend_thread: OnOff,
    /// Track with one camera: points are triangulated (two-view initialisation, then new
    /// points from each keyframe), any depth images are ignored, and the ATE is aligned in
    /// Sim(3). A folder without depth images (KITTI) is always tracked this way.
    #[arg(long)]
    mono: bool,
    /// Start at this frame of the dataset (numbered from 0); `--frames` counts from it.
    #[arg(long, value_name = "N", default_value_t = 0)]
    first_frame: usize,
    /// Save the back end's keyframe map (keyframes, landmarks, descriptors, covisibility;
    /// versioned, with a CRC-32) to this file at the end of the run.
    #[arg(long, value_name = "FILE")]
    save_map: Option<PathBuf>,
    /// Start from the map saved in this file: the run first relocalises in it (frames before
    /// that have no pose) and then writes its poses in the map's world frame, so that two
    /// runs share one frame.
    #[arg(long, value_name = "FILE")]
    load_map: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// `--profile`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ProfileArg {
    /// The host tracker at the dataset's size.
    Full,
    /// The firmware's tracker at 320x240.
    Embedded,
}

/// `--dynamic-rejection`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

/// `--dynamic-prior`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PriorArg {
    /// No prior.
    None,
    /// The dataset's masks of moving objects.
    Mask,
}

/// A count flag that must be at least 1 (`slam run --frames`, `slam map --frames`,
/// `--frame-step`, `--pixel-step`, `--keyframe-every`).
fn at_least_one(s: &str) -> std::result::Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("expected an integer of at least 1, found 0".to_string()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("expected an integer of at least 1 ({e})")),
    }
}

/// The largest `--pool-mib`: 1 TiB, whose byte count fits a 64-bit `usize`.
const POOL_MIB_MAX: usize = 1 << 20;

/// `--pool-mib`: 1 to [`POOL_MIB_MAX`] MiB, and no more than the address space holds in bytes.
fn pool_mib(s: &str) -> std::result::Result<usize, String> {
    let max = POOL_MIB_MAX.min(usize::MAX >> 20);
    let range = || format!("expected a size in MiB from 1 to {max}");
    match s.parse::<usize>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        Ok(n) => Err(format!("{}, found {n}", range())),
        Err(e) => Err(format!("{} ({e})", range())),
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum UnitArg {
    /// Poses of the estimate.
    Frames,
    /// Seconds.
    Seconds,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ConventionArg {
    /// Every pair (i, i + delta), the last pose included, and E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j):
    /// the TUM paper's definition, as evo_rpe --all_pairs.
    Paper,
    /// TUM's evaluate_rpe.py step for step: pairs ending at the last pose are dropped, and its
    /// literal product (P_j^-1 P_i)^-1 (Q_j^-1 Q_i).
    TumScript,
}

#[derive(Debug, clap::Args)]
struct EvalArgs {
    /// Ground-truth trajectory (timestamp tx ty tz qx qy qz qw); may be left out with --stats.
    #[arg(required_unless_present = "stats", requires = "est")]
    gt: Option<PathBuf>,
    /// Estimated trajectory (same format).
    #[arg(required_unless_present = "stats")]
    est: Option<PathBuf>,
    /// Align in Sim(3) (with scale) instead of SE(3), for monocular estimates.
    #[arg(long)]
    scale: bool,
    /// RPE delta between the two poses of a pair: a whole number of poses of the estimate
    /// (1 to its length less one), or seconds with --delta-unit seconds (up to its duration).
    #[arg(long, default_value_t = 1.0)]
    delta: f64,
    /// Unit of --delta.
    #[arg(long, value_enum, default_value = "frames")]
    delta_unit: UnitArg,
    /// Largest timestamp difference of an associated pair, seconds.
    #[arg(long, default_value_t = 0.02)]
    max_diff: f64,
    /// Time offset added to the estimate's stamps, seconds.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    offset: f64,
    /// Which RPE pairs are compared and how the error is multiplied out.
    #[arg(long, value_enum, default_value = "paper")]
    rpe_convention: ConventionArg,
    /// RPD segment lengths along the ground-truth path, metres (repeat or comma-separate);
    /// default: KITTI's 100..800 m scaled by a power of ten to fit the path.
    #[arg(long = "rpd-distance", value_name = "M", value_delimiter = ',')]
    rpd_distance: Vec<f64>,
    /// A consecutive-pose step longer than this is flagged as a jump, metres.
    #[arg(long, value_name = "M", default_value_t = 0.10)]
    jump_trans: f64,
    /// A consecutive-pose rotation larger than this is flagged as a jump, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 10.0)]
    jump_rot: f64,
    /// A consecutive-pose interval longer than this many median intervals is a time gap.
    #[arg(long, value_name = "K", default_value_t = 2.0)]
    gap_factor: f64,
    /// A consecutive pair whose pose jump (AirSim study metric: |dp| in metres plus
    /// min(|q1 - q2|, |q1 + q2|)) exceeds this is flagged.
    #[arg(long, value_name = "J", default_value_t = DEFAULT_POSE_JUMP_THRESHOLD)]
    pose_jump_threshold: f64,
    /// RPD (AGH Eq. 10) skips (and counts) consecutive steps whose ground-truth distance is
    /// below this, metres: the ratio is undefined or noise when the camera stands still.
    #[arg(long, value_name = "M", default_value_t = DEFAULT_MIN_DISTANCE)]
    rpd_min_step: f64,
    /// Also report the frame latency (FPL, AGH Eq. 12: mean, median, p99 of total_ms) and the
    /// time share of each tracker stage (every *_ms column) of this `slam run` stats.csv.
    #[arg(long, value_name = "stats.csv")]
    stats: Option<PathBuf>,
    /// Also judge the loop closures of this file: one closure a line, `t_query t_match` (the
    /// stamps in seconds of the querying keyframe and of the older keyframe it matched; `#`
    /// lines are comments; an empty file: no loop closed). A closure is a true positive when
    /// the ground truth at its two stamps is within --loop-distance and --loop-angle; prints
    /// detections, true and false positives, precision, the keyframes with a revisit and the
    /// recall.
    #[arg(long, value_name = "FILE", requires = "est")]
    loops: Option<PathBuf>,
    /// The keyframe trajectory (TUM format) whose poses are the keyframes of --loops' recall
    /// (default: every pose of EST).
    #[arg(long, value_name = "FILE", requires = "loops")]
    keyframes: Option<PathBuf>,
    /// A keyframe has a revisit when its ground truth is within this distance of the ground
    /// truth at least --revisit-gap earlier, metres.
    #[arg(long, value_name = "M", default_value_t = REVISIT_DISTANCE)]
    revisit_distance: f64,
    /// ... and within this rotation, degrees.
    #[arg(long, value_name = "DEG", default_value_t = REVISIT_ANGLE_DEG)]
    revisit_angle: f64,
    /// ... this long earlier at least, seconds.
    #[arg(long, value_name = "S", default_value_t = REVISIT_MIN_GAP_S)]
    revisit_gap: f64,
    /// A loop closure is a true positive when the ground truth at its two stamps is within
    /// this distance, metres.
    #[arg(long, value_name = "M", default_value_t = MATCH_DISTANCE)]
    loop_distance: f64,
    /// ... and within this rotation, degrees.
    #[arg(long, value_name = "DEG", default_value_t = MATCH_ANGLE_DEG)]
    loop_angle: f64,
    /// Also draw the aligned trajectories from above and the ATE over time into this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct InfoArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Read the lists only: do not decode the frames (by default every frame is decoded and
    /// checked as `slam run` reads it, and the first that cannot be used is an error).
    #[arg(long)]
    lists_only: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

fn eval(args: &EvalArgs) -> Result<()> {
    let latency = args.stats.as_deref().map(read_latency).transpose()?;
    let (Some(gt_path), Some(est_path)) = (&args.gt, &args.est) else {
        // Only --stats (clap asks for both trajectories otherwise).
        let Some(latency) = latency else {
            return Err(platform::error::Error::data(
                "slam eval needs GT and EST trajectories, or --stats",
            ));
        };
        return if args.json {
            emit(&format!(
                "{:#}\n",
                serde_json::json!({ "latency": latency.to_json() })
            ))
        } else {
            emit(&format!("{latency}"))
        };
    };
    let plot_folders = prepare_optional(args.plot.as_deref(), "--plot")?;
    let (gt, gt_warnings) = Trajectory::read_tum_with_warnings(gt_path)?;
    let (est, est_warnings) = Trajectory::read_tum_with_warnings(est_path)?;
    print_warnings(&gt_warnings, 10);
    print_warnings(&est_warnings, 10);
    let options = EvalOptions {
        ate: AteOptions {
            max_difference: args.max_diff,
            offset: args.offset,
            with_scale: args.scale,
        },
        rpe: RpeOptions {
            delta: args.delta,
            unit: match args.delta_unit {
                UnitArg::Frames => DeltaUnit::Frames,
                UnitArg::Seconds => DeltaUnit::Seconds,
            },
            offset: args.offset,
            scale: 1.0,
            convention: match args.rpe_convention {
                ConventionArg::Paper => RpeConvention::Paper,
                ConventionArg::TumScript => RpeConvention::TumScript,
            },
        },
        rpd: RpdOptions {
            distances: args.rpd_distance.clone(),
            ..RpdOptions::default()
        },
        increments: IncrementOptions {
            jump_trans: args.jump_trans,
            jump_rot: args.jump_rot.to_radians(),
            gap_factor: args.gap_factor,
            pose_jump_threshold: args.pose_jump_threshold,
            ..IncrementOptions::default()
        },
        rpd_consecutive: RpdConsecutiveOptions {
            min_distance: args.rpd_min_step,
            ..RpdConsecutiveOptions::default()
        },
    };
    let report = evaluate(&gt, &est, &options)?;
    let loops = match &args.loops {
        Some(path) => Some(eval_loops(args, path, &gt, &est)?),
        None => None,
    };
    if let Some(path) = &args.plot {
        let view = write_svg(path, &gt, &est, &report.ate)?;
        let axes = ["x", "y", "z"];
        eprintln!(
            "wrote {} (top view {}-{})",
            path.display(),
            axes[view.axes.0],
            axes[view.axes.1]
        );
    }
    plot_folders.keep();
    if args.json {
        let mut j = report.to_json();
        if let Some(l) = &latency {
            j["latency"] = l.to_json();
        }
        if let Some(l) = &loops {
            j["loops"] = l.to_json();
        }
        emit(&format!("{j:#}\n"))
    } else {
        let mut text = format!("{report}");
        if let Some(l) = &loops {
            text.push_str(&format!("\n{l}"));
        }
        if let Some(l) = &latency {
            text.push_str(&format!("\n{l}"));
        }
        emit(&text)
    }
}

/// `slam eval --loops`: the detections of the loops file against the ground truth, over the
/// keyframes of `--keyframes` (or every pose of the estimate).
fn eval_loops(
    args: &EvalArgs,
    path: &std::path::Path,
    gt: &Trajectory,
    est: &Trajectory,
) -> Result<LoopResult> {
    for (flag, v) in [
        ("--revisit-distance", args.revisit_distance),
        ("--revisit-angle", args.revisit_angle),
        ("--loop-distance", args.loop_distance),
        ("--loop-angle", args.loop_angle),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(platform::error::Error::data(format!(
                "{flag} expects a positive number, got {v}"
            )));
        }
    }
    if !(args.revisit_gap.is_finite() && args.revisit_gap >= 0.0) {
        return Err(platform::error::Error::data(format!(
            "--revisit-gap expects a number of seconds >= 0, got {}",
            args.revisit_gap
        )));
    }
    let loops = Loops::read(path)?;
    let keyframes = match &args.keyframes {
        Some(k) => {
            let (kf, warnings) = Trajectory::read_tum_with_warnings(k)?;
            print_warnings(&warnings, 10);
            kf.stamps()
        }
        None => est.stamps(),
    };
    let options = LoopOptions {
        revisit_distance: args.revisit_distance,
        revisit_angle: args.revisit_angle.to_radians(),
        revisit_min_gap: args.revisit_gap,
        match_distance: args.loop_distance,
        match_angle: args.loop_angle.to_radians(),
        max_difference: args.max_diff,
        offset: args.offset,
    };
    loop_closures(gt, &keyframes, &loops, &options)
}

/// Writes command output to stdout. A closed pipe (`slam info D | head`) ends the output
/// quietly instead of panicking as `println!` would.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(platform::error::Error::io(
            std::path::Path::new("<stdout>"),
            e,
        )),
        Ok(()) => Ok(()),
    }
}

fn info(args: &InfoArgs) -> Result<()> {
    let dataset = args.dataset.open()?;
    print_warnings(&dataset.warnings, 10);
    if !args.lists_only {
        let bar = progress_bar(dataset.len() as u64);
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        dataset.check_frames(threads, &mut |i, _| bar.set_position(i as u64))?;
        bar.finish_and_clear();
    }
    let info = DatasetInfo::of(&dataset);
    if args.json {
        emit(&format!("{:#}\n", info.to_json()))
    } else {
        emit(&format!(
            "folder            {}\n{info}\n",
            dataset.root.display()
        ))
    }
}

/// Renders the built-in synthetic room (preset room-static, 300 frames at 640x480, seed 1)
/// into a temporary folder and returns it.
fn builtin_sequence() -> Result<PathBuf> {
    use platform::synth::scene::Scene;
    use platform::synth::{write_sequence, SynthOptions, Synthesizer};
    let dir = std::env::temp_dir().join(format!("slam-run-room-static-{}", std::process::id()));
    eprintln!(
        "no dataset given: rendering the built-in room-static sequence (300 frames, 640x480) into {}",
        dir.display()
    );
    let synth = Synthesizer::new(Scene::preset("room-static")?, Some(640), Some(480), 1, None)?;
    let options = SynthOptions {
        frames: 300,
        out: dir.clone(),
        threads: 2,
        preview: None,
        // The folder is this process's own.
        force: true,
    };
    write_sequence(&synth, &options, &mut |_| {})?;
    Ok(dir)
}

fn run(args: &RunArgs) -> Result<()> {
    use std::io::IsTerminal;
    let out_folders = platform::run::prepare_outputs(&args.out)?;
    let points_folders = prepare_optional(args.dynamic_points.as_deref(), "--dynamic-points")?;
    let given =
        args.dataset.dir.is_some() || args.dataset.dataset.is_some() || args.dataset.tum.is_some();
    let (dataset, temp) = if given {
        (args.dataset.open()?, None)
    } else {
        let dir = builtin_sequence()?;
        let mut a = DatasetArgs {
            dir: Some(dir.clone()),
            dataset: None,
            tum: None,
            camera: args.dataset.camera.clone(),
        };
        a.dir = Some(dir.clone());
        (a.open()?, Some(dir))
    };
    print_warnings(&dataset.warnings, 10);
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(dataset.len() as u64),
        if std::io::stderr().is_terminal() {
            indicatif::ProgressDrawTarget::stderr()
        } else {
            indicatif::ProgressDrawTarget::hidden()
        },
    );
    let options = platform::run::RunOptions {
        max_frames: args.frames,
        dynamic_rejection: args.dynamic_rejection == OnOff::On,
        gate: args.gate.map(|g| g.gate()),
        mask_prior: args.dynamic_prior == PriorArg::Mask,
        keep_points: args.dynamic_points.is_some(),
        cell_memory_frames: args.dynamic_cell_memory,
        cell_dilation: args.dynamic_cell_dilation,
        pose_outlier_share: args.dynamic_outlier_share,
        max_features: args.features,
        profile: match args.profile {
            ProfileArg::Full => platform::profile::Profile::Full,
            ProfileArg::Embedded => platform::profile::Profile::Embedded,
        },
        backend: match (args.backend, args.profile) {
            (None, ProfileArg::Embedded) => None,
            (None, ProfileArg::Full) => BackendArg::Full.choice(),
            (Some(b), _) => b.choice(),
        }
        .map(|c| platform::backend::BackendChoice {
            worker_thread: args.backend_thread == OnOff::On,
            ..c
        }),
        maps: platform::run::MapFiles {
            load: args.load_map.clone(),
            save: args.save_map.clone(),
        },
        first_frame: args.first_frame,
        monocular: args.mono,
    };
    let summary =
        platform::run::run_dataset(&dataset, &options, &mut |i, _| bar.set_position(i as u64))?;
    bar.finish_and_clear();
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    let mut files = platform::run::write_outputs(&summary, &args.out)?;
    if let Some(p) = &args.save_map {
        files.push(p.clone());
    }
    if let Some(p) = &args.dynamic_points {
        files.push(platform::run::write_points(&summary, p)?);
    }
    out_folders.keep();
    points_folders.keep();
    if let Some(dir) = temp {
        let _ = std::fs::remove_dir_all(dir);
    }
    let (median, p99) = summary.time_percentiles_ms();
    let n = summary.frames.len();
    let tracked = summary.trajectory.len();
    // Points each stage of the rejection removed, over the frames tracked by flow.
    let (mut by_prior, mut by_voting, mut by_epipolar) = (0usize, 0usize, 0usize);
    for c in summary.frames.iter().map(|f| &f.output.counts) {
        by_prior += c.after_orientation.saturating_sub(c.after_prior);
        by_voting += c.after_prior.saturating_sub(c.after_voting);
        by_epipolar += c.after_voting.saturating_sub(c.after_epipolar);
    }
    let rejection = summary.rejection();
    let profile_name = match args.profile {
        ProfileArg::Full => "full",
        ProfileArg::Embedded => "embedded (320x240, the firmware's tracker)",
    };
    if args.json {
        let mut j = serde_json::json!({
            "dataset": dataset.root.display().to_string(),
            "frames": n,
            "with_pose": tracked,
            "lost": summary.lost(),
            "keyframes": summary.keyframes.len(),
            "time_per_frame_ms": { "median": median, "p99": p99 },
            "profile": profile_name,
            "backend": summary.backend.map(|b| serde_json::json!({
                "keyframes": b.keyframes,
                "association_rate": b.association_rate(),
                "local_ba": b.local_ba,
                "detached": b.detached,
                "excluded_by_credibility": b.excluded_by_credibility,
                "beyond_huber": b.beyond_huber,
                "rejected_landmarks": b.rejected,
                "retired_keyframes": b.retired,
                "loop_searches": b.loop_searches,
                "loops_closed": b.loops_closed,
                "slowest_loop_ms": 1e3 * b.slowest_loop_seconds,
                "ms_per_keyframe": if b.keyframes > 0 { 1e3 * b.seconds / b.keyframes as f64 } else { 0.0 },
                "map_relocalisation": b.map_relocalisation.map(|m| serde_json::json!({
                    "loaded_keyframes": m.loaded.0,
                    "loaded_landmarks": m.loaded.1,
                    "loaded_observations": m.loaded.2,
                    "attempts": m.attempts,
                    "stamp": m.stamp,
                    "matched_keyframe": m.last.matched_keyframe,
                    "matches": m.last.matches,
                    "inliers": m.last.inliers,
                    "ms": 1e3 * m.seconds,
                })),
            })),
            "dynamic_rejection": {
                "enabled": options.dynamic_rejection,
                "removed": { "prior": by_prior, "voting": by_voting, "epipolar": by_epipolar },
            },
            "outputs": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        });
        if let Some(t) = &rejection {
            j["dynamic_rejection"]["against_masks"] = serde_json::json!({
                "frames": t.frames,
                "points": t.points,
                "on_mask": t.on_mask,
                "removed": t.removed,
                "removed_on_mask": t.removed_on_mask,
                "precision": t.precision(),
                "recall": t.recall(),
                "voting_precision": t.voting_precision(),
                "voting_recall": t.voting_recall(),
            });
        }
        if let Some(r) = &summary.report {
            j["ate_m"] = serde_json::json!({ "rmse": r.ate.stats.rmse, "mean": r.ate.stats.mean, "median": r.ate.stats.median, "max": r.ate.stats.max, "pairs": r.ate.stats.count });
            j["rpe"] = serde_json::json!({ "trans_rmse_m": r.rpe.trans.rmse, "rot_rmse_deg": r.rpe.rot.rmse.to_degrees() });
        }
        emit(&format!("{j:#}\n"))
    } else {
        let mut s = format!(
            "dataset           {}\nprofile           {profile_name}\nframes            {n} ({tracked} with a pose, {} lost)\nkeyframes         {}\ntime per frame    median {median:.2} ms, p99 {p99:.2} ms\n",
            dataset.root.display(),
            summary.lost(),
            summary.keyframes.len()
        );
        if summary.monocular {
            s += &monocular_line(&summary);
        }
        match &summary.backend {
            Some(b) => {
                s += &format!(
                    "back end          {} keyframes, {:.1}% of their points associated, {} local BAs, {:.2} ms per keyframe, {} observations detached, {} keyframes retired\nloops             {} closed in {} searches (slowest correction {:.1} ms)\n",
                    b.keyframes,
                    100.0 * b.association_rate(),
                    b.local_ba,
                    if b.keyframes > 0 { 1e3 * b.seconds / b.keyframes as f64 } else { 0.0 },
                    b.detached,
                    b.retired,
                    b.loops_closed,
                    b.loop_searches,
                    1e3 * b.slowest_loop_seconds
                );
                if let Some(m) = &b.map_relocalisation {
                    let (k, l, o) = m.loaded;
                    s += &format!(
                        "loaded map        {k} keyframes, {l} landmarks, {o} observations
"
                    );
                    s += &match m.stamp {
                        Some(t) => format!(
                            "relocalised       at t = {t:.6} after {} attempt{} ({} inliers of {} matches, {:.1} ms in all); poses are in the map's world frame\n",
                            m.attempts,
                            if m.attempts == 1 { "" } else { "s" },
                            m.last.inliers,
                            m.last.matches,
                            1e3 * m.seconds
                        ),
                        None => format!(
                            "relocalised       never, in {} attempts (the last: {} inliers of {} matches): no frame has a pose\n",
                            m.attempts, m.last.inliers, m.last.matches
                        ),
                    };
                }
            }
            None => s += "back end          off\n",
        }
        if let Some(p) = &args.save_map {
            let bytes = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
            s += &format!("map saved         {} ({bytes} bytes)\n", p.display());
        }
        if options.dynamic_rejection {
            s += &format!(
                "dynamic points    removed {by_prior} by the prior, {by_voting} by voting, {by_epipolar} by the epipolar filter\n"
            );
        } else {
            s += "dynamic points    rejection off\n";
        }
        if let Some(t) = &rejection {
            let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.1}%", 100.0 * v));
            s += &format!(
                "against masks     precision {}, recall {} ({} of {} points on moving objects removed, {} removed in all; voting alone: precision {}, recall {})\n",
                pct(t.precision()),
                pct(t.recall()),
                t.removed_on_mask,
                t.on_mask,
                t.removed,
                pct(t.voting_precision()),
                pct(t.voting_recall()),
            );
        }
        match &summary.report {
            Some(r) => {
                let alignment = if summary.monocular {
                    format!("ATE (Sim(3), scale {:.4})", r.ate.alignment.scale)
                } else {
                    "ATE (SE(3))".to_string()
                };
                s += &format!(
                    "{alignment:<18}rmse {:.4} m, mean {:.4} m, max {:.4} m over {} pairs\nRPE (1 frame)     trans rmse {:.4} m, rot rmse {:.3} deg\n",
                    r.ate.stats.rmse,
                    r.ate.stats.mean,
                    r.ate.stats.max,
                    r.ate.stats.count,
                    r.rpe.trans.rmse,
                    r.rpe.rot.rmse.to_degrees()
                );
            }
            None => {
                s += &format!(
                    "ATE               {}\n",
                    summary
                        .not_evaluated
                        .as_deref()
                        .unwrap_or("no ground truth")
                );
            }
        }
        for f in &files {
            s += &format!("wrote             {}\n", f.display());
        }
        emit(&s)
    }
}

fn map(args: &MapArgs) -> Result<()> {
    use platform::mapping::{check_options, run_map, MapOptions};
    let options = MapOptions {
        octree: slam_core::config::OctreeConfig {
            resolution_m: args.resolution,
            max_range_m: args.max_range,
            ..slam_core::config::OctreeConfig::default()
        },
        gt_poses: args.gt_poses,
        max_frames: args.frames,
        frame_step: args.frame_step,
        pixel_step: args.pixel_step,
        keyframe_every: args.keyframe_every,
        cloud_voxel_m: f64::from(args.resolution),
        pool_bytes: args.pool_mib << 20,
        discretize: args.discretize,
        ..MapOptions::default()
    };
    // The flags and output paths before the dataset (run_map checks them again).
    check_options(&options)?;
    let out_folders = prepare_file(&args.out, "--out")?;
    let cloud_folders = prepare_optional(args.cloud.as_deref(), "--cloud")?;
    let dataset = args.dataset.open()?;
    print_warnings(&dataset.warnings, 10);
    let bar = progress_bar(dataset.len() as u64);
    let s = run_map(
        &dataset,
        &options,
        &args.out,
        args.cloud.as_deref(),
        &mut |what, i, n| {
            bar.set_message(what.to_string());
            bar.set_length(n as u64);
            bar.set_position(i as u64);
        },
    )?;
    bar.finish_and_clear();
    out_folders.keep();
    cloud_folders.keep();
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    // A reduction against an empty cloud means nothing: none then.
    let pct = |a: usize, b: usize| (b > 0).then(|| 100.0 * (1.0 - a as f64 / b as f64));
    let pct_text =
        |p: Option<f64>| p.map_or("n/a (empty cloud)".to_string(), |p| format!("{p:.2} %"));
    let per_node = s.stats.pool_bytes_used as f64 / s.stats.nodes.max(1) as f64;
    let pps = s.points_inserted as f64 / s.insert_seconds.max(1e-9);
    if args.json {
        let j = serde_json::json!({
            "dataset": dataset.root.display().to_string(),
            "poses": s.pose_source,
            "frames": s.frames,
            "frames_inserted": s.frames_inserted,
            "points_inserted": s.points_inserted,
            "insert_seconds": s.insert_seconds,
            "points_per_second": pps,
            "refused_updates": s.refused,
            "octree": {
                "resolution_m": args.resolution,
                "nodes": s.stats.nodes,
                "leaves": s.stats.leaves,
                "inner_blocks": s.stats.inner_blocks,
                "leaf_blocks": s.stats.leaf_blocks,
                "memory_bytes": s.stats.pool_bytes_used,
                "bytes_per_node": per_node,
                "ml_nodes": s.stats_ml.nodes,
                "ml_memory_bytes": s.stats_ml.pool_bytes_used,
                "bt_bytes": s.bt_bytes,
            },
            "cloud": {
                "keyframes": s.keyframes,
                "raw_points": s.cloud_raw_points,
                "raw_bytes": s.cloud_raw_bytes(),
                "filtered_points": s.cloud_points,
                "filtered_bytes": s.cloud_bytes(),
                "ply_bytes": s.ply_bytes,
            },
            "reduction_percent": {
                "memory_vs_raw_cloud": pct(s.stats.pool_bytes_used, s.cloud_raw_bytes()),
                "bt_vs_raw_cloud": pct(s.bt_bytes, s.cloud_raw_bytes()),
                "memory_vs_filtered_cloud": pct(s.stats.pool_bytes_used, s.cloud_bytes()),
            },
            "outputs": s.outputs.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        });
        return emit(&format!("{j:#}\n"));
    }
    let mut t = format!(
        "dataset           {}\nposes             {}\nframes            {} ({} inserted, {} points)\n\
         insertion         {:.2} s, {:.0} points/s\n\
         octree            {} nodes ({} leaves), {} bytes in memory ({per_node:.2} B/node), {} refused updates\n\
         max-likelihood    {} nodes; .bt file {} bytes\n\
         dense cloud       {} keyframes, {} points ({} bytes), voxel-filtered {} points ({} bytes)\n\
         reduction         octree memory vs raw cloud {}, .bt vs raw cloud {}, octree memory vs filtered cloud {}\n",
        dataset.root.display(),
        s.pose_source,
        s.frames,
        s.frames_inserted,
        s.points_inserted,
        s.insert_seconds,
        pps,
        s.stats.nodes,
        s.stats.leaves,
        s.stats.pool_bytes_used,
        s.refused,
        s.stats_ml.nodes,
        s.bt_bytes,
        s.keyframes,
        s.cloud_raw_points,
        s.cloud_raw_bytes(),
        s.cloud_points,
        s.cloud_bytes(),
        pct_text(pct(s.stats.pool_bytes_used, s.cloud_raw_bytes())),
        pct_text(pct(s.bt_bytes, s.cloud_raw_bytes())),
        pct_text(pct(s.stats.pool_bytes_used, s.cloud_bytes())),
    );
    for f in &s.outputs {
        t += &format!("wrote             {}\n", f.display());
    }
    emit(&t)
}

/// A share from 0 to 1 (`--dynamic-outlier-share`).
fn share_arg(v: &str) -> std::result::Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if (0.0..=1.0).contains(&s) => Ok(s),
        _ => Err(format!(
            "'{v}': expected a share from 0 to 1, for example 0.05"
        )),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Eval(a) => eval(a),
        Command::Info(a) => info(a),
        Command::Synth(a) => synth::run(a),
        Command::Run(a) => run(a),
        Command::Map(a) => map(a),
        Command::Sweep(a) => sweep::run(a),
        Command::TrackObject(a) => track_object::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The `monocular` line of `slam run`'s report: where the two-view initialisation happened,
/// or why it has not.
fn monocular_line(summary: &platform::run::RunSummary) -> String {
    let first = summary
        .frames
        .iter()
        .find(|f| f.output.world_from_camera.is_some());
    match first {
        Some(f) => format!(
            "monocular         initialised at frame {} with {} points (scale arbitrary: the first map's median depth is 1)\n",
            f.index, f.output.counts.triangulated
        ),
        None => {
            let last = summary
                .frames
                .iter()
                .rev()
                .find_map(|f| f.output.initialisation)
                .map_or("no frame", |w| w.name());
            format!(
                "monocular         still initialising after {} frames (the last: {last}): no pose, no map\n",
                summary.frames.len()
            )
        }
    }
}
