//! The `slam sweep` subcommand: the tracker over presets x sizes x feature caps x seeds of the
//! renderer, with a summary table (Markdown), CSV files of every case and every frame, and the
//! synthetic-evaluation study's cells (CSV, Markdown and a plot of ATE against the feature
//! cap).

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use platform::error::{Error, Result};
use platform::run::{BackendChoice, RunOptions, HOST_MAX_POINTS};
use platform::sweep::{
    aspect_warning, cases_csv, cells, cells_csv, cells_markdown, cells_svg, frames_csv, run_sweep,
    summarise, summary_markdown, CameraChoice, SweepCase, SweepSettings, STUDY_CAMERA,
};
use slam_core::backend::BackendMode;
use slam_core::geometry::RansacConfig;
use slam_core::tracking::GeometricGate;

/// Arguments of `slam sweep`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// Presets, comma-separated; `NAME:still` is the preset's static twin (its people and
    /// fans left out, as `slam synth --without-moving`).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "room-static,corridor-fast,room-dynamic"
    )]
    pub presets: Vec<String>,
    /// Seeds: a range `A-B` or a comma-separated list.
    #[arg(long, default_value = "1-20", value_parser = seeds)]
    pub seeds: SeedList,
    /// Frame sizes `WxH`, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "640x480,320x240", value_parser = size)]
    pub sizes: Vec<(u32, u32)>,
    /// Frames rendered per case.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(3..))]
    pub frames: u32,
    /// Kidnapping: play frames 0..=A, then B.. (for example 100:250).
    #[arg(long, value_name = "A:B", value_parser = kidnap)]
    pub kidnap: Option<(usize, usize)>,
    /// The plausibility check: enforced (on) or only measured (observe), for choosing its
    /// rules from frames.csv.
    #[arg(long, value_enum, default_value_t = CheckMode::On)]
    pub plausibility: CheckMode,
    /// Keypoints per keyframe, comma-separated: each is an axis value of the sweep (for
    /// example 100,200,300,500,1000), 16 to the host tracker's capacity of 1000 (default: the
    /// tracker's, 500).
    #[arg(long, value_name = "N,...", value_delimiter = ',', value_parser = feature_cap)]
    pub max_features: Vec<usize>,
    /// Track monocularly, as `slam run --mono`: no depth, points triangulated (two-view
    /// initialisation), the ATE aligned in Sim(3).
    #[arg(long)]
    pub mono: bool,
    /// The camera: `scene`, the preset's own (fx = 525 px at 640x480, non-square pixels at
    /// 16:9), or `study`, the synthetic-evaluation study's 23.76 x 13.365 mm film with
    /// f = 11.9 mm (fx = width * f / film width: 256.4 px at 512x288, 128.2 px at 256x144).
    #[arg(long, value_enum, default_value_t = CameraArg::Scene)]
    pub camera: CameraArg,
    /// The back end, as `slam run --backend`: `off` (the tracker alone, the default of the
    /// sweep), `map`, `local-ba` or `full` (local BA and loop closing, `slam run`'s default).
    #[arg(long, value_enum, default_value_t = BackendArg::Off)]
    pub backend: BackendArg,
    /// Lucas-Kanade window radius, 1 to 10 pixels (default: the tracker's, 10 for 21x21).
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u32).range(1..=10))]
    pub lk_radius: Option<u32>,
    /// The geometric gate between flow and pose (default: the tracker's).
    #[arg(long, value_enum)]
    pub gate: Option<GateArg>,
    /// Cases run at once (each on one thread).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: u32,
    /// Output folder for summary.md, cases.csv, frames.csv, cells.csv, cells.md and
    /// ate_vs_features.svg (created when missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `--plausibility`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CheckMode {
    /// Poses that fail a rule are refused (the frame is Lost).
    On,
    /// The rules are measured, no pose is refused.
    Observe,
}

