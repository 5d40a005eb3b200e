//! The `slam` command: `slam run`, `slam eval GT EST`, `slam info DIR` and `slam synth`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use platform::cli::{print_warnings, DatasetArgs};
use platform::dataset::info::DatasetInfo;
use platform::eval::{
    evaluate, AteOptions, DeltaUnit, EvalOptions, IncrementOptions, RpdOptions, RpeConvention,
    RpeOptions,
};
use platform::export::plot::write_svg;
use platform::trajectory::Trajectory;
use platform::Result;

/// Visual SLAM on TUM RGB-D, KITTI and 7-Scenes data: evaluation and dataset tools.
#[derive(Debug, Parser)]
#[command(name = "slam", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate an estimated trajectory against ground truth (ATE, RPE, RPD, consecutive-pose
    /// jumps and gaps; TUM format files).
    Eval(EvalArgs),
    /// Summarise a dataset folder: frames, duration, rate, gaps, ground-truth coverage.
    Info(InfoArgs),
    /// Render a synthetic RGB-D sequence with exact ground truth into a TUM folder.
    Synth(platform::synth::cli::SynthArgs),
    /// Track an RGB-D dataset (or, with no dataset, a built-in synthetic room): trajectory,
    /// keyframes, per-frame statistics, and ATE/RPE when there is ground truth.
    Run(RunArgs),
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Output folder for trajectory.txt, keyframes.txt and stats.csv.
    #[arg(long, value_name = "DIR", default_value = "slam-run-out")]
    out: PathBuf,
    /// Process at most this many frames.
    #[arg(long, value_name = "N")]
    frames: Option<usize>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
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
    /// E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), the TUM paper's and evo's.
    Paper,
    /// The literal product of TUM's evaluate_rpe.py.
    TumScript,
}

#[derive(Debug, clap::Args)]
struct EvalArgs {
    /// Ground-truth trajectory (timestamp tx ty tz qx qy qz qw).
    gt: PathBuf,
    /// Estimated trajectory (same format).
    est: PathBuf,
    /// Align in Sim(3) (with scale) instead of SE(3), for monocular estimates.
    #[arg(long)]
    scale: bool,
    /// RPE delta between the two poses of a pair.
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
    /// How the RPE error is multiplied out.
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
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

fn eval(args: &EvalArgs) -> Result<()> {
    let (gt, gt_warnings) = Trajectory::read_tum_with_warnings(&args.gt)?;
    let (est, est_warnings) = Trajectory::read_tum_with_warnings(&args.est)?;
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
            ..IncrementOptions::default()
        },
    };
    let report = evaluate(&gt, &est, &options)?;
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
    if args.json {
        emit(&format!("{:#}\n", report.to_json()))
    } else {
        emit(&format!("{report}"))
    }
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
    };
    write_sequence(&synth, &options, &mut |_| {})?;
    Ok(dir)
}

fn run(args: &RunArgs) -> Result<()> {
    use std::io::IsTerminal;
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
    let summary = platform::run::run_dataset(&dataset, args.frames, &mut |i, _| {
        bar.set_position(i as u64)
    })?;
    bar.finish_and_clear();
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    let files = platform::run::write_outputs(&summary, &args.out)?;
    if let Some(dir) = temp {
        let _ = std::fs::remove_dir_all(dir);
    }
    let (median, p99) = summary.time_percentiles_ms();
    let n = summary.frames.len();
    let tracked = summary.trajectory.len();
    if args.json {
        let mut j = serde_json::json!({
            "dataset": dataset.root.display().to_string(),
            "frames": n,
            "with_pose": tracked,
            "lost": summary.lost(),
            "keyframes": summary.keyframes.len(),
            "time_per_frame_ms": { "median": median, "p99": p99 },
            "outputs": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        });
        if let Some(r) = &summary.report {
            j["ate_m"] = serde_json::json!({ "rmse": r.ate.stats.rmse, "mean": r.ate.stats.mean, "median": r.ate.stats.median, "max": r.ate.stats.max, "pairs": r.ate.stats.count });
            j["rpe"] = serde_json::json!({ "trans_rmse_m": r.rpe.trans.rmse, "rot_rmse_deg": r.rpe.rot.rmse.to_degrees() });
        }
        emit(&format!("{j:#}\n"))
    } else {
        let mut s = format!(
            "dataset           {}\nframes            {n} ({tracked} with a pose, {} lost)\nkeyframes         {}\ntime per frame    median {median:.2} ms, p99 {p99:.2} ms\n",
            dataset.root.display(),
            summary.lost(),
            summary.keyframes.len()
        );
        match &summary.report {
            Some(r) => {
                s += &format!(
                    "ATE (SE(3))       rmse {:.4} m, mean {:.4} m, max {:.4} m over {} pairs\nRPE (1 frame)     trans rmse {:.4} m, rot rmse {:.3} deg\n",
                    r.ate.stats.rmse,
                    r.ate.stats.mean,
                    r.ate.stats.max,
                    r.ate.stats.count,
                    r.rpe.trans.rmse,
                    r.rpe.rot.rmse.to_degrees()
                );
            }
            None => s += "ATE               no ground truth\n",
        }
        for f in &files {
            s += &format!("wrote             {}\n", f.display());
        }
        emit(&s)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Eval(a) => eval(a),
        Command::Info(a) => info(a),
        Command::Synth(a) => platform::synth::cli::run(a),
        Command::Run(a) => run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
