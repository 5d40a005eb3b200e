//! The object's 6-DoF pose relative to the camera, by PnP from its tracked corners.
//!
//! A corner's position on the object (the object's model point, metres, in the object's own
//! frame) comes from one of two sources when the corner is found:
//!
//! - depth: the corner's pixel unprojected at its measured depth, through the object's pose
//!   at that frame (the first frame's camera frame, when the object frame is defined as it);
//! - a known box model: the corner's viewing ray intersected with the box (a cuboid of given
//!   size centred on the object frame's origin), seen at a known pose.
//!
//! Each frame, [`object_pose`] solves PnP RANSAC ([`crate::geometry::pnp::solve_pnp_ransac`])
//! between the model points and the corners' pixels: `camera_from_object`, with its inlier
//! count. [`object_pose_checked`] also says whether the pose can be trusted ([`PoseTrust`]):
//! enough inliers, a large enough share of the points, a small reprojection residual, inliers
//! spread over the image, and a pose the inliers constrain (its predicted uncertainty from
//! the information matrix of the inliers' reprojections).
//!
//! A corner's depth is read with [`corner_depth`], which refuses a corner on a depth edge:
//! a corner on the object's silhouette, whose nearest pixel may be the background's depth,
//! would give a model point far behind the object, one that agrees with its pixel in the
//! frame it was lifted in and drags every later pose (issue 14: four such corners of fifty
//! bent the block's pose by up to 6.8 cm and 13.7 degrees).

use nalgebra::{ComplexField, Matrix3, Matrix6, SMatrix, Vector3};

use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::{solve_pnp_ransac, PnpConfig, PnpResult};
use crate::geometry::se3::Pose;
use crate::geometry::Point2;
use crate::Error;

/// The model point of a corner seen at `pixel` with depth `depth_m` (metres, along the
/// optical axis), for an object at `camera_from_object`: `object_from_camera *
/// unproject(pixel, depth)`. `None` for a depth that is not positive and finite.
pub fn model_point_from_depth(
    camera: &PinholeCamera,
    camera_from_object: &Pose,
    pixel: Point2,
    depth_m: f32,
) -> Option<[f32; 3]> {
    if !(depth_m > 0.0) || !depth_m.is_finite() {
        return None;
    }
    let p = camera.unproject(pixel.to_f32(), depth_m);
    Some(camera_from_object.inverse().transform_array(p))
}

/// The model point of a corner seen at `pixel` on a cuboid of `size` (metres, full sides
/// along the object's x, y, z) centred on the object's origin, seen at `camera_from_object`:
/// the nearest intersection of the pixel's viewing ray with the cuboid (slab method). `None`
/// when the ray misses it or the size is not positive.
pub fn model_point_on_cuboid(
    camera: &PinholeCamera,
    camera_from_object: &Pose,
    size: [f32; 3],
    pixel: Point2,
) -> Option<[f32; 3]> {
    if !size.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return None;
    }
    let object_from_camera = camera_from_object.inverse();
    // The ray from the camera centre in object coordinates.
    let origin = object_from_camera.translation;
    let b = camera.bearing(pixel.to_f32());
    let dir = object_from_camera.rotation * Vector3::new(b[0], b[1], b[2]);
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let half = size[k] / 2.0;
        let (o, d) = (origin[k], dir[k]);
        if d.abs() < 1e-12 {
            if o < -half || o > half {
                return None;
            }
            continue;
        }
        let (a, c) = ((-half - o) / d, (half - o) / d);
        let (near, far) = if a < c { (a, c) } else { (c, a) };
        t0 = t0.max(near);
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    if !(t0 > 0.0) || !t0.is_finite() {
        return None;
    }
    let p = origin + dir * t0;
    Some([p[0], p[1], p[2]])
}

