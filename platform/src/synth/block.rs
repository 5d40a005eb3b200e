//! The `block` preset of `slam synth`: the Nantong study's case. A still camera looks at a
//! textured block (a cuboid) that translates and rotates in front of a smooth background; for
//! a while a plain bar (the occluder) passes between them. Everything is analytic, so the
//! ground truth is exact.
//!
//! The folder it writes is an OTB sequence, so that `slam track-object` and the peers read it
//! as they read a benchmark:
//!
//! ```text
//! DIR/img/NNNNN.png          8-bit gray frames, numbered from 00001
//! DIR/depth/NNNNN.png        16-bit depth, metres * 5000 (TUM's factor), 0 = none
//! DIR/groundtruth_rect.txt   the block's box a frame, x,y,w,h (bounding box of its silhouette)
//! DIR/block_poses.txt        frame tx ty tz qx qy qz qw: camera_from_block (metres)
//! DIR/vertices.txt           frame u0 v0 ... u7 v7: the true image position of each vertex
//! DIR/occluder_rect.txt      the occluder's box a frame, 0,0,0,0 when out of view
//! DIR/camera.txt             fx, fy, cx, cy, width, height, block_size_m, depth_factor
//! ```
//!
//! A block point `p` (block frame: origin at the centre, axes along the edges) is seen at
//! `project(camera_from_block * p)`, with the pinhole `u = fx x / z + cx` and pixel centres at
//! integers. A pixel is the mean of its area, as a camera's pixel integrates the light falling
//! on it: 2x2 samples, and where they do not all see the same texture cell (an edge of the
//! pattern, the silhouette, the occluder) [`EDGE_SAMPLES`]^2 samples on a regular grid over the
//! pixel, so that an edge is rendered within 1/32 pixel of where the geometry puts it (2x2
//! samples alone quantise it to half a pixel, a quarter pixel off at worst). Gaussian noise of
//! 1 grey level (seeded) is added.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::image::write_png;

/// Frame width, pixels.
pub const WIDTH: usize = 640;
/// Frame height, pixels.
pub const HEIGHT: usize = 480;
/// Focal length, pixels.
pub const FOCAL: f64 = 525.0;
/// The block's sides, metres (x, y, z of its own frame).
pub const BLOCK_SIZE: [f64; 3] = [0.24, 0.18, 0.12];
/// Depth factor of depth/ (units per metre).
pub const DEPTH_FACTOR: f64 = 5000.0;
/// Texture cell side on the block's faces, metres.
const CELL_M: f64 = 0.02;
/// Samples a side of a pixel that straddles an edge (see the module documentation).
pub const EDGE_SAMPLES: usize = 16;

/// Frames of one period of the motion (10 s at 30 Hz): a sequence of fewer frames is the start
/// of the same motion, a longer one repeats it.
pub const PERIOD_FRAMES: usize = 300;

/// The block's pose in frame `k` (from 0): `camera_from_block`.
pub fn block_pose(k: usize) -> (Rotation3<f64>, Vector3<f64>) {
    let t = (k % PERIOD_FRAMES) as f64 / PERIOD_FRAMES as f64;
    let tau = std::f64::consts::TAU;
    let centre = Vector3::new(
        0.12 * (1.5 * tau * t).sin(),
        0.05 * (2.0 * tau * t).sin(),
        0.8 + 0.08 * (tau * t).sin(),
    );
    let roll = 25f64.to_radians() * (tau * t).sin();
    let yaw = (20.0 + 15.0 * (1.5 * tau * t).sin()).to_radians();
    let pitch = (-15.0 + 8.0 * (tau * t).cos()).to_radians();
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), roll)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), pitch)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), yaw);
    (r, centre)
}

/// The occluder in frame `k`: a bar `0.05 m` wide, 0.5 m in front of the camera, crossing the
/// view between 40% and 65% of each period (frames 120 to 194); its left edge x, metres.
fn occluder_x(k: usize) -> Option<f64> {
    let t = (k % PERIOD_FRAMES) as f64 / PERIOD_FRAMES as f64;
    (0.40..0.65)
        .contains(&t)
        .then(|| -0.35 + 0.7 * (t - 0.40) / 0.25)
}

const OCCLUDER_Z: f64 = 0.5;
const OCCLUDER_W: f64 = 0.05;
const BACKGROUND_Z: f64 = 2.5;