/// `--camera`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraArg {
    /// The scene's own `[camera]` film and focal length.
    Scene,
    /// The synthetic-evaluation study's: film 23.76 x 13.365 mm, f = 11.9 mm.
    Study,
}

impl CameraArg {
    /// The camera.
    pub fn camera(self) -> CameraChoice {
        match self {
            CameraArg::Scene => CameraChoice::Scene,
            CameraArg::Study => STUDY_CAMERA,
        }
    }
}

/// `--backend` (of `slam run` and `slam sweep`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The tracker alone.
    Off,
    /// The keyframe map, nothing optimised.
    Map,
    /// The keyframe map and local bundle adjustment.
    LocalBa,
    /// Local bundle adjustment and loop closing.
    Full,
}

impl BackendArg {
    /// The back end (`None`: off).
    pub fn choice(self) -> Option<BackendChoice> {
        let choice = |mode, loop_closing| {
            Some(BackendChoice {
                mode,
                loop_closing,
                worker_thread: true,
            })
        };
        match self {
            BackendArg::Off => None,
            BackendArg::Map => choice(BackendMode::MapOnly, false),
            BackendArg::LocalBa => choice(BackendMode::LocalBundleAdjustment, false),
            BackendArg::Full => choice(BackendMode::LocalBundleAdjustment, true),
        }
    }
}

/// `--gate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GateArg {
    /// No gate: PnP RANSAC alone rejects outliers.
    Off,
    /// RANSAC homography between keyframe and current pixels, 8 px.
    Homography,
    /// RANSAC fundamental matrix (Sampson distance), 1 px.
    Fundamental,
}

impl GateArg {
    /// The gate.
    pub fn gate(self) -> GeometricGate {
        match self {
            GateArg::Off => GeometricGate::Off,
            GateArg::Homography => GeometricGate::Homography(RansacConfig {
                threshold_px: 8.0,
                ..RansacConfig::default()
            }),
            GateArg::Fundamental => GeometricGate::Fundamental(RansacConfig {
                threshold_px: 1.0,
                ..RansacConfig::default()
            }),
        }
    }
}

/// `--seeds`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedList(pub Vec<u64>);

fn seeds(s: &str) -> std::result::Result<SeedList, String> {
    let bad = |e: String| format!("expected a range A-B or a list A,B,C of seeds ({e})");
    if let Some((a, b)) = s.split_once('-') {
        let a: u64 = a.trim().parse().map_err(|e| bad(format!("{e}")))?;
        let b: u64 = b.trim().parse().map_err(|e| bad(format!("{e}")))?;
        if a > b || b - a >= 10_000 {
            return Err(bad(format!("{a}-{b} is empty or longer than 10000")));
        }
        return Ok(SeedList((a..=b).collect()));
    }
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<u64>()
                .map_err(|e| bad(format!("{v:?}: {e}")))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map(SeedList)
}

/// One value of `--max-features`: 16 to [`HOST_MAX_POINTS`].
fn feature_cap(s: &str) -> std::result::Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|e| format!("expected a number of keypoints, found {s:?} ({e})"))?;
    if n > HOST_MAX_POINTS {
        return Err(format!(
            "--max-features {n} is above the host tracker's capacity: it holds at most \
             {HOST_MAX_POINTS} points per keyframe (HOST_MAX_POINTS), so every cap must be 16 to \
             {HOST_MAX_POINTS}"
        ));
    }
    if n < 16 {
        return Err(format!(
            "--max-features {n} is below 16 keypoints per keyframe, too few to track"
        ));
    }
    Ok(n)
}

