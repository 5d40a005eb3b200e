//! `slam eval --plot FILE.svg`: the aligned trajectories seen from above and the ATE error over
//! time, drawn with `plotters`' SVG backend.
//!
//! The SVG holds two panels side by side.
//!
//! - **Top view** (left): the ground truth (black) and the estimate after the ATE's
//!   Horn/Umeyama alignment (blue), projected onto the two world axes along which the ground
//!   truth and the aligned estimate together extend the most (for TUM's motion-capture frame
//!   that is usually x-y; for KITTI's camera frame x-z). The panel's title and axis labels name
//!   the axes; both axes have the same metres per pixel, so shapes are not distorted. The ground
//!   truth is drawn over the time span of the associated pairs only; a ring marks the start.
//! - **ATE over time** (right): the position error of every associated pair after alignment
//!   (red), against the ground-truth stamp minus the first associated one, with the RMSE as a
//!   dashed grey line.
//!
//! Series longer than [`MAX_POINTS`] are thinned to every k-th point (the last one kept) so that
//! the file stays small; the statistics are never computed from the thinned series.
//!
//! Each series is one SVG `<polyline>`; the tests find them by their stroke colours
//! ([`GT_COLOUR`], [`EST_COLOUR`], [`ERROR_COLOUR`]).
//!
//! [`line_chart_svg`] draws lines of values against one axis in the same style (`slam sweep`'s
//! ATE against the feature cap): colours from [`PALETTE`], solid or dashed, a dot per value and
//! a bar for its range, a gap where a value is missing.

use std::path::Path;

use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::eval::ate::AteResult;
use crate::trajectory::Trajectory;

/// Longest series drawn; longer ones are thinned.
pub const MAX_POINTS: usize = 5000;
/// Stroke colour of the ground truth, `#RRGGBB`.
pub const GT_COLOUR: &str = "#000000";
/// Stroke colour of the aligned estimate.
pub const EST_COLOUR: &str = "#1F77B4";
/// Stroke colour of the ATE error over time.
pub const ERROR_COLOUR: &str = "#D62728";

const GT_RGB: RGBColor = RGBColor(0, 0, 0);
const EST_RGB: RGBColor = RGBColor(0x1F, 0x77, 0xB4);
const ERROR_RGB: RGBColor = RGBColor(0xD6, 0x27, 0x28);
const RMSE_RGB: RGBColor = RGBColor(0x55, 0x55, 0x55);

/// Size of the whole picture, pixels.
const SIZE: (u32, u32) = (1280, 620);
const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// What the top view shows: which world axes, and the points drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotView {
    /// Indices (0 = x, 1 = y, 2 = z) of the horizontal and vertical axes of the top view.
    pub axes: (usize, usize),
    /// Ground-truth points drawn (after thinning).
    pub gt_points: usize,
    /// Aligned estimate points drawn (after thinning).
    pub est_points: usize,
    /// ATE error points drawn (after thinning).
    pub error_points: usize,
}

/// Every k-th element and the last, at most about [`MAX_POINTS`].
fn thin<T: Copy>(v: &[T]) -> Vec<T> {
    if v.len() <= MAX_POINTS {
        return v.to_vec();
    }
    let k = v.len().div_ceil(MAX_POINTS);
    let mut out: Vec<T> = v.iter().step_by(k).copied().collect();
    if !(v.len() - 1).is_multiple_of(k) {
        out.push(v[v.len() - 1]);
    }
    out
}

