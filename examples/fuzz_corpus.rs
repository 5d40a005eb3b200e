//! Writes the seed corpus of the fuzz targets (`fuzz/corpus/<target>/`) with the project's
//! own writers: PNG images of `image::encode_png`, `.bt` files of `octomap_bt::bt_bytes`, PLY
//! files of `ply::ply_bytes`, camera files of `Camera::to_file_string`, TUM trajectories of
//! `Trajectory::to_tum_string`, and the byte programs of the tracker and octree targets
//! (their layouts are in `fuzz/fuzz_targets/tracker.rs` and `octree.rs`). The JPEG seeds,
//! made by hand, and the inputs the fuzzer crashed on are not written here (`fuzz/README.md`).
//!
//! ```text
//! cargo run --example fuzz_corpus -- fuzz/corpus
//! ```
//!
//! Files are replaced, never removed: what the fuzzer added to a corpus folder stays.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use slam::platform::dataset::camera::Camera;
use slam::platform::export::octomap_bt::bt_bytes;
use slam::platform::export::ply::{ply_bytes, CloudPoint};
use slam::platform::image::encode_png;
use slam::platform::trajectory::{StampedPose, Trajectory};
use slam::slam_core::config::OctreeConfig;
use slam::slam_core::map::{update_set_storage_bytes, Octree, UpdateSet};

fn write(root: &Path, target: &str, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let dir = root.join(target);
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(name), bytes)
}

/// Files of one input of the text targets, joined by NUL bytes.
fn files(parts: &[&str]) -> Vec<u8> {
    parts.join("\0").into_bytes()
}

fn trajectory(n: usize) -> Trajectory {
    Trajectory::from_poses(
        (0..n)
            .map(|i| StampedPose {
                stamp: 1.0 + i as f64 / 30.0,
                pose: Isometry3::from_parts(
                    Translation3::new(0.01 * i as f64, -0.02, 0.5),
                    UnitQuaternion::from_euler_angles(0.0, 0.01 * i as f64, 0.1),
                ),
            })
            .collect(),
    )
}

fn png(
    w: usize,
    h: usize,
    color: png::ColorType,
    depth16: bool,
    data: &[u8],
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    // The first byte is the image target's flags (1: recompute chunk CRCs).
    let mut out = vec![1u8];
    out.extend(encode_png(
        w,
        h,
        color,
        depth16,
        data,
        png::Compression::Fast,
    )?);
    Ok(out)
}

/// A small octree of `resolution_m`: a fan of `rays` rays from near the origin, the
/// first cell expanded again when `expand` (a node with 8 equal children, as OctoMap writes
/// an unpruned tree).
fn bt(resolution_m: f32, rays: usize, expand: bool) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let mut storage = vec![0u8; 1 << 16];
    let mut set_storage = vec![0u8; update_set_storage_bytes(1024)];
    let config = OctreeConfig {
        resolution_m,
        ..OctreeConfig::default()
    };
    let mut tree = Octree::new(&mut storage, &config)?;
    let mut set = UpdateSet::new(&mut set_storage)?;
    let points = (0..rays).map(|i| {
        let a = i as f32 * 0.5;
        [2.0 * a.cos(), 2.0 * a.sin(), 0.3 * a]
    });
    tree.insert_points([0.1, 0.1, 0.1], points, &mut set)?;
    if expand {
        if let Some(key) = tree.key([0.1, 0.1, 0.1]) {
            tree.expand(key, 15)?;
        }
    }
    Ok(bt_bytes(&tree))
}

/// One frame of the tracker target: a texture shifted by `(dx, dy)` (each `byte as i8 >> 4`)
/// with a constant depth of `depth_raw / 5000` m (`None`: no depth).
fn tracker_frame(out: &mut Vec<u8>, dx: u8, depth_raw: Option<u16>) {
    out.extend([0, dx, 0]);
    match depth_raw {
        Some(d) => {
            out.push(1);
            out.extend(d.to_le_bytes());
        }
        None => out.push(0),
    }
}