/// The object's pose: PnP RANSAC from the model points `model[i]` seen at `pixels[i]`
/// (undistorted), with `prior` (the last pose) scored first. `inliers[i]` marks the inliers.
/// `Ok(None)` when no pose has [`PnpConfig::min_inliers`] inliers; errors as
/// [`solve_pnp_ransac`]'s.
pub fn object_pose(
    model: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    prior: Option<Pose>,
    cfg: &PnpConfig,
    inliers: &mut [bool],
) -> Result<Option<PnpResult>, Error> {
    solve_pnp_ransac(model, pixels, camera, prior, cfg, inliers)
}

/// The depth-edge test of [`corner_depth`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DepthEdgeConfig {
    /// Half-side of the square of pixels around the corner's nearest pixel that must all hold
    /// a depth close to its own. Default 2 (5x5): a corner within two pixels of a depth edge
    /// is refused, which also covers the sub-pixel motion of the corner between frames.
    pub radius: usize,
    /// Largest difference between a pixel of the square and the centre's depth, as a fraction
    /// of the centre's depth. Default 0.02 (1.6 cm at 0.8 m): a face tilted by 60 degrees
    /// changes depth by 0.33% a pixel at f = 525, so a 5x5 square of one face stays within
    /// 0.7%, while the step from an object to what lies behind it is far larger.
    pub max_step_ratio: f32,
}

impl Default for DepthEdgeConfig {
    fn default() -> Self {
        Self {
            radius: 2,
            max_step_ratio: 0.02,
        }
    }
}

/// The depth (metres) at `pixel`'s nearest pixel, read by `depth(x, y)` (`None` outside the
/// image or without depth), or `None` when the corner is on a depth edge: some pixel of the
/// `(2 radius + 1)^2` square around it has no depth or one differing from the centre's by more
/// than `max_step_ratio` of it. Also `None` for a pixel outside the image or a depth that is
/// not positive and finite.
pub fn corner_depth<F: Fn(usize, usize) -> Option<f32>>(
    depth: F,
    pixel: Point2,
    cfg: &DepthEdgeConfig,
) -> Option<f32> {
    let [x, y] = pixel.to_f32();
    let (u, v) = (x.round(), y.round());
    let r = cfg.radius as f32;
    // Every pixel of the square must be inside the image (its depth is read below).
    if !(u - r >= 0.0) || !(v - r >= 0.0) || !(u + r < 65536.0) || !(v + r < 65536.0) {
        return None;
    }
    let (u, v) = (u as usize, v as usize);
    let z = depth(u, v)?;
    if !(z > 0.0) || !z.is_finite() {
        return None;
    }
    let limit = cfg.max_step_ratio * z;
    for yy in v - cfg.radius..=v + cfg.radius {
        for xx in u - cfg.radius..=u + cfg.radius {
            let q = depth(xx, yy)?;
            if !(q > 0.0) || !((q - z).abs() <= limit) {
                return None;
            }
        }
    }
    Some(z)
}

/// Whether a pose can be trusted, and if not the first reason found (in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PoseTrust {
    /// Every check passed.
    Trusted,
    /// Fewer inliers than [`ObjectPoseConfig::min_inliers`].
    TooFewInliers,
    /// Inliers are less than [`ObjectPoseConfig::min_inlier_ratio`] of the points.
    LowInlierRatio,
    /// The inliers' RMS reprojection error is above [`ObjectPoseConfig::max_rms_px`].
    HighResidual,
    /// The inliers are bunched (or on a line) in the image: the smaller standard deviation of
    /// their pixels is below [`ObjectPoseConfig::min_spread_px`].
    PoorSpread,
    /// The inliers do not constrain the pose: its predicted uncertainty is above
    /// [`ObjectPoseConfig::max_sigma_m`] or [`ObjectPoseConfig::max_sigma_deg`] (or the
    /// information matrix is singular).
    IllConditioned,
}

impl PoseTrust {
    /// A short lower-case name (`trusted`, `few-inliers`, `low-ratio`, `residual`, `spread`,
    /// `ill-conditioned`).
    pub fn name(self) -> &'static str {
        match self {
            PoseTrust::Trusted => "trusted",
            PoseTrust::TooFewInliers => "few-inliers",
            PoseTrust::LowInlierRatio => "low-ratio",
            PoseTrust::HighResidual => "residual",
            PoseTrust::PoorSpread => "spread",
            PoseTrust::IllConditioned => "ill-conditioned",
        }
    }
}