/// The two axes of largest extent over `points`, in x, y, z order.
fn top_axes(points: &[Vector3<f64>]) -> (usize, usize) {
    let mut extent = [0.0f64; 3];
    for (a, e) in extent.iter_mut().enumerate() {
        let lo = points.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
        let hi = points
            .iter()
            .map(|p| p[a])
            .fold(f64::NEG_INFINITY, f64::max);
        *e = hi - lo;
    }
    // Drop the axis of smallest extent (z first, then y, on ties: a still path is shown in x-y).
    let smallest = (0..3)
        .rev()
        .min_by(|&a, &b| extent[a].total_cmp(&extent[b]))
        .unwrap_or(2);
    match smallest {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// Ranges around `xs`, `ys` with the same units per pixel for a `w` x `h` pixel area.
fn equal_aspect(xs: (f64, f64), ys: (f64, f64), w: u32, h: u32) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let span = |r: (f64, f64)| (r.1 - r.0).max(0.0);
    // 5 % padding, and at least 1 mm so that a still trajectory still gets a chart.
    let per_pixel = (span(xs) / w).max(span(ys) / h).max(1e-3 / w.min(h)) * 1.1;
    let centre = |r: (f64, f64)| 0.5 * (r.0 + r.1);
    let (cx, cy) = (centre(xs), centre(ys));
    (
        (cx - 0.5 * per_pixel * w, cx + 0.5 * per_pixel * w),
        (cy - 0.5 * per_pixel * h, cy + 0.5 * per_pixel * h),
    )
}

fn range_of(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

fn drawing<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> Error {
    Error::data(format!("plot: drawing failed: {e}"))
}

/// Draws the plot of an evaluation and returns the SVG text together with what it shows.
///
/// `ate` must come from [`crate::eval::ate()`] on the same `gt` and `est`.
pub fn plot_svg(gt: &Trajectory, est: &Trajectory, ate: &AteResult) -> Result<(String, PlotView)> {
    let (Some(first), Some(last)) = (ate.pairs.first(), ate.pairs.last()) else {
        return Err(Error::data("plot: the evaluation has no associated pair"));
    };
    let (t0, t1) = (first.gt_stamp, last.gt_stamp);
    let gt_pts: Vec<Vector3<f64>> = gt
        .poses
        .iter()
        .filter(|p| p.stamp >= t0 && p.stamp <= t1)
        .map(|p| p.pose.translation.vector)
        .collect();
    let est_pts: Vec<Vector3<f64>> = est
        .poses
        .iter()
        .map(|p| ate.alignment.apply(&p.pose.translation.vector))
        .collect();
    let all: Vec<Vector3<f64>> = gt_pts.iter().chain(&est_pts).copied().collect();
    if !all.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return Err(Error::data(
            "plot: a position is not finite after alignment",
        ));
    }
    let (ax, ay) = top_axes(&all);
    let project = |v: &[Vector3<f64>]| -> Vec<(f64, f64)> {
        thin(&v.iter().map(|p| (p[ax], p[ay])).collect::<Vec<_>>())
    };
    let gt_xy = project(&gt_pts);
    let est_xy = project(&est_pts);
    let errors = thin(
        &ate.pairs
            .iter()
            .map(|p| (p.gt_stamp - t0, p.error))
            .collect::<Vec<_>>(),
    );

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(drawing)?;
        let (left, right) = root.split_horizontally(SIZE.1);
        top_view(&left, (ax, ay), &gt_xy, &est_xy).map_err(drawing)?;
        error_view(&right, &errors, ate.stats.rmse, t1 - t0).map_err(drawing)?;
        root.present().map_err(drawing)?;
    }
    Ok((
        svg,
        PlotView {
            axes: (ax, ay),
            gt_points: gt_xy.len(),
            est_points: est_xy.len(),
            error_points: errors.len(),
        },
    ))
}

