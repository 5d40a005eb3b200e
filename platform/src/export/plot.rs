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