/// A small integer hash.
fn hash(a: i64, b: i64, c: u64) -> u64 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ c.wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 29;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^ (h >> 32)
}

/// Grey level of the block's surface at block point `p` on the face of axis `axis` and side
/// `sign`: cells of [`CELL_M`] with pseudo-random levels, shaded by the face. Also the cell's
/// identity (face and indices), to tell where a pixel straddles an edge.
fn block_texture(p: &Vector3<f64>, axis: usize, sign: f64) -> (f64, u64) {
    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
    let i = ((p[a] + 1.0) / CELL_M).floor() as i64;
    let j = ((p[b] + 1.0) / CELL_M).floor() as i64;
    let face = (2 * axis + usize::from(sign > 0.0)) as u64;
    let level = 25.0 + (hash(i, j, face + 11) % 200) as f64;
    let shade = [0.95, 0.85, 1.0, 0.8, 0.9, 0.75][face as usize % 6];
    (level * shade, hash(i, j, face + 3))
}

/// The nearest hit of the ray `o + s d` (block frame) with the block: distance, axis, side.
fn hit_block(o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, usize, f64)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    let mut axis = 0;
    let mut sign = 1.0;
    for k in 0..3 {
        let h = BLOCK_SIZE[k] / 2.0;
        if d[k].abs() < 1e-15 {
            if o[k].abs() > h {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h - o[k]) / d[k], (h - o[k]) / d[k]);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
            axis = k;
            sign = if a < b { -1.0 } else { 1.0 };
        }
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 0.0).then_some((t0, axis, sign))
}

/// What a ray of the camera sees: grey level, depth (z, metres), and the identity of the
/// surface piece (a texture cell, the occluder, the background: 0 and 1), which is constant
/// where the grey level has no edge.
fn shade(
    ray: &Vector3<f64>,
    pose: &(Rotation3<f64>, Vector3<f64>),
    occ: Option<f64>,
) -> (f64, f64, u64) {
    // Occluder: the plane z = OCCLUDER_Z, x in [occ, occ + w].
    if let Some(x0) = occ {
        let s = OCCLUDER_Z / ray[2];
        let x = ray[0] * s;
        if x >= x0 && x <= x0 + OCCLUDER_W {
            return (70.0, OCCLUDER_Z, 1);
        }
    }
    let (r, t) = pose;
    let o = r.inverse() * (-t);
    let d = r.inverse() * ray;
    if let Some((s, axis, sign)) = hit_block(&o, &d) {
        let p = o + d * s;
        let (g, id) = block_texture(&p, axis, sign);
        return (g, ray[2] * s, id | 2);
    }
    // Background: a smooth pattern on the plane z = BACKGROUND_Z.
    let s = BACKGROUND_Z / ray[2];
    let (x, y) = (ray[0] * s, ray[1] * s);
    let g = 120.0 + 25.0 * (2.1 * x).sin() * (1.7 * y).cos() + 10.0 * (0.9 * x + 1.3 * y).sin();
    (g, BACKGROUND_Z, 0)
}

/// The surface piece seen at image point `(x, y)` of `view` (see [`shade`]).
fn piece_at(
    view: &View,
    x: f64,
    y: f64,
    pose: &(Rotation3<f64>, Vector3<f64>),
    occ: Option<f64>,
) -> u64 {
    shade(&view.ray(x, y), pose, occ).2
}

/// The mean grey level over pixel `(x, y)`'s area (see the module documentation);
/// `corners` are the surface pieces seen at its four corners. A straight edge that crosses
/// the pixel leaves at least one corner on each side, so when the corners and the 2x2
/// samples see one piece, no edge of the pattern crosses the pixel (only a sliver thinner
/// than a pixel could) and the 2x2 mean is the area's mean (the background is smooth).
fn pixel_level(
    view: &View,
    x: f64,
    y: f64,
    corners: [u64; 4],
    pose: &(Rotation3<f64>, Vector3<f64>),
    occ: Option<f64>,
) -> f64 {
    let at = |sx: f64, sy: f64| shade(&view.ray(x + sx, y + sy), pose, occ);
    let mut acc = 0.0;
    let mut same = corners.iter().all(|&c| c == corners[0]);
    for (sx, sy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
        let (g, _, i) = at(sx, sy);
        acc += g;
        same &= i == corners[0];
    }
    if same {
        return acc / 4.0;
    }
    let n = EDGE_SAMPLES;
    let step = 1.0 / n as f64;
    let mut acc = 0.0;
    for j in 0..n {
        for i in 0..n {
            let (sx, sy) = (
                -0.5 + step * (i as f64 + 0.5),
                -0.5 + step * (j as f64 + 0.5),
            );
            acc += at(sx, sy).0;
        }
    }
    acc / (n * n) as f64
}

