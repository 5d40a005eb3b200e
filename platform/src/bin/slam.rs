//! The `slam` command: `slam eval GT EST` and `slam info DIR`.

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Eval(a) => eval(a),
        Command::Info(a) => info(a),
        Command::Synth(a) => platform::synth::cli::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