/// Draws the plot of an evaluation into the SVG file `path` (see [`plot_svg`]).
pub fn write_svg(
    path: &Path,
    gt: &Trajectory,
    est: &Trajectory,
    ate: &AteResult,
) -> Result<PlotView> {
    let (svg, view) = plot_svg(gt, est, ate)?;
    crate::output::write_file(path, svg.as_bytes())?;
    Ok(view)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type DrawResult<'a> =
    std::result::Result<(), DrawingAreaErrorKind<<SVGBackend<'a> as DrawingBackend>::ErrorType>>;

const MARGIN: u32 = 15;
const X_LABELS: u32 = 45;
const Y_LABELS: u32 = 70;

fn top_view<'a>(
    area: &Area<'a>,
    (ax, ay): (usize, usize),
    gt: &[(f64, f64)],
    est: &[(f64, f64)],
) -> DrawResult<'a> {
    let (h_name, v_name) = (AXIS_NAMES[ax], AXIS_NAMES[ay]);
    let area = area.titled(
        &format!("Top view: {h_name}-{v_name}, the two axes of largest extent"),
        ("sans-serif", 20),
    )?;
    let (w, h) = area.dim_in_pixel();
    let pw = w.saturating_sub(2 * MARGIN + Y_LABELS);
    let ph = h.saturating_sub(2 * MARGIN + X_LABELS);
    let xs = range_of(gt.iter().chain(est).map(|p| p.0));
    let ys = range_of(gt.iter().chain(est).map(|p| p.1));
    let (xr, yr) = equal_aspect(xs, ys, pw, ph);
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_desc(format!("{h_name} [m]"))
        .y_desc(format!("{v_name} [m]"))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()?;
    chart
        .draw_series(LineSeries::new(gt.iter().copied(), GT_RGB.stroke_width(2)))?
        .label("ground truth")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GT_RGB.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            est.iter().copied(),
            EST_RGB.stroke_width(2),
        ))?
        .label("estimate (aligned)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], EST_RGB.stroke_width(2)));
    if let Some(&start) = gt.first() {
        chart.draw_series(std::iter::once(Circle::new(
            start,
            6,
            GT_RGB.stroke_width(2),
        )))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

fn error_view<'a>(area: &Area<'a>, errors: &[(f64, f64)], rmse: f64, span: f64) -> DrawResult<'a> {
    let area = area.titled("ATE over time (after alignment)", ("sans-serif", 20))?;
    let t_max = if span > 0.0 { span } else { 1.0 };
    let e_max = errors.iter().map(|p| p.1).fold(rmse, f64::max);
    let e_max = if e_max > 0.0 { e_max * 1.1 } else { 1e-3 };
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max)?;
    chart
        .configure_mesh()
        .x_desc("time since the first associated pose [s]")
        .y_desc("ATE [m]")
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            errors.iter().copied(),
            ERROR_RGB.stroke_width(2),
        ))?
        .label("position error")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], ERROR_RGB.stroke_width(2)));
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, rmse), (t_max, rmse)],
            8,
            5,
            RMSE_RGB.stroke_width(1),
        ))?
        .label(format!("RMSE {rmse:.4} m"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RMSE_RGB.stroke_width(1)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// Colours of [`line_chart_svg`]'s lines, in turn (matplotlib's first six): blue, red, green,
/// orange, purple, brown.
pub const PALETTE: [(u8, u8, u8); 6] = [
    (0x1F, 0x77, 0xB4),
    (0xD6, 0x27, 0x28),
    (0x2C, 0xA0, 0x2C),
    (0xFF, 0x7F, 0x0E),
    (0x94, 0x67, 0xBD),
    (0x8C, 0x56, 0x4B),
];

/// One point of a [`ChartLine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChartPoint {
    /// Abscissa.
    pub x: f64,
    /// Ordinate; `None` (no value) breaks the line there and draws nothing.
    pub y: Option<f64>,
    /// A range drawn as a vertical bar through the point (for example the smallest and largest
    /// value behind a mean), when known.
    pub range: Option<(f64, f64)>,
}

/// One line of [`line_chart_svg`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChartLine {
    /// Legend text.
    pub label: String,
    /// Stroke colour, RGB.
    pub colour: (u8, u8, u8),
    /// Dashed instead of solid.
    pub dashed: bool,
    /// The points, in the order they are joined.
    pub points: Vec<ChartPoint>,
}

/// What [`line_chart_svg`] drew.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChartView {
    /// Lines in the legend.
    pub lines: usize,
    /// Points drawn (with a value).
    pub points: usize,
    /// Points left out for want of a value.
    pub missing: usize,
}

/// A line chart (an SVG of 1280 x 620 pixels, in the style of [`plot_svg`]): `lines` against
/// one x and one y axis starting at 0, each point marked with a dot and its range with a bar,
/// and a legend. A point without a value is a ring on the x axis and breaks its line; a line
/// whose points all lack a value has its label followed by `(no value)`.
pub fn line_chart_svg(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[ChartLine],
) -> Result<(String, ChartView)> {
    let values = || lines.iter().flat_map(|l| l.points.iter());
    if values().any(|p| {
        !p.x.is_finite()
            || p.y.is_some_and(|y| !y.is_finite())
            || p.range
                .is_some_and(|r| !r.0.is_finite() || !r.1.is_finite())
    }) {
        return Err(Error::data(format!(
            "plot {title:?}: a value is not finite"
        )));
    }
    let xs = range_of(values().map(|p| p.x));
    let (x0, x1) = if xs.0 > xs.1 {
        (0.0, 1.0)
    } else {
        let pad = ((xs.1 - xs.0) * 0.05).max(xs.0.abs() * 0.05).max(1e-9);
        (xs.0 - pad, xs.1 + pad)
    };
    let y_top = values()
        .flat_map(|p| p.y.into_iter().chain(p.range.map(|r| r.1)))
        .fold(0.0f64, f64::max);
    let y1 = if y_top > 0.0 { y_top * 1.15 } else { 1.0 };
    let view = ChartView {
        lines: lines.len(),
        points: values().filter(|p| p.y.is_some()).count(),
        missing: values().filter(|p| p.y.is_none()).count(),
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(drawing)?;
        chart_lines(&root, title, x_desc, y_desc, (x0..x1, 0.0..y1), lines).map_err(drawing)?;
        root.present().map_err(drawing)?;
    }
    Ok((svg, view))
}