/// The tracker target's header: 96x96, 3 levels, 64 features, 10 inliers, a 7-pixel LK
/// radius, `gate` (0 off, 1 homography, 2 fundamental), focal length 80, centred principal
/// point, texture seed 0x04030201 and `frames` frames.
fn tracker_header(gate: u8, frames: u8) -> Vec<u8> {
    vec![
        88,
        88,
        2,
        63,
        7,
        6,
        gate,
        0,
        60,
        128,
        128,
        1,
        2,
        3,
        4,
        frames - 1,
    ]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root: PathBuf = std::env::args()
        .nth(1)
        .ok_or("usage: fuzz_corpus DIR (the fuzz/corpus folder)")?
        .into();

    // Tracker: a camera moving one pixel a frame over a plane 2 m away; the same with a
    // black frame (lost) and frames after it (relocalisation); frames without depth.
    let mut moving = tracker_header(1, 8);
    for _ in 0..8 {
        tracker_frame(&mut moving, 16, Some(10_000));
    }
    write(&root, "tracker", "moving", &moving)?;
    let mut lost = tracker_header(0, 8);
    for i in 0..8 {
        if i == 4 {
            lost.extend([0x60, 0, 1, 0x10, 0x27]); // a black frame with depth
        } else {
            tracker_frame(&mut lost, 16, Some(10_000));
        }
    }
    write(&root, "tracker", "lost", &lost)?;
    let mut no_depth = tracker_header(2, 6);
    tracker_frame(&mut no_depth, 0, None);
    for _ in 0..5 {
        tracker_frame(&mut no_depth, 32, Some(5_000));
    }
    write(&root, "tracker", "fundamental", &no_depth)?;

    // Octree: default config, a 65,599-byte pool, a 256-entry set; a scan of four points,
    // a ray, a cell update, prune, max-likelihood, a query, a ray cast, the collision
    // checks, the stats, a round trip and a centre check.
    let p = |x: i8, y: i8, z: i8| [0u8, x as u8, 0, y as u8, 0, z as u8];
    let mut ops = vec![0u8, 0xFF, 0xFF, 8, 0];
    ops.push(1);
    ops.extend(p(0, 0, 0));
    ops.push(4);
    for q in [p(16, 0, 0), p(0, 16, 0), p(8, 8, 4), p(-16, 4, 2)] {
        ops.extend(q);
    }
    ops.push(0);
    ops.extend(p(1, 1, 1));
    ops.extend(p(12, -12, 3));
    ops.extend([3, 0, 10, 20, 30, 0x00, 0x08]);
    ops.extend([4, 0, 1, 1, 1, 8]);
    ops.extend([5, 6, 7]);
    ops.extend(p(8, 8, 4));
    ops.push(8);
    ops.extend(p(0, 0, 0));
    ops.extend(p(1, 0, 0));
    ops.extend([0, 80, 0]);
    ops.push(9);
    ops.extend(p(-1, -1, -1));
    ops.extend(p(1, 1, 1));
    ops.extend([1, 0, 4]);
    ops.extend([10, 16, 11, 12, 0, 5, 6, 7]);
    write(&root, "octree", "scan", &ops)?;
    // A depth image scan (4x4 at 1 m, the identity pose, every pixel), then a round trip.
    let mut depth = vec![0u8, 0xFF, 0x3F, 8, 0, 2, 3, 3];
    for _ in 0..16 {
        depth.extend(5000u16.to_le_bytes());
    }
    depth.extend(5000u16.to_le_bytes());
    depth.extend([0, 4, 4, 2, 2]);
    depth.extend([0; 6]);
    depth.extend([1, 11]);
    write(&root, "octree", "depth", &depth)?;

    // TUM: rgb.txt, depth.txt, groundtruth.txt.
    let rgb = "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n\
               1.000000 rgb/1.000000.png\n1.033333 rgb/1.033333.png\n1.066667 rgb/1.066667.png\n";
    let depth_list = "# depth maps\n1.001000 depth/1.001000.png\n1.035000 depth/1.035000.png\n\
                      1.080000 depth/1.080000.png\n";
    let gt = trajectory(3).to_tum_string();
    write(&root, "tum", "sequence", &files(&[rgb, depth_list, &gt]))?;
    let messy = "timestamp filename\n2.0,rgb/2.png\n1.0\trgb/1.png # late\n2.0 rgb/2b.png\n";
    write(
        &root,
        "tum",
        "messy",
        &files(&[
            messy,
            "1.01 d/1.png\n",
            "1 0 0 0 0 0 0 0\n2 nan 0 0 0 0 0 1\n",
        ]),
    )?;

    // KITTI: times.txt, calib.txt, poses.txt.
    let times = "0.000000e+00\n1.036400e-01\n2.073030e-01\n";
    let calib = "P0: 7.070912e+02 0.000000e+00 6.018873e+02 0.000000e+00 0.000000e+00 \
                 7.070912e+02 1.831104e+02 0.000000e+00 0.000000e+00 0.000000e+00 \
                 1.000000e+00 0.000000e+00\nP1: 1 2 3\n";
    let poses = "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.1 0 1 0 0 0 0 1 0.5\n\
                 0.9998 -0.0175 0 0.2 0.0175 0.9998 0 0 0 0 1 1.0\n";
    write(&root, "kitti", "sequence", &files(&[times, calib, poses]))?;

    // 7-Scenes: a pose, the intrinsics, a colour file name.
    let pose = "9.9950e-01 1.0000e-02 -3.0000e-02 1.0000e-01\n-1.0000e-02 9.9995e-01 \
                0.0000e+00 -2.0000e-01\n3.0000e-02 3.0000e-04 9.9955e-01 1.5000e+00\n\
                0 0 0 1\n";
    let intrinsics = "585 0 320\n0 585 240\n0 0 1\n";
    write(
        &root,
        "sevenscenes",
        "frame",
        &files(&[pose, intrinsics, "frame-000012.color.png"]),
    )?;
    let lost_pose = "-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n0 0 0 1\n";
    write(
        &root,
        "sevenscenes",
        "lost",
        &files(&[lost_pose, intrinsics, "frame-000000.color.jpg"]),
    )?;

    // Camera files.
    let fr1 = Camera::preset("fr1").ok_or("preset fr1")?;
    write(&root, "camera", "fr1", fr1.to_file_string().as_bytes())?;
    write(
        &root,
        "camera",
        "short",
        b"width 320\nheight 240\nfx 260.5\nfy 261\ncx 160 # centre\ncy 120\ndepth_factor 1000\n",
    )?;

    // Images: 8-bit gray, RGB and gray+alpha, 16-bit depth.
    let gray: Vec<u8> = (0..16 * 12).map(|i| (i * 7 % 256) as u8).collect();
    write(
        &root,
        "image",
        "gray.png",
        &png(16, 12, png::ColorType::Grayscale, false, &gray)?,
    )?;
    let rgb: Vec<u8> = (0..8 * 6 * 3).map(|i| (i * 13 % 256) as u8).collect();
    write(
        &root,
        "image",
        "rgb.png",
        &png(8, 6, png::ColorType::Rgb, false, &rgb)?,
    )?;
    let ga: Vec<u8> = (0..6 * 4 * 2).map(|i| (i * 31 % 256) as u8).collect();
    write(
        &root,
        "image",
        "gray-alpha.png",
        &png(6, 4, png::ColorType::GrayscaleAlpha, false, &ga)?,
    )?;
    let depth: Vec<u8> = (0..8u16 * 6)
        .flat_map(|i| (if i % 5 == 0 { 0 } else { 4000 + 37 * i }).to_be_bytes())
        .collect();
    write(
        &root,
        "image",
        "depth.png",
        &png(8, 6, png::ColorType::Grayscale, true, &depth)?,
    )?;

    // .bt files: pruned, and with an expanded cell.
    write(&root, "bt", "fan.bt", &bt(0.25, 12, false)?)?;
    write(&root, "bt", "expanded.bt", &bt(0.5, 3, true)?)?;

    // PLY clouds.
    let cloud = [
        CloudPoint {
            xyz: [0.0, 0.5, 1.0],
            rgb: [255, 0, 0],
        },
        CloudPoint {
            xyz: [-1.25, 2.0, f32::MIN_POSITIVE],
            rgb: [0, 128, 255],
        },
    ];
    write(&root, "ply", "two.ply", &ply_bytes(&cloud))?;
    write(&root, "ply", "empty.ply", &ply_bytes(&[]))?;
    Ok(())
}
