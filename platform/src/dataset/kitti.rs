//! KITTI odometry folders: `image_0/NNNNNN.png` (left gray camera), `times.txt` (one time in
//! seconds a line), `calib.txt` (`P0: ` followed by the 12 values of the 3x4 projection) and the
//! ground truth as `poses.txt` (12 values a line: the 3x4 camera-to-world matrix, row-major),
//! `groundtruth.txt` (TUM format), or `../../poses/NN.txt` of the official layout.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

use crate::dataset::camera::{Camera, KITTI_DEPTH_FACTOR};
use crate::dataset::list::{parse_f64, split_fields};
use crate::dataset::{choose_camera, Dataset, FrameRef, Layout};
use crate::error::{read_text, shorten, Error, Result, Warning};
use crate::image::image_size;
use crate::trajectory::{StampedPose, Trajectory};

/// Opens a KITTI odometry sequence folder; `camera` (`--camera`: a preset name or a camera file) is
/// used instead of the folder's own (see [`Dataset::open_with`]).
pub fn open(dir: &Path, camera: Option<&str>) -> Result<Dataset> {
    let mut warnings = Vec::new();
    let image_dir = dir.join("image_0");
    let mut images: Vec<PathBuf> = std::fs::read_dir(&image_dir)
        .map_err(|e| Error::io(&image_dir, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    images.sort();
    if images.is_empty() {
        return Err(Error::invalid(
            &image_dir,
            "no PNG image (expected NNNNNN.png files)",
        ));
    }
    check_numbering(&images)?;

    let times_path = dir.join("times.txt");
    let times = read_times(&times_path)?;
    if times.len() != images.len() {
        warnings.push(Warning::file(
            &times_path,
            format!(
                "{} times for {} images in image_0/: using the first {}",
                times.len(),
                images.len(),
                times.len().min(images.len())
            ),
        ));
    }
    let frames: Vec<FrameRef> = images
        .iter()
        .zip(&times)
        .map(|(p, &(t, line))| FrameRef {
            stamp: t,
            image: p.clone(),
            depth: None,
            listed: Some((times_path.clone(), line)),
            depth_listed: None,
        })
        .collect();
    if frames.is_empty() {
        return Err(Error::invalid(
            &times_path,
            "no time listed (expected one time in seconds a line)",
        ));
    }

    let (camera, camera_source) =
        choose_camera(dir, camera, KITTI_DEPTH_FACTOR, &mut warnings, |_| {
            let calib = dir.join("calib.txt");
            let (w, h) = image_size(&frames[0].image)?;
            Ok((read_calib(&calib, w, h)?, "calib.txt (P0)".to_string()))
        })?;

    let times: Vec<f64> = times.iter().map(|&(t, _)| t).collect();
    let ground_truth = read_ground_truth(dir, &times, &mut warnings)?;
    Ok(Dataset {
        layout: Layout::Kitti,
        root: dir.to_path_buf(),
        camera,
        camera_source,
        frames,
        ground_truth,
        depth_invalid: None,
        warnings,
    })
}

/// The images of `image_0/`, sorted, are frames 0, 1, 2, ... and take the times of `times.txt` in
/// that order: numbered names (`000000.png`) must follow each other, or every frame after a
/// missing one would get the time and pose of another.
fn check_numbering(images: &[PathBuf]) -> Result<()> {
    let number = |p: &PathBuf| {
        let stem = p.file_stem()?.to_str()?;
        stem.bytes()
            .all(|b| b.is_ascii_digit())
            .then(|| stem.parse::<u64>().ok())
            .flatten()
            .map(|n| (n, stem.len()))
    };
    let Some((first, digits)) = number(&images[0]) else {
        return Ok(());
    };
    for (k, p) in images.iter().enumerate().skip(1) {
        let expected = first + k as u64;
        match number(p) {
            Some((n, _)) if n == expected => {}
            _ => {
                let missing = images[0].with_file_name(format!("{expected:0digits$}.png"));
                return Err(Error::invalid(
                    &missing,
                    format!(
                        "not found, expected the images of image_0/ numbered without a gap from \
                         {} (this is frame {k}), but {} comes next",
                        shorten(
                            &images[0].file_name().unwrap_or_default().to_string_lossy(),
                            30
                        ),
                        shorten(&p.file_name().unwrap_or_default().to_string_lossy(), 30),
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Reads `times.txt`: one time in seconds a line, ascending; each with its one-based line.
/// Comments (`#`) and blank lines are skipped; anything else is an error naming the line.
pub fn read_times(path: &Path) -> Result<Vec<(f64, usize)>> {
    parse_times(path, &read_text(path)?)
}

/// Parses the text of a `times.txt` (see [`read_times`]); `path` is used in messages only.
pub fn parse_times(path: &Path, text: &str) -> Result<Vec<(f64, usize)>> {
    let mut out: Vec<(f64, usize)> = Vec::new();
    for (i, raw) in text.split('\n').enumerate() {
        let Some(fields) = split_fields(raw) else {
            continue;
        };
        if fields.is_empty() {
            continue;
        }
        let t = (fields.len() == 1)
            .then(|| parse_f64(fields[0]))
            .flatten()
            .filter(|t| t.is_finite())
            .ok_or_else(|| Error::parse(path, i + 1, "one time in seconds", raw))?;
        if let Some(&(prev, line)) = out.last().filter(|&&(prev, _)| t <= prev) {
            return Err(Error::parse(
                path,
                i + 1,
                format!("a time later than {prev} of line {line}"),
                raw,
            ));
        }
        out.push((t, i + 1));
    }
    Ok(out)
}

/// Reads the `P0` row of `calib.txt` as a pinhole camera of the given size.
pub fn read_calib(path: &Path, width: u32, height: u32) -> Result<Camera> {
    parse_calib(path, &read_text(path)?, width, height)
}

/// Parses the text of a `calib.txt` (see [`read_calib`]); `path` is used in messages only.
pub fn parse_calib(path: &Path, text: &str, width: u32, height: u32) -> Result<Camera> {
    for (i, raw) in text.split('\n').enumerate() {
        let Some(fields) = split_fields(raw) else {
            continue;
        };
        if fields.first() != Some(&"P0:") {
            continue;
        }
        let p: Vec<f64> = fields[1..].iter().filter_map(|f| parse_f64(f)).collect();
        if p.len() != 12 || fields.len() != 13 {
            return Err(Error::parse(
                path,
                i + 1,
                "`P0:` followed by 12 numbers",
                raw,
            ));
        }
        if p[0] <= 0.0 || p[5] <= 0.0 {
            return Err(Error::parse(
                path,
                i + 1,
                "positive focal lengths in P0",
                raw,
            ));
        }
        let mut cam = Camera::pinhole(width, height, p[0], p[5], p[2], p[6]);
        cam.depth_factor = KITTI_DEPTH_FACTOR;
        if let Some((_, expected)) = cam.problem() {
            return Err(Error::parse(
                path,
                i + 1,
                format!(
                    "P0 of a camera for the {width}x{height} images of image_0/, with {expected}"
                ),
                raw,
            ));
        }
        return Ok(cam);
    }
    Err(Error::invalid(
        path,
        "no `P0:` line (expected `P0: ` and 12 numbers)",
    ))
}

/// Parses one row of 12 numbers as a 3x4 camera-to-world matrix.
pub fn parse_pose_row(path: &Path, line: usize, raw: &str) -> Result<Isometry3<f64>> {
    let fields = split_fields(raw).unwrap_or_default();
    let v: Vec<f64> = fields.iter().filter_map(|f| parse_f64(f)).collect();
    if fields.len() != 12 || v.len() != 12 || v.iter().any(|x| !x.is_finite()) {
        return Err(Error::parse(
            path,
            line,
            "12 numbers (a 3x4 pose matrix, row-major)",
            raw,
        ));
    }
    let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    rigid_from_parts(m, [v[3], v[7], v[11]])
        .ok_or_else(|| Error::parse(path, line, "a rotation matrix in the 3x4 pose", raw))
}

/// A rigid transform from a 3x3 matrix that must be a rotation (to 1e-3) and a translation.
pub(crate) fn rigid_from_parts(m: Matrix3<f64>, t: [f64; 3]) -> Option<Isometry3<f64>> {
    let orth = (m.transpose() * m - Matrix3::identity()).abs().max();
    if orth.is_nan() || orth >= 1e-3 || m.determinant() < 0.0 {
        return None;
    }
    let r = Rotation3::from_matrix_eps(&m, 1e-12, 100, Rotation3::identity());
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Parses the text of a KITTI `poses.txt` (one 3x4 pose of 12 numbers a line), the pose on
/// the `k`-th pose line taking `times[k]`; poses beyond the last time are ignored with a
/// warning. `path` is used in messages only.
pub fn parse_poses(
    path: &Path,
    text: &str,
    times: &[f64],
    warnings: &mut Vec<Warning>,
) -> Result<Trajectory> {
    let mut poses = Vec::new();
    for (i, raw) in text.split('\n').enumerate() {
        if split_fields(raw).is_none_or(|f| f.is_empty()) {
            continue;
        }
        let pose = parse_pose_row(path, i + 1, raw)?;
        let Some(&stamp) = times.get(poses.len()) else {
            warnings.push(Warning::at(
                path,
                i + 1,
                "more poses than times: the rest is ignored",
            ));
            break;
        };
        poses.push(StampedPose { stamp, pose });
    }
    Ok(Trajectory::from_poses(poses))
}

fn read_ground_truth(dir: &Path, times: &[f64], warnings: &mut Vec<Warning>) -> Result<Trajectory> {
    let mut candidates = vec![dir.join("poses.txt")];
    if let (Some(seq), Some(root)) = (dir.file_name(), dir.parent().and_then(|p| p.parent())) {
        candidates.push(
            root.join("poses")
                .join(format!("{}.txt", seq.to_string_lossy())),
        );
    }
    for path in candidates {
        if !path.is_file() {
            continue;
        }
        return parse_poses(&path, &read_text(&path)?, times, warnings);
    }
    let tum = dir.join("groundtruth.txt");
    if tum.is_file() {
        let (t, w) = Trajectory::read_tum_with_warnings(&tum)?;
        warnings.extend(w);
        return Ok(t);
    }
    Ok(Trajectory::default())
}
