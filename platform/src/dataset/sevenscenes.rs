//! 7-Scenes / 3DMatch folders: `frame-XXXXXX.color.png|jpg`, `frame-XXXXXX.depth.png`
//! (millimetres; 0 and 65535 mean missing), `frame-XXXXXX.pose.txt` (4x4 camera-to-world, the
//! ground truth) and `camera-intrinsics.txt` (3x3 matrix). Frame i gets timestamp i/30 s.

use std::path::Path;

use nalgebra::Matrix3;

use crate::dataset::camera::{Camera, SEVEN_SCENES_DEPTH_FACTOR};
use crate::dataset::kitti::rigid_from_parts;
use crate::dataset::list::{parse_f64, split_fields};
use crate::dataset::{choose_camera, Dataset, FrameRef, Layout};
use crate::error::{read_text, Error, Result, Warning};
use crate::image::image_size;
use crate::trajectory::{StampedPose, Trajectory};

/// The frame rate of the Kinect recordings.
pub const FRAME_RATE: f64 = 30.0;

/// The raw depth value that means "missing" besides 0.
pub const DEPTH_INVALID: u16 = 65535;

/// The frame index of a `frame-XXXXXX.color.png|jpg` file name.
pub fn parse_color_name(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("frame-")?;
    let (digits, ext) = rest.split_once(".color.")?;
    if !matches!(ext.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg") {
        return None;
    }
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Opens a 7-Scenes sequence folder; `camera` (`--camera`: a preset name or a camera file) is
/// used instead of the folder's own (see [`Dataset::open_with`]).
pub fn open(dir: &Path, camera: Option<&str>) -> Result<Dataset> {
    let mut warnings = Vec::new();
    let mut colour: Vec<(u32, String, std::path::PathBuf)> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let index = parse_color_name(&name)?;
            let stem = name.split_once(".color.")?.0.to_string();
            Some((index, stem, e.path()))
        })
        .collect();
    colour.sort();
    if colour.is_empty() {
        return Err(Error::invalid(dir, "no frame-XXXXXX.color.png|jpg file"));
    }
    if let Some(w) = colour.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(Error::invalid(
            &w[1].2,
            format!(
                "frame {} exists both as PNG and JPEG (expected one colour file a frame)",
                w[0].0
            ),
        ));
    }

    // A folder with depth images has one for every frame: a missing one is an error when its
    // frame is read, not a frame silently tracked without depth.
    let depth_of = |stem: &str| dir.join(format!("{stem}.depth.png"));
    let has_depth = colour.iter().any(|(_, stem, _)| depth_of(stem).is_file());
    let mut frames = Vec::with_capacity(colour.len());
    let mut poses = Vec::with_capacity(colour.len());
    for (index, stem, path) in &colour {
        let stamp = *index as f64 / FRAME_RATE;
        frames.push(FrameRef {
            stamp,
            image: path.clone(),
            depth: has_depth.then(|| depth_of(stem)),
            listed: None,
            depth_listed: None,
        });
        let pose_path = dir.join(format!("{stem}.pose.txt"));
        if pose_path.is_file() {
            match read_pose(&pose_path)? {
                Some(pose) => poses.push(StampedPose { stamp, pose }),
                None => warnings.push(Warning::file(
                    &pose_path,
                    "pose is not finite (tracking lost), skipped",
                )),
            }
        }
    }

    let (camera, camera_source) = choose_camera(
        dir,
        camera,
        SEVEN_SCENES_DEPTH_FACTOR,
        &mut warnings,
        |warnings| {
            let (w, h) = image_size(&frames[0].image)?;
            let intr = dir.join("camera-intrinsics.txt");
            Ok(if intr.is_file() {
                (
                    read_intrinsics(&intr, w, h)?,
                    "camera-intrinsics.txt".to_string(),
                )
            } else {
                warnings.push(Warning::file(
                    dir,
                    "no camera-intrinsics.txt: using the 7-Scenes default fx = fy = 585, cx = 320, cy = 240",
                ));
                let mut c = Camera::pinhole(w, h, 585.0, 585.0, 320.0, 240.0);
                c.depth_factor = SEVEN_SCENES_DEPTH_FACTOR;
                (c, "7-Scenes default".to_string())
            })
        },
    )?;

    Ok(Dataset {
        layout: Layout::SevenScenes,
        root: dir.to_path_buf(),
        camera,
        camera_source,
        frames,
        ground_truth: Trajectory::from_poses(poses),
        depth_invalid: Some(DEPTH_INVALID),
        warnings,
    })
}

