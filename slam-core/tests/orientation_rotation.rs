//! Intensity-centroid orientation of a synthetic patch rotated from 0 to 345 degrees in
//! 15-degree steps must follow the rotation within 3 degrees.
//!
//! The patch is rendered analytically (4x4 supersampling) from an asymmetric pattern: two
//! Gaussian blobs of different strength and a ramp, so that its centroid direction is not a
//! symmetry axis. Rotating the pattern by `theta` rotates its intensity centroid by `theta`;
//! the measured angle minus the angle at 0 degrees must equal `theta`.

use slam_core::features::orientation::intensity_centroid_angle;
use slam_core::image::ImageView;

fn pattern(u: f64, v: f64) -> f64 {
    let blob = |cu: f64, cv: f64, s: f64, a: f64| {
        a * (-((u - cu).powi(2) + (v - cv).powi(2)) / (2.0 * s * s)).exp()
    };
    60.0 + blob(6.0, 2.0, 3.0, 150.0) + blob(-4.0, 7.0, 2.5, 70.0) + 1.5 * u - 0.5 * v
}

fn render(theta: f64, size: usize) -> Vec<u8> {
    let c = (size / 2) as f64;
    let (s, co) = theta.sin_cos();
    let mut img = vec![0u8; size * size];
    for y in 0..size {
        for x in 0..size {
            let mut acc = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let dx = x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5 - c;
                    let dy = y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5 - c;
                    // Pattern coordinates: rotate the sample back by theta.
                    let u = co * dx + s * dy;
                    let v = -s * dx + co * dy;
                    acc += pattern(u, v);
                }
            }
            img[y * size + x] = (acc / 16.0).round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

fn angle_deg(theta_deg: f64, radius: usize) -> f64 {
    let size = 2 * radius + 9;
    let img = render(theta_deg.to_radians(), size);
    let view = ImageView::packed(&img, size, size).unwrap();
    let a = intensity_centroid_angle(&view, size / 2, size / 2, radius).unwrap();
    a.to_num::<f64>().to_degrees()
}

fn wrap(d: f64) -> f64 {
    (d + 540.0).rem_euclid(360.0) - 180.0
}

#[test]
fn orientation_follows_rotation_within_3_degrees() {
    for radius in [15usize, 11] {
        let base = angle_deg(0.0, radius);
        let mut worst: f64 = 0.0;
        for step in 0..24 {
            let theta = 15.0 * step as f64;
            let got = wrap(angle_deg(theta, radius) - base);
            let err = wrap(got - theta).abs();
            worst = worst.max(err);
            assert!(
                err <= 3.0,
                "radius {radius}, rotation {theta} deg: measured {got:.2} deg, error {err:.2}"
            );
        }
        println!("radius {radius}: worst error {worst:.3} degrees");
    }
}

#[test]
fn orientation_points_at_a_bright_blob() {
    // A single blob straight below the centre (+y) gives +90 degrees; to the left, 180.
    let size = 41;
    for (bx, by, want) in [(0.0, 8.0, 90.0), (-8.0, 0.0, 180.0), (8.0, 0.0, 0.0)] {
        let mut img = vec![20u8; size * size];
        for y in 0..size {
            for x in 0..size {
                let (dx, dy) = (x as f64 - 20.0 - bx, y as f64 - 20.0 - by);
                let v = 20.0 + 200.0 * (-(dx * dx + dy * dy) / 8.0).exp();
                img[y * size + x] = v.round() as u8;
            }
        }
        let view = ImageView::packed(&img, size, size).unwrap();
        let a = intensity_centroid_angle(&view, 20, 20, 15).unwrap();
        let got = a.to_num::<f64>().to_degrees();
        assert!(wrap(got - want).abs() < 1.0, "blob at ({bx}, {by}): {got}");
    }
}