fn chart_lines<'a>(
    area: &Area<'a>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    (xr, yr): (std::ops::Range<f64>, std::ops::Range<f64>),
    lines: &[ChartLine],
) -> DrawResult<'a> {
    let area = area.titled(title, ("sans-serif", 20))?;
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr, yr)?;
    // Whole numbers without decimals (feature caps, frame counts).
    let x_label = |x: &f64| {
        if x.fract() == 0.0 {
            format!("{x:.0}")
        } else {
            format!("{x}")
        }
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&x_label)
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()?;
    for line in lines {
        let (r, g, b) = line.colour;
        let colour = RGBColor(r, g, b);
        let style = colour.stroke_width(2);
        // Runs of consecutive points with a value.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in &line.points {
            match p.y {
                Some(y) => runs.last_mut().map_or((), |run| run.push((p.x, y))),
                None => runs.push(Vec::new()),
            }
        }
        runs.retain(|run| !run.is_empty());
        let label = if runs.is_empty() {
            format!("{} (no value)", line.label)
        } else {
            line.label.clone()
        };
        let first = runs.first().cloned().unwrap_or_default();
        // The legend hangs on the first run (an empty series when there is none).
        if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(first, 8, 5, style))?
                .label(label)
                .legend(move |(x, y)| {
                    plotters::element::DashedPathElement::new([(x, y), (x + 20, y)], 6, 4, style)
                });
            for run in runs.iter().skip(1) {
                chart.draw_series(DashedLineSeries::new(run.clone(), 8, 5, style))?;
            }
        } else {
            chart
                .draw_series(LineSeries::new(first, style))?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
            for run in runs.iter().skip(1) {
                chart.draw_series(LineSeries::new(run.clone(), style))?;
            }
        }
        chart.draw_series(
            runs.iter()
                .flatten()
                .map(|&p| Circle::new(p, 4, colour.filled())),
        )?;
        // A point without a value: a ring on the x axis.
        chart.draw_series(
            line.points
                .iter()
                .filter(|p| p.y.is_none())
                .map(|p| Circle::new((p.x, 0.0), 5, colour.stroke_width(2))),
        )?;
        chart.draw_series(line.points.iter().filter_map(|p| {
            let (lo, hi) = p.range?;
            Some(PathElement::new(
                [(p.x, lo), (p.x, hi)],
                colour.stroke_width(1),
            ))
        }))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends() {
        let v: Vec<usize> = (0..12_001).collect();
        let t = thin(&v);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!((t[0], t[t.len() - 1]), (0, 12_000));
        let short: Vec<usize> = (0..10).collect();
        assert_eq!(thin(&short), short);
    }

    #[test]
    fn top_axes_drop_the_flattest() {
        let flat_z: Vec<_> = (0..5)
            .map(|i| Vector3::new(i as f64, (i * i) as f64, 0.01))
            .collect();
        assert_eq!(top_axes(&flat_z), (0, 1));
        let flat_y: Vec<_> = (0..5)
            .map(|i| Vector3::new(i as f64, 0.0, -(i as f64) * 3.0))
            .collect();
        assert_eq!(top_axes(&flat_y), (0, 2));
        let still = vec![Vector3::zeros(); 3];
        assert_eq!(top_axes(&still), (0, 1));
    }

    #[test]
    fn equal_aspect_keeps_metres_per_pixel() {
        let (x, y) = equal_aspect((0.0, 10.0), (0.0, 1.0), 500, 400);
        let kx = (x.1 - x.0) / 500.0;
        let ky = (y.1 - y.0) / 400.0;
        assert!((kx - ky).abs() < 1e-12);
        assert!(x.0 < 0.0 && x.1 > 10.0 && y.0 < 0.0 && y.1 > 1.0);
    }
}
