//! Soak: one hour of 30 Hz frames (108,000) through one tracker, checking that the host's
//! resident memory stays flat and that the time per frame neither grows nor drifts.
//!
//! A synthetic sequence (`room-static`, 320x240 by default) is rendered once into memory and
//! played forwards and backwards (ping-pong) for as many frames as asked, so the tracker meets
//! a reversal of motion every pass and its ground truth stays exact. Nothing per frame is kept:
//! each window of frames is reduced to its resident memory (`/proc/self/statm`), its median
//! and p99 time per frame, its lost frames, and its position error against the truth (the
//! tracker's world is its first camera, mapped into the truth by the first true pose).
//!
//! ```text
//! cargo run --release --example soak -- [--frames 108000] [--render 600] [--size 320x240]
//!     [--window 1000] [--out target/soak]
//! ```
//!
//! Writes `soak.csv` (one row per window) and `soak.svg` (memory and time against the
//! minutes of video) into the output folder, and prints a summary.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use slam::platform::image::to_gray;
use slam::platform::run::HostResources;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::image::Copied;
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    Clock, DepthView, Frame, ImageView, PinholeCamera, Tracker, TrackerConfig, TrackingState,
};

struct HostClock(Instant);

impl Clock for HostClock {
    fn now_ns(&mut self) -> u64 {
        u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// Resident memory of this process, bytes (Linux `/proc/self/statm`, 4 KiB pages).
fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |pages| pages * 4096)
}

struct Window {
    first_frame: usize,
    rss_mib: f64,
    median_ms: f64,
    p99_ms: f64,
    lost: usize,
    max_error_m: f64,
}

struct Options {
    frames: usize,
    render: usize,
    size: (usize, usize),
    window: usize,
    out: PathBuf,
    preset: String,
}

