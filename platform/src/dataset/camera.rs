//! Pinhole cameras with Brown-Conrady distortion: the TUM presets and a small text file format.
//!
//! The camera file (`camera.txt` in a dataset folder) holds one `key value` pair a line, `#`
//! starting a comment:
//!
//! ```text
//! # slam camera file
//! width 640
//! height 480
//! fx 517.3
//! fy 516.5
//! cx 318.6
//! cy 255.3
//! k1 0.2624      # optional distortion terms, 0 when absent: k1 k2 p1 p2 k3
//! k2 -0.9531
//! p1 -0.0054
//! p2 0.0026
//! k3 1.1633
//! depth_factor 5000   # depth PNG units per metre (optional, 5000 when absent)
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::dataset::list::{parse_f64, split_fields};
use crate::error::{read_text, shorten, strip_bom, Error, Result, MAX_PATH_CHARS};

/// The largest image side a camera may have: the tracker's (`slam_core`'s `MAX_IMAGE_DIM`).
pub const MAX_SIDE: usize = slam_core::config::MAX_IMAGE_DIM;

/// The file name under which a dataset folder carries its camera.
pub const CAMERA_FILE_NAME: &str = "camera.txt";

/// Depth units per metre of the TUM RGB-D benchmark.
pub const TUM_DEPTH_FACTOR: f64 = 5000.0;

/// Depth units per metre of 7-Scenes (millimetres).
pub const SEVEN_SCENES_DEPTH_FACTOR: f64 = 1000.0;

/// Depth units per metre given to KITTI cameras (KITTI odometry has no depth images).
pub const KITTI_DEPTH_FACTOR: f64 = 1.0;

/// A pinhole camera with radial-tangential distortion and the depth scale of its sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, in pixels.
    pub fx: f64,
    /// Focal length along y, in pixels.
    pub fy: f64,
    /// Principal point x, in pixels.
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
    /// Distortion `[k1, k2, p1, p2, k3]` (OpenCV order); all zero for none.
    pub distortion: [f64; 5],
    /// Raw depth units per metre (5000 for TUM, 1000 for 7-Scenes).
    pub depth_factor: f64,
}

/// The names accepted by [`Camera::preset`].
pub const PRESET_NAMES: [&str; 4] = ["fr1", "fr2", "fr3", "ros-default"];

impl Camera {
    /// An undistorted camera.
    pub fn pinhole(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Camera {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion: [0.0; 5],
            depth_factor: TUM_DEPTH_FACTOR,
        }
    }

    /// The TUM RGB-D presets, with the values of the benchmark's web page: `fr1`, `fr2`, `fr3`
    /// and `ros-default` (`freiburg1` ... are accepted too). 640x480, depth factor 5000.
    pub fn preset(name: &str) -> Option<Self> {
        let cam = |fx, fy, cx, cy, d| Camera {
            distortion: d,
            ..Camera::pinhole(640, 480, fx, fy, cx, cy)
        };
        match name.to_ascii_lowercase().as_str() {
            "fr1" | "freiburg1" => Some(cam(
                517.3,
                516.5,
                318.6,
                255.3,
                [0.2624, -0.9531, -0.0054, 0.0026, 1.1633],
            )),
            "fr2" | "freiburg2" => Some(cam(
                520.9,
                521.0,
                325.1,
                249.7,
                [0.2312, -0.7849, -0.0033, -0.0001, 0.9172],
            )),
            "fr3" | "freiburg3" => Some(cam(535.4, 539.2, 320.1, 247.6, [0.0; 5])),
            "ros-default" | "ros" | "default" => Some(cam(525.0, 525.0, 319.5, 239.5, [0.0; 5])),
            _ => None,
        }
    }