/// The object pose's PnP and the checks of [`object_pose_checked`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObjectPoseConfig {
    /// PnP RANSAC. Default [`PnpConfig::default`] with `min_inliers` 6 (a pose with 6 to 9
    /// inliers is returned, and flagged by the checks below).
    pub pnp: PnpConfig,
    /// Fewest inliers for a trusted pose. Default 10.
    pub min_inliers: usize,
    /// Smallest share of the points that are inliers for a trusted pose. Default 0.6: at
    /// fewer, the model or the tracking is wrong for many corners (an occluder, wrong model
    /// points), and the pose that fits the rest is suspect.
    pub min_inlier_ratio: f32,
    /// Largest RMS reprojection error of the inliers, pixels. Default 1.0: tracked corners
    /// are within a few tenths of a pixel, so a pose that needs 1 px has bent to fit wrong
    /// points within the 3 px RANSAC threshold.
    pub max_rms_px: f32,
    /// Smallest standard deviation of the inliers' pixels along their narrower direction,
    /// pixels. Default 8.
    pub min_spread_px: f32,
    /// Pixel noise (standard deviation per axis) assumed for the predicted uncertainty,
    /// pixels. Default 0.5.
    pub noise_px: f32,
    /// Largest predicted standard deviation of the inliers' centroid (camera frame), metres.
    /// Default 0.01.
    pub max_sigma_m: f32,
    /// Largest predicted standard deviation of the rotation, degrees. Default 2.
    pub max_sigma_deg: f32,
}

impl Default for ObjectPoseConfig {
    fn default() -> Self {
        Self {
            pnp: PnpConfig {
                min_inliers: 6,
                ..PnpConfig::default()
            },
            min_inliers: 10,
            min_inlier_ratio: 0.6,
            max_rms_px: 1.0,
            min_spread_px: 8.0,
            noise_px: 0.5,
            max_sigma_m: 0.01,
            max_sigma_deg: 2.0,
        }
    }
}

/// An object pose with its checks.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObjectPose {
    /// `camera_from_object`.
    pub camera_from_object: Pose,
    /// Inliers of the final pose.
    pub inliers: usize,
    /// Points given to PnP.
    pub points: usize,
    /// RMS reprojection error of the inliers, pixels.
    pub rms_px: f32,
    /// Standard deviation of the inliers' pixels along their narrower direction, pixels.
    pub spread_px: f32,
    /// Predicted standard deviation of the inliers' centroid, metres (infinite when the
    /// information matrix is singular).
    pub sigma_m: f32,
    /// Predicted standard deviation of the rotation, degrees (infinite when singular).
    pub sigma_deg: f32,
    /// Whether the pose can be trusted.
    pub trust: PoseTrust,
}

impl ObjectPose {
    /// True when every check passed.
    pub fn is_trusted(&self) -> bool {
        self.trust == PoseTrust::Trusted
    }
}

/// The smaller standard deviation of the masked pixels (the square root of the smaller
/// eigenvalue of their covariance), pixels; 0 for fewer than two.
fn pixel_spread(pixels: &[Point2], mask: &[bool]) -> f32 {
    let (mut n, mut sx, mut sy) = (0f64, 0f64, 0f64);
    for (p, m) in pixels.iter().zip(mask) {
        if *m {
            let [x, y] = p.to_f32();
            n += 1.0;
            sx += f64::from(x);
            sy += f64::from(y);
        }
    }
    if n < 2.0 {
        return 0.0;
    }
    let (mx, my) = (sx / n, sy / n);
    let (mut cxx, mut cxy, mut cyy) = (0f64, 0f64, 0f64);
    for (p, m) in pixels.iter().zip(mask) {
        if *m {
            let [x, y] = p.to_f32();
            let (dx, dy) = (f64::from(x) - mx, f64::from(y) - my);
            cxx += dx * dx;
            cxy += dx * dy;
            cyy += dy * dy;
        }
    }
    let (cxx, cxy, cyy) = (cxx / n, cxy / n, cyy / n);
    let half_trace = (cxx + cyy) / 2.0;
    let det = cxx * cyy - cxy * cxy;
    let disc = (half_trace * half_trace - det).max(0.0);
    let small = (half_trace - ComplexField::sqrt(disc)).max(0.0);
    ComplexField::sqrt(small) as f32
}

