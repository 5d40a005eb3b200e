//! The `slam sweep` subcommand: the tracker over presets x sizes x seeds of the renderer, with
//! a summary table (Markdown) and CSV files of every case and every frame.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use platform::error::{Error, Result};
use platform::sweep::{cases_csv, frames_csv, run_sweep, summarise, summary_markdown, SweepCase};
use slam_core::geometry::RansacConfig;
use slam_core::tracking::GeometricGate;
use slam_core::TrackerConfig;

/// Arguments of `slam sweep`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// Presets, comma-separated.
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
    /// Keypoints per keyframe (default: the tracker's, 500).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(16..=1000))]
    pub max_features: Option<u32>,
    /// Lucas-Kanade window radius, 1 to 10 pixels (default: the tracker's, 10 for 21x21).
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u32).range(1..=10))]
    pub lk_radius: Option<u32>,
    /// The geometric gate between flow and pose (default: the tracker's).
    #[arg(long, value_enum)]
    pub gate: Option<GateArg>,
    /// Cases run at once (each on one thread).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: u32,
    /// Output folder for summary.md, cases.csv and frames.csv (created when missing).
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
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let mut cases = Vec::new();
    for preset in &a.presets {
        // An unknown preset fails before anything runs.
        platform::synth::scene::Scene::preset(preset)?;
        for &(width, height) in &a.sizes {
            for &seed in &a.seeds.0 {
                cases.push(SweepCase {
                    preset: preset.clone(),
                    seed,
                    width,
                    height,
                    frames: a.frames as usize,
                    kidnap: a.kidnap,
                });
            }
        }
    }
    let mut cfg = TrackerConfig::default();
    cfg.plausibility.enforce = a.plausibility == CheckMode::On;
    if let Some(n) = a.max_features {
        cfg.extractor.max_features = n as usize;
    }
    if let Some(g) = a.gate {
        cfg.gate = g.gate();
    }
    if let Some(r) = a.lk_radius {
        cfg.lk.window_radius = r as usize;
    }
    let total = cases.len();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let done = |r: &platform::sweep::CaseResult| {
        let k = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        eprintln!(
            "[{k}/{total}] {}: ATE {}, {} lost, {} poses > 10 cm",
            r.case.name(),
            r.ate
                .map_or("-".to_string(), |s| format!("{:.2} cm", s.rmse * 100.0)),
            r.lost,
            r.wrong
        );
    };
    let results = run_sweep(&cases, &cfg, a.jobs as usize, &done)?;
    let summary = summary_markdown(&summarise(&results));
    let write = |name: &str, text: &str| -> Result<()> {
        let p = a.out.join(name);
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))
    };
    write("summary.md", &summary)?;
    write("cases.csv", &cases_csv(&results))?;
    write("frames.csv", &frames_csv(&results))?;
    print!("{summary}");
    for f in ["summary.md", "cases.csv", "frames.csv"] {
        println!("wrote {}", a.out.join(f).display());
    }
    Ok(())
}