fn size(s: &str) -> std::result::Result<(u32, u32), String> {
    let bad = || format!("expected WxH with 16..=4096 pixels a side, found {s:?}");
    let (w, h) = s.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

fn kidnap(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("expected A:B with A < B (frames 0..=A, then B..), found {s:?}");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let (a, b): (usize, usize) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
    if a >= b {
        return Err(bad());
    }
    Ok((a, b))
}

/// Runs `slam sweep`.
pub fn run(a: &SweepArgs) -> Result<()> {
    if let Some((_, b)) = a.kidnap {
        if b >= a.frames as usize {
            return Err(Error::data(format!(
                "--kidnap: the second part starts at frame {b}, but --frames {} renders frames 0..{}",
                a.frames, a.frames
            )));
        }
    }
    // The tracker as `slam run` configures it (monocular: no triangle voting, which needs
    // depth); each case sets its size and feature cap.
    let run_options = RunOptions {
        monocular: a.mono,
        ..RunOptions::default()
    };
    let mut cfg = run_options.tracker_config(640, 480);
    cfg.plausibility.enforce = a.plausibility == CheckMode::On;
    if let Some(g) = a.gate {
        cfg.gate = g.gate();
    }
    if let Some(r) = a.lk_radius {
        cfg.lk.window_radius = r as usize;
    }
    let caps = if a.max_features.is_empty() {
        vec![cfg.extractor.max_features]
    } else {
        a.max_features.clone()
    };
    let camera = a.camera.camera();
    let mut cases = Vec::new();
    for preset in &a.presets {
        for &(width, height) in &a.sizes {
            // An unknown preset fails before anything runs.
            if let Some(w) = aspect_warning(preset, &camera, width, height)? {
                eprintln!("warning: {w}");
            }
            for &max_features in &caps {
                for &seed in &a.seeds.0 {
                    cases.push(SweepCase {
                        preset: preset.clone(),
                        seed,
                        width,
                        height,
                        frames: a.frames as usize,
                        kidnap: a.kidnap,
                        max_features,
                        camera,
                    });
                }
            }
        }
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let settings = SweepSettings {
        tracker: cfg,
        backend: a.backend.choice(),
    };
    let total = cases.len();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let done = |r: &platform::sweep::CaseResult| {
        let k = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        eprintln!(
            "[{k}/{total}] {}: ATE {}{}, {} of {} posed{}, {} lost, {} poses > 10 cm",
            r.case.name(),
            r.ate
                .map_or("-".to_string(), |s| format!("{:.2} cm", s.rmse * 100.0)),
            if r.monocular { " (Sim(3))" } else { "" },
            r.posed,
            r.frames.len(),
            r.first_pose
                .map_or(String::new(), |i| format!(" from frame {i}")),
            r.lost,
            r.wrong
        );
    };
    let started = std::time::Instant::now();
    let outcomes = run_sweep(&cases, &settings, a.jobs as usize, &done)?;
    let mut results = Vec::new();
    let mut failed = Vec::new();
    for o in outcomes {
        match o {
            Ok(r) => results.push(r),
            Err(e) => failed.push(e.to_string()),
        }
    }
    let summary = summary_markdown(&summarise(&results));
    let cells = cells(&results);
    let cells_md = cells_markdown(&cells);
    let (svg, _) = cells_svg(&cells)?;
    let write = |name: &str, text: &str| -> Result<()> {
        let p = a.out.join(name);
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))
    };
    const FILES: [&str; 6] = [
        "summary.md",
        "cases.csv",
        "frames.csv",
        "cells.csv",
        "cells.md",
        "ate_vs_features.svg",
    ];
    write(FILES[0], &summary)?;
    write(FILES[1], &cases_csv(&results))?;
    write(FILES[2], &frames_csv(&results))?;
    write(FILES[3], &cells_csv(&cells))?;
    write(FILES[4], &cells_md)?;
    write(FILES[5], &svg)?;
    print!("{summary}");
    println!();
    print!("{cells_md}");
    for f in FILES {
        println!("wrote {}", a.out.join(f).display());
    }
    println!(
        "{} cases in {:.1} s ({} jobs)",
        total,
        started.elapsed().as_secs_f64(),
        a.jobs
    );
    if !failed.is_empty() {
        return Err(Error::data(format!(
            "{} of {total} cases failed (the tables hold the others):\n  {}",
            failed.len(),
            failed.join("\n  ")
        )));
    }
    Ok(())
}
