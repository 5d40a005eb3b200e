//! Rotated BRIEF: the descriptor of a patch rotated by any angle, taken with the measured
//! intensity-centroid angle, must stay close to the unrotated one (rotation invariance), while
//! descriptors of different patches must be far apart.

use slam_core::features::brief::describe;
use slam_core::features::orientation::intensity_centroid_angle;
use slam_core::geometry::random::XorShift32;
use slam_core::image::ImageView;

/// A smooth random patch: Gaussian blobs at random places, seeded.
fn pattern(seed: u32) -> impl Fn(f64, f64) -> f64 {
    let mut rng = XorShift32::new(seed);
    let blobs: Vec<(f64, f64, f64, f64)> = (0..14)
        .map(|_| {
            let f = |r: &mut XorShift32, lo: f64, hi: f64| {
                lo + (hi - lo) * (r.next_u32() as f64 / u32::MAX as f64)
            };
            (
                f(&mut rng, -12.0, 12.0),
                f(&mut rng, -12.0, 12.0),
                f(&mut rng, 1.5, 4.0),
                f(&mut rng, -90.0, 90.0),
            )
        })
        .collect();
    move |u, v| {
        128.0
            + blobs
                .iter()
                .map(|&(cx, cy, s, a)| {
                    a * (-((u - cx).powi(2) + (v - cy).powi(2)) / (2.0 * s * s)).exp()
                })
                .sum::<f64>()
    }
}

fn render(f: &impl Fn(f64, f64) -> f64, theta: f64, size: usize) -> Vec<u8> {
    let c = (size / 2) as f64;
    let (s, co) = theta.sin_cos();
    (0..size * size)
        .map(|i| {
            let (dx, dy) = ((i % size) as f64 - c, (i / size) as f64 - c);
            f(co * dx + s * dy, -s * dx + co * dy)
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect()
}

#[test]
fn rotated_patches_keep_their_descriptor() {
    let size = 49;
    let mut same = Vec::new();
    let mut different = Vec::new();
    for seed in 1..=8u32 {
        let f = pattern(seed);
        let base = render(&f, 0.0, size);
        let v = ImageView::packed(&base, size, size).unwrap();
        let a0 = intensity_centroid_angle(&v, size / 2, size / 2, 15).unwrap();
        let d0 = describe(&v, size / 2, size / 2, a0).unwrap();
        for step in 1..12 {
            let theta = (30.0 * step as f64).to_radians();
            let img = render(&f, theta, size);
            let v = ImageView::packed(&img, size, size).unwrap();
            let a = intensity_centroid_angle(&v, size / 2, size / 2, 15).unwrap();
            let d = describe(&v, size / 2, size / 2, a).unwrap();
            same.push(d0.distance(&d));
        }
        let other = render(&pattern(seed + 100), 0.0, size);
        let v = ImageView::packed(&other, size, size).unwrap();
        let a = intensity_centroid_angle(&v, size / 2, size / 2, 15).unwrap();
        different.push(d0.distance(&describe(&v, size / 2, size / 2, a).unwrap()));
    }
    same.sort();
    let median_same = same[same.len() / 2];
    let min_diff = *different.iter().min().unwrap();
    println!(
        "rotated: median {median_same}, max {}; different patches: min {min_diff}",
        same[same.len() - 1]
    );
    assert!(
        median_same <= 30,
        "rotated patches: median distance {median_same} of 256"
    );
    assert!(min_diff >= 70, "different patches: distance {min_diff}");
    assert!(
        same[same.len() * 9 / 10] < min_diff,
        "90% of rotated matches must beat every non-match"
    );
}

#[test]
fn describe_refuses_points_near_the_border() {
    let img = vec![100u8; 40 * 40];
    let v = ImageView::packed(&img, 40, 40).unwrap();
    assert!(describe(&v, 5, 20, Default::default()).is_none());
    assert!(describe(&v, 20, 20, Default::default()).is_some());
}