/// Parses the numbers of a small matrix file (`rows` lines of `cols` numbers).
fn parse_matrix(path: &Path, text: &str, rows: usize, cols: usize) -> Result<Vec<f64>> {
    let mut out = Vec::with_capacity(rows * cols);
    let mut seen = 0;
    for (i, raw) in text.split('\n').enumerate() {
        let Some(fields) = split_fields(raw) else {
            continue;
        };
        if fields.is_empty() {
            continue;
        }
        let expected = format!(
            "{cols} numbers (row {} of a {rows}x{cols} matrix)",
            seen + 1
        );
        if seen == rows || fields.len() != cols {
            return Err(Error::parse(path, i + 1, expected, raw));
        }
        for f in &fields {
            out.push(parse_f64(f).ok_or_else(|| Error::parse(path, i + 1, expected.clone(), raw))?);
        }
        seen += 1;
    }
    if seen != rows {
        return Err(Error::invalid(
            path,
            format!("{seen} rows, expected a {rows}x{cols} matrix"),
        ));
    }
    Ok(out)
}

/// Reads a 4x4 camera-to-world pose; `None` when it holds non-finite values (3DMatch marks lost
/// frames with `-inf`).
pub fn read_pose(path: &Path) -> Result<Option<nalgebra::Isometry3<f64>>> {
    parse_pose(path, &read_text(path)?)
}

/// Parses the text of a `frame-XXXXXX.pose.txt` (see [`read_pose`]); `path` is used in
/// messages only.
pub fn parse_pose(path: &Path, text: &str) -> Result<Option<nalgebra::Isometry3<f64>>> {
    let v = parse_matrix(path, text, 4, 4)?;
    if v.iter().any(|x| !x.is_finite()) {
        return Ok(None);
    }
    let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    rigid_from_parts(m, [v[3], v[7], v[11]])
        .map(Some)
        .ok_or_else(|| {
            Error::invalid(
                path,
                "expected a rigid 4x4 pose (rotation block is not a rotation)",
            )
        })
}

/// Reads `camera-intrinsics.txt` (3x3 matrix `fx 0 cx / 0 fy cy / 0 0 1`).
pub fn read_intrinsics(path: &Path, width: u32, height: u32) -> Result<Camera> {
    parse_intrinsics(path, &read_text(path)?, width, height)
}

/// Parses the text of a `camera-intrinsics.txt` (see [`read_intrinsics`]); `path` is used in
/// messages only.
pub fn parse_intrinsics(path: &Path, text: &str, width: u32, height: u32) -> Result<Camera> {
    let k = parse_matrix(path, text, 3, 3)?;
    if !(k[0] > 0.0 && k[4] > 0.0) {
        return Err(Error::invalid(
            path,
            "expected positive focal lengths on the diagonal",
        ));
    }
    let mut c = Camera::pinhole(width, height, k[0], k[4], k[2], k[5]);
    c.depth_factor = SEVEN_SCENES_DEPTH_FACTOR;
    match c.problem() {
        Some((_, expected)) => Err(Error::invalid(
            path,
            format!("expected the intrinsics of a camera for the {width}x{height} colour images, with {expected}"),
        )),
        None => Ok(c),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_names() {
        assert_eq!(parse_color_name("frame-000012.color.jpg"), Some(12));
        assert_eq!(parse_color_name("frame-000012.color.png"), Some(12));
        assert_eq!(parse_color_name("frame-000012.depth.png"), None);
        assert_eq!(parse_color_name("frame-.color.png"), None);
        assert_eq!(parse_color_name("frame-12a.color.png"), None);
    }
}