/// The predicted standard deviations (centroid metres, rotation degrees) of `pose` fitted to
/// the masked points, for pixel noise `noise_px`: the inverse of the Gauss-Newton information
/// matrix of their reprojections (left perturbation), mapped to the inliers' centroid. Both
/// infinite when it is singular or a point is behind the camera.
fn pose_sigma(
    pose: &Pose,
    model: &[[f32; 3]],
    camera: &PinholeCamera,
    mask: &[bool],
    noise_px: f32,
) -> (f32, f32) {
    let mut info = Matrix6::<f64>::zeros();
    let mut centroid = Vector3::<f64>::zeros();
    let mut n = 0f64;
    for (m, k) in model.iter().zip(mask) {
        if !*k {
            continue;
        }
        let pc = pose.transform_array(*m);
        let (x, y, z) = (f64::from(pc[0]), f64::from(pc[1]), f64::from(pc[2]));
        if !(z > 1e-6) {
            return (f32::INFINITY, f32::INFINITY);
        }
        centroid += Vector3::new(x, y, z);
        n += 1.0;
        let (fx, fy) = (f64::from(camera.fx), f64::from(camera.fy));
        let (iz, xn, yn) = (1.0 / z, x / z, y / z);
        let ju = SMatrix::<f64, 1, 6>::from_row_slice(&[
            fx * iz,
            0.0,
            -fx * xn * iz,
            -fx * xn * yn,
            fx * (1.0 + xn * xn),
            -fx * yn,
        ]);
        let jv = SMatrix::<f64, 1, 6>::from_row_slice(&[
            0.0,
            fy * iz,
            -fy * yn * iz,
            -fy * (1.0 + yn * yn),
            fy * xn * yn,
            fy * xn,
        ]);
        info += ju.transpose() * ju + jv.transpose() * jv;
    }
    if !(n > 0.0) {
        return (f32::INFINITY, f32::INFINITY);
    }
    let Some(cov) = info.try_inverse() else {
        return (f32::INFINITY, f32::INFINITY);
    };
    let cov = cov * f64::from(noise_px) * f64::from(noise_px);
    // The centroid moves by d rho + d omega x c = [I, -[c]x] xi.
    let c = centroid / n;
    let hat = Matrix3::new(0.0, -c.z, c.y, c.z, 0.0, -c.x, -c.y, c.x, 0.0);
    let mut a = SMatrix::<f64, 3, 6>::zeros();
    a.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hat));
    let cc = a * cov * a.transpose();
    let rot = cov.fixed_view::<3, 3>(3, 3);
    let sm = ComplexField::sqrt(cc.trace().max(0.0));
    let sr = ComplexField::sqrt(rot.trace().max(0.0)).to_degrees();
    if !sm.is_finite() || !sr.is_finite() {
        return (f32::INFINITY, f32::INFINITY);
    }
    (sm as f32, sr as f32)
}