/// The still camera of a rendering: `width x height` pixels, the focal length scaled from
/// [`FOCAL`] at [`WIDTH`] (the same field of view at every size), the principal point at the
/// image centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Focal length, pixels.
    pub focal: f64,
}

impl View {
    /// The preset's own 640x480 camera.
    pub const FULL: View = View {
        width: WIDTH,
        height: HEIGHT,
        focal: FOCAL,
    };

    /// The camera of the same field of view at `width x height` (the firmware renders at
    /// 320x240, focal 262.5).
    pub fn scaled(width: usize, height: usize) -> View {
        View {
            width,
            height,
            focal: FOCAL * width as f64 / WIDTH as f64,
        }
    }

    /// Principal point `(cx, cy)`: the image centre, pixel centres at integers.
    pub fn centre(&self) -> (f64, f64) {
        (
            (self.width as f64 - 1.0) / 2.0,
            (self.height as f64 - 1.0) / 2.0,
        )
    }

    /// The camera ray of image point `(x, y)`.
    fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        let (cx, cy) = self.centre();
        Vector3::new((x - cx) / self.focal, (y - cy) / self.focal, 1.0)
    }

    /// The image position of camera point `p`.
    fn project(&self, p: &Vector3<f64>) -> [f64; 2] {
        let (cx, cy) = self.centre();
        [self.focal * p[0] / p[2] + cx, self.focal * p[1] / p[2] + cy]
    }
}

/// The image position of camera point `p` in the preset's 640x480 camera.
fn project(p: &Vector3<f64>) -> [f64; 2] {
    View::FULL.project(p)
}

/// The block's 8 vertices in the camera frame for `pose`.
fn vertices(pose: &(Rotation3<f64>, Vector3<f64>)) -> [Vector3<f64>; 8] {
    let mut v = [Vector3::zeros(); 8];
    for (i, out) in v.iter_mut().enumerate() {
        let s = |b: usize| if i & (1 << b) != 0 { 0.5 } else { -0.5 };
        let p = Vector3::new(
            s(0) * BLOCK_SIZE[0],
            s(1) * BLOCK_SIZE[1],
            s(2) * BLOCK_SIZE[2],
        );
        *out = pose.0 * p + pose.1;
    }
    v
}

/// Box `x,y,w,h` of image points.
fn bounds(points: impl Iterator<Item = [f64; 2]>) -> [f64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for [u, v] in points {
        x0 = x0.min(u);
        y0 = y0.min(v);
        x1 = x1.max(u);
        y1 = y1.max(v);
    }
    [x0, y0, x1 - x0, y1 - y0]
}

/// One image row to render: its index, its gray and depth pixels.
type Row<'a> = (usize, (&'a mut [u8], &'a mut [u16]));

/// Renders frame `k`: gray and depth (metres * DEPTH_FACTOR).
pub fn render(k: usize, seed: u64) -> (Vec<u8>, Vec<u16>) {
    render_view(k, seed, &View::FULL)
}

/// The block's box in frame `k` seen by `view`: `x, y, w, h`, the bounding box of its
/// vertices' images (as `groundtruth_rect.txt` at 640x480).
pub fn truth_box(k: usize, view: &View) -> [f64; 4] {
    let v = vertices(&block_pose(k));
    bounds(v.iter().map(|p| view.project(p)))
}