fn parse_args() -> Result<Options, String> {
    let mut o = Options {
        frames: 108_000,
        render: 600,
        size: (320, 240),
        window: 1000,
        out: PathBuf::from("target/soak"),
        preset: "room-static".into(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .ok_or_else(|| format!("{flag}: expected a value after it"))?;
        let count = |v: &str| {
            v.parse::<usize>()
                .ok()
                .filter(|&n| n > 1)
                .ok_or_else(|| format!("{flag}: expected an integer above 1, found {v:?}"))
        };
        match flag.as_str() {
            "--frames" => o.frames = count(&value)?,
            "--render" => o.render = count(&value)?,
            "--window" => o.window = count(&value)?,
            "--out" => o.out = PathBuf::from(value),
            "--preset" => o.preset = value,
            "--size" => {
                let (w, h) = value
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                    .ok_or_else(|| format!("--size: expected WxH, found {value:?}"))?;
                o.size = (w, h);
            }
            _ => return Err(format!("unknown flag {flag:?}")),
        }
    }
    Ok(o)
}

/// The source frame played at position `k` of a ping-pong over `n` frames.
fn ping_pong(k: usize, n: usize) -> usize {
    let period = 2 * (n - 1);
    let r = k % period;
    if r < n {
        r
    } else {
        period - r
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// A line chart panel: `series` of (x, y) with their colours, in a box at `(x0, y0)`.
fn panel(
    svg: &mut String,
    origin: (f64, f64),
    title: &str,
    y_label: &str,
    series: &[(&[(f64, f64)], &str)],
) {
    let (x0, y0, w, h) = (origin.0 + 60.0, origin.1 + 30.0, 420.0, 220.0);
    let all = series.iter().flat_map(|(s, _)| s.iter());
    let x_max = all.clone().map(|p| p.0).fold(1e-9, f64::max);
    let y_max = all.map(|p| p.1).fold(1e-9, f64::max) * 1.15;
    let _ = writeln!(
        svg,
        r##"<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#888"/>"##
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="14" text-anchor="middle">{title}</text>"#,
        x0 + w / 2.0,
        y0 - 10.0
    );
    for i in 0..=4 {
        let v = y_max * i as f64 / 4.0;
        let y = y0 + h - h * i as f64 / 4.0;
        let _ = writeln!(
            svg,
            r##"<text x="{}" y="{:.1}" font-size="11" text-anchor="end">{v:.1}</text><line x1="{x0}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#eee"/>"##,
            x0 - 4.0,
            y + 4.0,
            x0 + w
        );
        let xv = x_max * i as f64 / 4.0;
        let x = x0 + w * i as f64 / 4.0;
        let _ = writeln!(
            svg,
            r#"<text x="{x:.1}" y="{}" font-size="11" text-anchor="middle">{xv:.0}</text>"#,
            y0 + h + 14.0
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle">minutes of 30 Hz video</text>"#,
        x0 + w / 2.0,
        y0 + h + 30.0
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle" transform="rotate(-90 {} {})">{y_label}</text>"#,
        x0 - 42.0,
        y0 + h / 2.0,
        x0 - 42.0,
        y0 + h / 2.0
    );
    for (s, colour) in series {
        let pts: Vec<String> = s
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", x0 + w * x / x_max, y0 + h - h * y / y_max))
            .collect();
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>"#,
            pts.join(" ")
        );
    }
}

fn main() -> Result<(), String> {
    let o = parse_args()?;
    let (w, h) = o.size;
    let scene = Scene::preset(&o.preset).map_err(|e| e.to_string())?;
    let synth = Synthesizer::new(scene, Some(w as u32), Some(h as u32), 1, None)
        .map_err(|e| e.to_string())?;
    let c = &synth.camera;
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    let units = c.depth_factor.round() as u16;
    eprintln!("rendering {} frames of {} at {w}x{h}", o.render, o.preset);
    let mut scratch = Scratch::default();
    let frames: Vec<(Vec<u8>, Vec<u16>)> = (0..o.render)
        .map(|i| {
            let f = synth.frame(i, &mut scratch);
            (to_gray(&f.rgb, 3), f.depth)
        })
        .collect();
    let truth: Vec<_> = (0..o.render).map(|i| synth.pose(i)).collect();
    let gt0 = truth[0];

    let cfg = TrackerConfig::new(w, h);
    let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(w, h, &cfg.pyramid)];
    let mut resources = Box::new(HostResources::with_pixels(pixels));
    let mut tracker: Tracker<'_, 1000, 8, 4096> =
        Tracker::new(&mut resources, cfg, camera).map_err(|e| e.to_string())?;
    let mut clock = HostClock(Instant::now());
    let mut windows: Vec<Window> = Vec::with_capacity(o.frames / o.window + 1);
    let mut times: Vec<f64> = Vec::with_capacity(o.window);
    let (mut lost, mut max_error) = (0usize, 0.0f64);
    let started = Instant::now();
    for k in 0..o.frames {
        let i = ping_pong(k, o.render);
        let (gray, depth) = &frames[i];
        let img = ImageView::packed(gray, w, h).map_err(|e| e.to_string())?;
        let d = DepthView::new(depth, w, h, w, units, None).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let out = tracker
            .process(&Frame::new(img, Some(d)), &mut clock)
            .map_err(|e| format!("frame {k} (source {i}): {e}"))?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        lost += usize::from(out.state == TrackingState::Lost);
        if let Some(p) = out.world_from_camera {
            let t = p.translation;
            let est = gt0.transform_point(&nalgebra::Point3::new(
                f64::from(t.x),
                f64::from(t.y),
                f64::from(t.z),
            ));
            max_error = max_error.max((est.coords - truth[i].translation.vector).norm());
        }
        if times.len() == o.window || k + 1 == o.frames {
            times.sort_by(f64::total_cmp);
            windows.push(Window {
                first_frame: k + 1 - times.len(),
                rss_mib: resident_bytes() as f64 / (1 << 20) as f64,
                median_ms: quantile(&times, 0.5),
                p99_ms: quantile(&times, 0.99),
                lost,
                max_error_m: max_error,
            });
            times.clear();
            (lost, max_error) = (0, 0.0);
        }
    }
    let wall = started.elapsed().as_secs_f64();

    std::fs::create_dir_all(&o.out).map_err(|e| format!("{}: {e}", o.out.display()))?;
    let minute = |f: usize| f as f64 / 30.0 / 60.0;
    let mut csv = String::from("first_frame,minute,rss_mib,median_ms,p99_ms,lost,max_error_m\n");
    for win in &windows {
        let _ = writeln!(
            csv,
            "{},{:.3},{:.2},{:.4},{:.4},{},{:.4}",
            win.first_frame,
            minute(win.first_frame),
            win.rss_mib,
            win.median_ms,
            win.p99_ms,
            win.lost,
            win.max_error_m
        );
    }
    let csv_path = o.out.join("soak.csv");
    std::fs::write(&csv_path, csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let rss: Vec<(f64, f64)> = windows
        .iter()
        .map(|w| (minute(w.first_frame), w.rss_mib))
        .collect();
    let med: Vec<(f64, f64)> = windows
        .iter()
        .map(|w| (minute(w.first_frame), w.median_ms))
        .collect();
    let p99: Vec<(f64, f64)> = windows
        .iter()
        .map(|w| (minute(w.first_frame), w.p99_ms))
        .collect();
    let mut svg = String::from(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="1000" height="320" font-family="sans-serif">"#,
    );
    svg.push('\n');
    panel(
        &mut svg,
        (0.0, 10.0),
        "resident memory",
        "MiB",
        &[(&rss, "#1F77B4")],
    );
    panel(
        &mut svg,
        (500.0, 10.0),
        "time per frame: median (blue), p99 (red)",
        "ms",
        &[(&med, "#1F77B4"), (&p99, "#D62728")],
    );
    svg.push_str("</svg>\n");
    let svg_path = o.out.join("soak.svg");
    std::fs::write(&svg_path, svg).map_err(|e| format!("{}: {e}", svg_path.display()))?;

    // After the first minute: the spread of memory and of the windows' median times.
    let settled: Vec<&Window> = windows
        .iter()
        .filter(|w| minute(w.first_frame) >= 1.0)
        .collect();
    let span = |f: &dyn Fn(&Window) -> f64| {
        let v: Vec<f64> = settled.iter().map(|w| f(w)).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let (rss_lo, rss_hi) = span(&|w| w.rss_mib);
    let (med_lo, med_hi) = span(&|w| w.median_ms);
    let thirds = settled.len() / 3;
    let mean_med =
        |ws: &[&Window]| ws.iter().map(|w| w.median_ms).sum::<f64>() / ws.len().max(1) as f64;
    println!(
        "soak: {} frames ({:.1} min of 30 Hz video) of {} {w}x{h} in {:.0} s",
        o.frames,
        minute(o.frames),
        o.preset,
        wall
    );
    println!("resident memory after the first minute: {rss_lo:.2} to {rss_hi:.2} MiB");
    println!(
        "window median time per frame after the first minute: {med_lo:.3} to {med_hi:.3} ms; \
         first third {:.3} ms, last third {:.3} ms",
        mean_med(&settled[..thirds]),
        mean_med(&settled[settled.len() - thirds..])
    );
    println!(
        "frames lost: {}; largest position error {:.3} m",
        windows.iter().map(|w| w.lost).sum::<usize>(),
        windows.iter().map(|w| w.max_error_m).fold(0.0, f64::max)
    );
    println!("wrote {} and {}", csv_path.display(), svg_path.display());
    Ok(())
}