/// The object's pose as [`object_pose`], with the checks of `cfg` ([`ObjectPose::trust`]).
/// `Ok(None)` when PnP finds no pose with `cfg.pnp.min_inliers` inliers; errors as
/// [`solve_pnp_ransac`]'s. A pose that fails a check is still returned, flagged: a caller
/// must not use it as the object's pose (nor lift new model points with it).
pub fn object_pose_checked(
    model: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    prior: Option<Pose>,
    cfg: &ObjectPoseConfig,
    inliers: &mut [bool],
) -> Result<Option<ObjectPose>, Error> {
    let Some(r) = solve_pnp_ransac(model, pixels, camera, prior, &cfg.pnp, inliers)? else {
        return Ok(None);
    };
    let mask = inliers.get(..model.len()).unwrap_or(&[]);
    let spread_px = pixel_spread(pixels, mask);
    let (sigma_m, sigma_deg) = pose_sigma(&r.camera_from_world, model, camera, mask, cfg.noise_px);
    let points = model.len();
    let trust = if r.inliers < cfg.min_inliers {
        PoseTrust::TooFewInliers
    } else if !((r.inliers as f32) >= cfg.min_inlier_ratio * points as f32) {
        PoseTrust::LowInlierRatio
    } else if !(r.rms_px <= cfg.max_rms_px) {
        PoseTrust::HighResidual
    } else if !(spread_px >= cfg.min_spread_px) {
        PoseTrust::PoorSpread
    } else if !(sigma_m <= cfg.max_sigma_m) || !(sigma_deg <= cfg.max_sigma_deg) {
        PoseTrust::IllConditioned
    } else {
        PoseTrust::Trusted
    };
    Ok(Some(ObjectPose {
        camera_from_object: r.camera_from_world,
        inliers: r.inliers,
        points,
        rms_px: r.rms_px,
        spread_px,
        sigma_m,
        sigma_deg,
        trust,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::se3::Pose;

    fn camera() -> PinholeCamera {
        PinholeCamera::new(500.0, 500.0, 320.0, 240.0)
    }

    fn truth() -> Pose {
        Pose::exp(&[0.05, -0.1, 1.2, 0.2, 0.4, -0.15])
    }

    #[test]
    fn cuboid_points_project_back_to_their_pixels() {
        // An object 1.2 m in front, rotated; rays through pixels near its image.
        let pose = Pose::new(
            crate::geometry::se3::exp_so3(&Vector3::new(0.3, 0.5, 0.1)),
            Vector3::new(0.0, 0.0, 1.2),
        );
        let size = [0.3, 0.2, 0.15];
        let cam = camera();
        let mut hits = 0;
        for y in (200..280).step_by(8) {
            for x in (280..360).step_by(8) {
                let px = Point2::from_f32(x as f32, y as f32);
                let Some(m) = model_point_on_cuboid(&cam, &pose, size, px) else {
                    continue;
                };
                hits += 1;
                // On the surface: one coordinate at +-half.
                let on_face = (0..3).any(|k| (m[k].abs() - size[k] / 2.0).abs() < 1e-4);
                assert!(on_face, "{m:?}");
                let back = cam.project(pose.transform_array(m)).unwrap();
                assert!((back[0] - x as f32).abs() < 1e-2 && (back[1] - y as f32).abs() < 1e-2);
            }
        }
        assert!(hits > 20, "{hits} rays hit the box");
        // A ray away from it misses.
        assert_eq!(
            model_point_on_cuboid(&cam, &pose, size, Point2::from_f32(5.0, 5.0)),
            None
        );
        assert_eq!(
            model_point_on_cuboid(&cam, &pose, [0.0, 1.0, 1.0], Point2::from_f32(320.0, 240.0)),
            None
        );
    }

    #[test]
    fn pnp_recovers_the_object_pose_from_depth_points() {
        let cam = camera();
        let start = Pose::exp(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let mut model = Vec::new();
        // Model points: pixels of the first view unprojected at the block's depth (a tilted
        // plane plus a step, so the points are not coplanar).
        for j in 0..6 {
            for i in 0..6 {
                let px = Point2::from_f32(250.0 + 25.0 * i as f32, 180.0 + 22.0 * j as f32);
                let depth = 1.0 + 0.002 * i as f32 + if j > 2 { 0.05 } else { 0.0 };
                model.push(model_point_from_depth(&cam, &start, px, depth).unwrap());
            }
        }
        assert_eq!(
            model_point_from_depth(&cam, &start, Point2::default(), 0.0),
            None
        );
        let pose = truth();
        let mut pixels: Vec<Point2> = model
            .iter()
            .map(|m| {
                let p = cam.project(pose.transform_array(*m)).unwrap();
                Point2::from_f32(p[0], p[1])
            })
            .collect();
        // Three gross outliers.
        for p in pixels.iter_mut().take(3) {
            *p = Point2::from_f32(p.to_f32()[0] + 40.0, p.to_f32()[1]);
        }
        let mut inl = vec![false; model.len()];
        let r = object_pose(&model, &pixels, &cam, None, &PnpConfig::default(), &mut inl)
            .unwrap()
            .unwrap();
        assert_eq!(r.inliers, model.len() - 3);
        assert!(!inl[0] && !inl[1] && !inl[2]);
        let err = r.camera_from_object_error(&pose);
        assert!(err.0 < 1e-3 && err.1 < 0.05, "{err:?}");
    }

    /// A depth image of a plane tilted along x at 0.8 m (0.7 mm a pixel), with the
    /// background at 2.5 m left of column 100 and no depth in row 0.
    fn plane_depth(x: usize, y: usize) -> Option<f32> {
        if x >= 640 || y >= 480 {
            return None;
        }
        Some(if y == 0 {
            0.0
        } else if x < 100 {
            2.5
        } else {
            0.8 + 0.0007 * (x as f32 - 320.0)
        })
    }

    #[test]
    fn corner_depth_refuses_depth_edges() {
        let cfg = DepthEdgeConfig::default();
        let at = |x: f32, y: f32| corner_depth(plane_depth, Point2::from_f32(x, y), &cfg);
        // Inside the tilted face: the centre pixel's depth.
        let z = at(320.4, 200.0).unwrap();
        assert!((z - 0.8).abs() < 1e-6, "{z}");
        assert!(at(102.0, 200.0).is_some());
        // Within two pixels of the silhouette (either side), of a hole, or of the border.
        assert_eq!(at(101.4, 200.0), None);
        assert_eq!(at(99.0, 200.0), None);
        assert_eq!(at(97.6, 200.0), None);
        assert_eq!(at(300.0, 2.0), None);
        assert_eq!(at(1.0, 200.0), None);
        assert_eq!(at(639.0, 200.0), None);
        assert_eq!(at(-5.0, 200.0), None);
        assert_eq!(at(f32::NAN, 200.0), None);
        // Far from the silhouette, on the background: accepted (the caller's box decides).
        assert!((at(50.0, 200.0).unwrap() - 2.5).abs() < 1e-6);
        // A 1-pixel radius accepts a corner 2 px from the edge.
        let r1 = DepthEdgeConfig { radius: 1, ..cfg };
        assert!(corner_depth(plane_depth, Point2::from_f32(102.0, 200.0), &r1).is_some());
    }

    /// Model points on the front face of a block 1 m away (a 6x6 grid 0.2 m wide), the
    /// truth pose and the pixels it gives.
    fn planar_scene(width_m: f32) -> (Vec<[f32; 3]>, Pose, Vec<Point2>) {
        let cam = camera();
        let mut model = Vec::new();
        for j in 0..6 {
            for i in 0..6 {
                let (x, y) = (i as f32 / 5.0 - 0.5, j as f32 / 5.0 - 0.5);
                model.push([x * width_m, y * width_m * 0.75, 1.0 + 0.05 * x]);
            }
        }
        let pose = Pose::exp(&[0.02, -0.01, 0.03, 0.05, 0.1, -0.2]);
        let pixels = model
            .iter()
            .map(|m| {
                let p = cam.project(pose.transform_array(*m)).unwrap();
                Point2::from_f32(p[0], p[1])
            })
            .collect();
        (model, pose, pixels)
    }

    fn checked(model: &[[f32; 3]], pixels: &[Point2], cfg: &ObjectPoseConfig) -> ObjectPose {
        let mut inl = vec![false; model.len()];
        object_pose_checked(model, pixels, &camera(), None, cfg, &mut inl)
            .unwrap()
            .unwrap()
    }

    #[test]
    fn checked_pose_is_trusted_on_a_good_view() {
        let (model, truth, pixels) = planar_scene(0.2);
        let r = checked(&model, &pixels, &ObjectPoseConfig::default());
        assert_eq!(r.trust, PoseTrust::Trusted, "{r:?}");
        assert!(r.is_trusted());
        assert_eq!((r.inliers, r.points), (36, 36));
        let d = r.camera_from_object.inverse().compose(&truth);
        assert!(d.translation.norm() < 1e-3 && d.angle().to_degrees() < 0.05);
        assert!(
            r.spread_px > 20.0 && r.sigma_m < 0.01 && r.sigma_deg < 2.0,
            "{r:?}"
        );
        assert_eq!(PoseTrust::Trusted.name(), "trusted");
    }

    #[test]
    fn checked_pose_flags_what_cannot_be_trusted() {
        let cfg = ObjectPoseConfig::default();
        // Half the points gross outliers: a pose from the rest, flagged by the ratio.
        let (model, _, mut pixels) = planar_scene(0.2);
        for p in pixels.iter_mut().step_by(2) {
            let [x, y] = p.to_f32();
            *p = Point2::from_f32(x + 30.0, y - 25.0);
        }
        assert_eq!(
            checked(&model, &pixels, &cfg).trust,
            PoseTrust::LowInlierRatio
        );
        // Eight points: too few.
        let (model, _, pixels) = planar_scene(0.2);
        assert_eq!(
            checked(&model[..8], &pixels[..8], &cfg).trust,
            PoseTrust::TooFewInliers
        );
        // A residual of 1.5 px on every point (alternating, within the 3 px threshold).
        let (model, _, mut pixels) = planar_scene(0.2);
        for (i, p) in pixels.iter_mut().enumerate() {
            let [x, y] = p.to_f32();
            let s = if i % 2 == 0 { 1.5 } else { -1.5 };
            *p = Point2::from_f32(x + s, y + if (i / 6) % 2 == 0 { s } else { -s });
        }
        assert_eq!(
            checked(&model, &pixels, &cfg).trust,
            PoseTrust::HighResidual
        );
        // Spread: the smaller standard deviation of the inliers' pixels, 0 on a line.
        let (model, _, pixels) = planar_scene(0.2);
        let line: Vec<Point2> = (0..6)
            .map(|i| Point2::from_f32(10.0 * i as f32, 5.0 * i as f32))
            .collect();
        assert!(pixel_spread(&line, &[true; 6]) < 1e-3);
        let square = [(0.0, 0.0), (20.0, 0.0), (0.0, 20.0), (20.0, 20.0)]
            .map(|(x, y)| Point2::from_f32(x, y));
        assert!((pixel_spread(&square, &[true; 4]) - 10.0).abs() < 1e-3);
        assert_eq!(pixel_spread(&square, &[true, false, false, false]), 0.0);
        let wide = ObjectPoseConfig {
            min_spread_px: 1000.0,
            ..cfg
        };
        assert_eq!(checked(&model, &pixels, &wide).trust, PoseTrust::PoorSpread);
        // A tiny target (2 cm wide at 1 m): exact pixels, but the pose is barely constrained.
        // (Its 2.5 px spread is flagged first; without that check, the conditioning.)
        let (model, _, pixels) = planar_scene(0.02);
        assert_eq!(checked(&model, &pixels, &cfg).trust, PoseTrust::PoorSpread);
        let any_spread = ObjectPoseConfig {
            min_spread_px: 0.0,
            ..cfg
        };
        let r = checked(&model, &pixels, &any_spread);
        assert_eq!(r.trust, PoseTrust::IllConditioned, "{r:?}");
        assert!(r.sigma_m > 0.01 || r.sigma_deg > 2.0);
    }

    trait PoseErr {
        fn camera_from_object_error(&self, truth: &Pose) -> (f32, f32);
    }

    impl PoseErr for PnpResult {
        /// (translation error m, rotation error deg)
        fn camera_from_object_error(&self, truth: &Pose) -> (f32, f32) {
            let d = self.camera_from_world.inverse().compose(truth);
            (d.translation.norm(), d.angle().to_degrees())
        }
    }
}