/// Renders frame `k` with the camera `view`: gray and depth (metres * DEPTH_FACTOR), each
/// `view.width * view.height` pixels. [`render`] is `view = View::FULL`.
pub fn render_view(k: usize, seed: u64, view: &View) -> (Vec<u8>, Vec<u16>) {
    let pose = block_pose(k);
    let occ = occluder_x(k);
    let (width, height) = (view.width, view.height);
    let mut gray = vec![0u8; width * height];
    let mut depth = vec![0u16; width * height];
    let rows: Vec<Row<'_>> = gray
        .chunks_mut(width.max(1))
        .zip(depth.chunks_mut(width.max(1)))
        .enumerate()
        .collect();
    let work = |(y, (g, d)): Row<'_>| {
        // The surface pieces at the pixel corners above and below the row.
        let fy = y as f64;
        let edge_row = |dy: f64| -> Vec<u64> {
            (0..=width)
                .map(|x| piece_at(view, x as f64 - 0.5, fy + dy, &pose, occ))
                .collect()
        };
        let (top, bottom) = (edge_row(-0.5), edge_row(0.5));
        for x in 0..width {
            let corners = [top[x], top[x + 1], bottom[x], bottom[x + 1]];
            let level = pixel_level(view, x as f64, fy, corners, &pose, occ);
            let z = shade(&view.ray(x as f64, fy), &pose, occ).1;
            // Box-Muller from two hashes: one grey level of noise.
            let h1 = (hash(x as i64, y as i64, seed ^ (k as u64) << 20) >> 11) as f64
                / (1u64 << 53) as f64;
            let h2 = (hash(y as i64, x as i64, seed ^ (k as u64) << 21 ^ 7) >> 11) as f64
                / (1u64 << 53) as f64;
            let noise = (-2.0 * (h1.max(1e-12)).ln()).sqrt() * (std::f64::consts::TAU * h2).cos();
            g[x] = (level + noise).round().clamp(0.0, 255.0) as u8;
            d[x] = (z * DEPTH_FACTOR).round().clamp(0.0, 65535.0) as u16;
        }
    };
    let mut rows = rows;
    let half = rows.len() / 2;
    let second = rows.split_off(half);
    std::thread::scope(|s| {
        s.spawn(|| second.into_iter().for_each(work));
        rows.into_iter().for_each(work);
    });
    (gray, depth)
}