    /// A preset name, or else the path of a camera file.
    pub fn from_preset_or_file(spec: &str) -> Result<Self> {
        if let Some(c) = Camera::preset(spec) {
            return Ok(c);
        }
        let path = Path::new(spec);
        if path.exists() {
            return Camera::read(path);
        }
        Err(Error::data(format!(
            "`{}` is neither a camera preset ({}) nor an existing camera file",
            shorten(spec, MAX_PATH_CHARS),
            PRESET_NAMES.join(", ")
        )))
    }

    /// True when any distortion term is non-zero.
    pub fn is_distorted(&self) -> bool {
        self.distortion.iter().any(|&d| d != 0.0)
    }

    /// Projects a point in camera coordinates (z forward) to distorted pixel coordinates;
    /// `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if p[2] <= 0.0 {
            return None;
        }
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// Reads a camera file (format in the module documentation).
    pub fn read(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Camera::parse(path, &text)
    }

    /// Parses the text of a camera file; `path` is used in messages only.
    ///
    /// A leading byte-order mark, comments and blank lines are skipped. Every other line is one
    /// `key value` pair, each key at most once. The camera must be usable ([`Camera::problem`]);
    /// an error names the line of the value at fault.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        const KEYS: &str = "one of width, height, fx, fy, cx, cy, k1, k2, p1, p2, k3, depth_factor";
        // Per key: its value and its line.
        let mut vals: [Option<(f64, usize)>; 12] = [None; 12];
        let names = [
            "width",
            "height",
            "fx",
            "fy",
            "cx",
            "cy",
            "k1",
            "k2",
            "p1",
            "p2",
            "k3",
            "depth_factor",
        ];
        for (i, raw) in strip_bom(text).split('\n').enumerate() {
            let line = i + 1;
            let Some(fields) = split_fields(raw) else {
                continue;
            };
            if fields.is_empty() {
                continue;
            }
            if fields.len() != 2 {
                return Err(Error::parse(path, line, "`key value`", raw));
            }
            let k = names
                .iter()
                .position(|n| n.eq_ignore_ascii_case(fields[0]))
                .ok_or_else(|| Error::parse(path, line, KEYS, raw))?;
            if let Some((_, first)) = vals[k] {
                return Err(Error::parse(
                    path,
                    line,
                    format!(
                        "each key once, but `{}` was given on line {first}",
                        names[k]
                    ),
                    raw,
                ));
            }
            let v = parse_f64(fields[1])
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        line,
                        format!("a finite number after `{}`", names[k]),
                        raw,
                    )
                })?;
            vals[k] = Some((v, line));
        }
        let lines = strip_bom(text).split('\n').collect::<Vec<_>>();
        // An error on key `k`'s line.
        let at = |k: usize, expected: String| {
            let (_, line) = vals[k].expect("a value of the key");
            Error::parse(path, line, expected, lines[line - 1])
        };
        let need = |k: usize| {
            vals[k].map(|(v, _)| v).ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("missing `{}` (expected `{} VALUE`)", names[k], names[k]),
                )
            })
        };
        let dim = |k: usize| -> Result<u32> {
            let v = need(k)?;
            if v >= 1.0 && v <= MAX_SIDE as f64 && v.fract() == 0.0 {
                Ok(v as u32)
            } else {
                Err(at(
                    k,
                    format!("a whole number of pixels from 1 to {MAX_SIDE}"),
                ))
            }
        };
        let cam = Camera {
            width: dim(0)?,
            height: dim(1)?,
            fx: need(2)?,
            fy: need(3)?,
            cx: need(4)?,
            cy: need(5)?,
            distortion: [6, 7, 8, 9, 10].map(|k| vals[k].map_or(0.0, |(v, _)| v)),
            depth_factor: vals[11].map_or(TUM_DEPTH_FACTOR, |(v, _)| v),
        };
        match cam.problem() {
            Some((key, expected)) => {
                let k = names.iter().position(|&n| n == key).expect("a key name");
                Err(at(k, expected))
            }
            None => Ok(cam),
        }
    }

    /// The first value that makes the camera unusable, as `(key, what was expected)`: a side
    /// outside 1..=[`MAX_SIDE`], a focal length or depth factor that is not positive, a
    /// principal point outside the image, a value that is not finite. `None` when the camera
    /// is fine. The keys are those of the camera file.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        for (key, side) in [("width", self.width), ("height", self.height)] {
            if !(1..=MAX_SIDE as u32).contains(&side) {
                return Some((
                    key,
                    format!("a whole number of pixels from 1 to {MAX_SIDE}"),
                ));
            }
        }
        for (key, v) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("depth_factor", self.depth_factor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Some((key, format!("a positive `{key}`")));
            }
        }
        for (key, v, side, axis) in [
            ("cx", self.cx, self.width, "width"),
            ("cy", self.cy, self.height, "height"),
        ] {
            if !(v.is_finite() && (0.0..=f64::from(side)).contains(&v)) {
                return Some((
                    key,
                    format!(
                        "a principal point inside the image: `{key}` from 0 to the {axis} {side}"
                    ),
                ));
            }
        }
        let keys = ["k1", "k2", "p1", "p2", "k3"];
        if let Some(k) = self.distortion.iter().position(|d| !d.is_finite()) {
            return Some((keys[k], format!("a finite `{}`", keys[k])));
        }
        None
    }

    /// The camera as camera-file text (readable by [`Camera::parse`]).
    pub fn to_file_string(&self) -> String {
        let mut s = String::from("# slam camera file: pinhole intrinsics in pixels, distortion k1 k2 p1 p2 k3, depth units per metre\n");
        let _ = writeln!(s, "width {}\nheight {}", self.width, self.height);
        let _ = writeln!(
            s,
            "fx {}\nfy {}\ncx {}\ncy {}",
            self.fx, self.fy, self.cx, self.cy
        );
        for (name, v) in ["k1", "k2", "p1", "p2", "k3"].iter().zip(self.distortion) {
            let _ = writeln!(s, "{name} {v}");
        }
        let _ = writeln!(s, "depth_factor {}", self.depth_factor);
        s
    }

    /// Writes the camera file, whole or not at all ([`crate::output::write_file`]).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::output::write_file(path, self.to_file_string().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_hold_the_tum_values() {
        let fr1 = Camera::preset("fr1").unwrap();
        assert_eq!(
            (fr1.fx, fr1.fy, fr1.cx, fr1.cy),
            (517.3, 516.5, 318.6, 255.3)
        );
        assert_eq!(fr1.distortion, [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]);
        let fr2 = Camera::preset("freiburg2").unwrap();
        assert_eq!(fr2.distortion[4], 0.9172);
        let fr3 = Camera::preset("FR3").unwrap();
        assert!(!fr3.is_distorted());
        assert_eq!(Camera::preset("ros-default").unwrap().cx, 319.5);
        assert!(Camera::preset("fr4").is_none());
    }

    #[test]
    fn file_round_trip_and_errors() {
        let p = Path::new("camera.txt");
        let fr1 = Camera::preset("fr1").unwrap();
        assert_eq!(Camera::parse(p, &fr1.to_file_string()).unwrap(), fr1);
        let e = Camera::parse(p, "width 640\nheight 480\nfx 1\nfy 1\ncx 1\nfocal 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("camera.txt:6: expected one of width"), "{e}");
        let e = Camera::parse(p, "width 640\nheight 480\nfx 1\nfy 1\ncx 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing `cy`"), "{e}");
        assert!(Camera::parse(p, "width 64.5\n").is_err());
    }

    #[test]
    fn projection_without_distortion_is_pinhole() {
        let c = Camera::preset("fr3").unwrap();
        let [u, v] = c.project([0.1, -0.2, 2.0]).unwrap();
        assert!((u - (320.1 + 535.4 * 0.05)).abs() < 1e-12);
        assert!((v - (247.6 - 539.2 * 0.1)).abs() < 1e-12);
        assert!(c.project([0.0, 0.0, -1.0]).is_none());
    }
}