/// Writes `n` frames of the block preset into `out` (see the module documentation).
pub fn write_block_sequence(out: &Path, n: usize, seed: u64) -> Result<()> {
    if n == 0 {
        return Err(Error::data(
            "slam synth --preset block: --frames must be at least 1",
        ));
    }
    for sub in ["img", "depth"] {
        let d = out.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    let (mut gt, mut poses, mut verts, mut occ) =
        (String::new(), String::new(), String::new(), String::new());
    poses.push_str("# frame tx ty tz qx qy qz qw (camera_from_block, metres)\n");
    verts.push_str(
        "# frame u0 v0 ... u7 v7 (vertex i at ((i&1)-0.5, (i>>1&1)-0.5, (i>>2&1)-0.5) * size)\n",
    );
    for k in 0..n {
        let (gray, depth) = render(k, seed);
        let name = format!("{:05}.png", k + 1);
        write_png(
            &out.join("img").join(&name),
            WIDTH,
            HEIGHT,
            png::ColorType::Grayscale,
            false,
            &gray,
        )?;
        let be: Vec<u8> = depth.iter().flat_map(|d| d.to_be_bytes()).collect();
        write_png(
            &out.join("depth").join(&name),
            WIDTH,
            HEIGHT,
            png::ColorType::Grayscale,
            true,
            &be,
        )?;
        let pose = block_pose(k);
        let v = vertices(&pose);
        let img: Vec<[f64; 2]> = v.iter().map(project).collect();
        let [x, y, w, h] = bounds(img.iter().copied());
        let _ = writeln!(gt, "{x:.3},{y:.3},{w:.3},{h:.3}");
        let q = UnitQuaternion::from_rotation_matrix(&pose.0);
        let _ = writeln!(
            poses,
            "{} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
            k + 1,
            pose.1[0],
            pose.1[1],
            pose.1[2],
            q.i,
            q.j,
            q.k,
            q.w
        );
        let _ = write!(verts, "{}", k + 1);
        for [u, vv] in &img {
            let _ = write!(verts, " {u:.4} {vv:.4}");
        }
        verts.push('\n');
        match occluder_x(k) {
            Some(x0) => {
                let [u0, _] = project(&Vector3::new(x0, 0.0, OCCLUDER_Z));
                let [u1, _] = project(&Vector3::new(x0 + OCCLUDER_W, 0.0, OCCLUDER_Z));
                let (a, b) = (u0.max(0.0), u1.min(WIDTH as f64));
                if a < b {
                    let _ = writeln!(occ, "{a:.3},0,{:.3},{HEIGHT}", b - a);
                } else {
                    occ.push_str("0,0,0,0\n");
                }
            }
            None => occ.push_str("0,0,0,0\n"),
        }
    }
    let files = [
        ("groundtruth_rect.txt", gt),
        ("block_poses.txt", poses),
        ("vertices.txt", verts),
        ("occluder_rect.txt", occ),
        (
            "camera.txt",
            format!(
                "# slam synth --preset block: a still pinhole camera, no distortion\nfx = {FOCAL}\nfy = {FOCAL}\ncx = {}\ncy = {}\nwidth = {WIDTH}\nheight = {HEIGHT}\nblock_size_m = {} {} {}\ndepth_factor = {DEPTH_FACTOR}\n",
                (WIDTH as f64 - 1.0) / 2.0,
                (HEIGHT as f64 - 1.0) / 2.0,
                BLOCK_SIZE[0],
                BLOCK_SIZE[1],
                BLOCK_SIZE[2]
            ),
        ),
    ];
    for (name, text) in files {
        crate::output::write_file(&out.join(name), text.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vertices project inside the truth box, the box is inside the image, and the rendered
    /// frame shows the block (textured) inside the box and the smooth background outside it.
    #[test]
    fn ground_truth_agrees_with_the_rendering() {
        for k in [0, 77, 150, 299] {
            let pose = block_pose(k);
            let img: Vec<[f64; 2]> = vertices(&pose).iter().map(project).collect();
            let [x, y, w, h] = bounds(img.iter().copied());
            assert!(x > 0.0 && y > 0.0 && x + w < WIDTH as f64 && y + h < HEIGHT as f64);
            let (gray, depth) = render(k, 1);
            // The block's centre pixel has the block's depth; a corner of the image is far.
            let c = project(&pose.1);
            let (u, v) = (c[0].round() as usize, c[1].round() as usize);
            let z = f64::from(depth[v * WIDTH + u]) / DEPTH_FACTOR;
            if occluder_x(k).is_none() {
                assert!((z - pose.1[2]).abs() < BLOCK_SIZE[0], "frame {k}: z {z}");
            }
            assert_eq!(f64::from(depth[0]) / DEPTH_FACTOR, BACKGROUND_Z);
            // Outside the box (5 px margin) every pixel is background or occluder.
            for yy in (0..HEIGHT).step_by(7) {
                for xx in (0..WIDTH).step_by(7) {
                    let (fx, fy) = (xx as f64, yy as f64);
                    if fx < x - 5.0 || fx > x + w + 5.0 || fy < y - 5.0 || fy > y + h + 5.0 {
                        let z = f64::from(depth[yy * WIDTH + xx]) / DEPTH_FACTOR;
                        assert!(
                            z == BACKGROUND_Z || z == OCCLUDER_Z,
                            "frame {k} ({xx}, {yy}): {z}"
                        );
                    }
                }
            }
            let _ = gray;
        }
        // The occluder crosses the view in the middle of the sequence only.
        assert!(occluder_x(100).is_none() && occluder_x(150).is_some());
    }

    /// At half the size the camera sees the same: the box is the full-size one halved (a
    /// half-size pixel centre `u'` is at `u = 2u' + 0.5`), and the frame shows the block's
    /// depth at its centre and the background in a corner.
    #[test]
    fn a_scaled_view_sees_the_same_scene() {
        let half = View::scaled(WIDTH / 2, HEIGHT / 2);
        assert_eq!(View::scaled(WIDTH, HEIGHT), View::FULL);
        for k in [0, 40] {
            let [x, y, w, h] = truth_box(k, &View::FULL);
            let [hx, hy, hw, hh] = truth_box(k, &half);
            for (a, b) in [
                (hx, x / 2.0 - 0.25),
                (hy, y / 2.0 - 0.25),
                (hw, w / 2.0),
                (hh, h / 2.0),
            ] {
                assert!((a - b).abs() < 1e-9, "frame {k}: {a} vs {b}");
            }
            let (gray, depth) = render_view(k, 1, &half);
            assert_eq!(gray.len(), half.width * half.height);
            let pose = block_pose(k);
            let c = half.project(&pose.1);
            let (u, v) = (c[0].round() as usize, c[1].round() as usize);
            let z = f64::from(depth[v * half.width + u]) / DEPTH_FACTOR;
            assert!((z - pose.1[2]).abs() < BLOCK_SIZE[0], "frame {k}: z {z}");
            assert_eq!(f64::from(depth[0]) / DEPTH_FACTOR, BACKGROUND_Z);
        }
    }
}
