//! A fixed-capacity sliding-window local bundle adjuster for RGB-D keyframes.
//!
//! [`LocalBundle`] holds up to `P` keyframe poses, `L` map points and `O` observations (a point
//! seen in a keyframe, with its pixel and, when the depth image has it, its depth) in arrays
//! inside the struct: nothing is allocated, and `solve` needs about 75 bytes of stack per pose
//! of capacity (one 6x3 block per pose for the point being marginalised) beyond a fixed few
//! hundred. Some poses are
//! *fixed*: they are constants of the problem and fix the gauge (with depth the scale is
//! observed, so one fixed pose fixes it completely).
//!
//! ## Residuals
//!
//! For observation `k` of point `X` (world, metres) in the keyframe with pose `T_wc`
//! (`world_from_camera`), the camera-frame point is `p = R_wc^T (X - t_wc)` and
//!
//! ```text
//! r_k = [ (u(p) - u_obs) / s_px,  (v(p) - v_obs) / s_px,  (p_z - z_obs) / s_z ]
//! s_px = pixel_sigma_px * level_scale^level,     s_z = depth_sigma_quadratic z_obs^2 + depth_sigma_constant
//! ```
//!
//! with `(u, v)` the pinhole projection of [`PinholeCamera::project`]. The depth row is there
//! only when the observation has a depth. `d_k = |r_k|` is the residual normalised by its
//! expected noise: for Gaussian noise `d_k^2` is chi-square with 3 (2 without depth) degrees of
//! freedom. A point nearer than [`MIN_PROJECT_DEPTH_M`] to the camera (or behind it), or an
//! observation whose residual is not finite, is skipped for that iteration (weight 0).
//!
//! ## Parametrisation
//!
//! Poses are stored as `world_from_camera` and updated on the *right*:
//! `T_wc <- T_wc exp(xi)`, `xi = [rho, omega]` in the camera frame (the tangent convention of
//! [`crate::geometry::se3`]). Then `p <- exp(-xi) p` and, to first order,
//! `dp/dxi = [-I, p^]` (`p^` the cross-product matrix) and `dp/dX = R_wc^T`. Fixed poses are
//! never written: they come back bit for bit. Points are updated additively, `X <- X + dX`.
//!
//! ## Solver
//!
//! Levenberg-Marquardt on the normal equations `(H + lambda diag(H)) dx = -g` (Marquardt's
//! scaled damping, with a floor of `1e-6` times the block's largest diagonal entry for
//! unconstrained directions). The points are marginalised with the Schur complement: for each
//! point `j`, `V_j = sum w J_X^T J_X` (3x3) and, for each free pose `i` that sees it,
//! `W_ij = sum w J_xi^T J_X` (6x3); the reduced camera system
//! `S = U - sum_j W_j V_j^-1 W_j^T` is a `P x P` array of 6x6 blocks
//! (`[[Matrix6<f32>; P]; P]`, lower triangle). It is scaled to unit diagonal (Jacobi) before a
//! block Cholesky factorisation, which keeps `f32` well conditioned: the raw diagonal spans about
//! four orders of magnitude between translations and rotations. The points are then
//! back-substituted, `dX_j = V_j^-1 (-g_j - sum_i W_ij^T dxi_i)`. To stay within `O(P^2 + L + O)`
//! memory the `W` blocks are not stored: the observations are grouped by point (a counting
//! sort into an index array) and each point's Jacobians are evaluated twice per step, once to
//! build `S` and once to back-substitute.
//!
//! A step is accepted only when it lowers the cost; then `lambda` falls tenfold (not below
//! `1e-9`) and the weights are recomputed at the new state. Otherwise the state is restored
//! exactly and `lambda` rises tenfold; above `1e8` the solve stops
//! ([`Termination::LambdaLimit`]). It stops as converged when the largest step component is
//! below [`BundleConfig::step_tolerance`] or when a step changes the cost by less than
//! [`BundleConfig::cost_tolerance`] of itself (an accepted step lowering it, or a rejected one
//! raising it, by less: at the optimum `f32` rounding makes exact steps look like either). The
//! costs are sums of thousands of `f32` terms and use compensated summation. A step that moves a contributing observation's
//! point behind its camera is rejected like one that raises the cost. All arithmetic is `f32`
//! (the Cortex-M7 FPU is single precision); the test against a dense `f64` solve of the full
//! system agrees to `1e-3` relative.
//!
//! ## Weights
//!
//! [`Weights::Huber`]: iteratively reweighted least squares with the Huber weight
//! `w_k = min(1, delta / d_k)` (`delta` = [`BundleConfig::huber_delta`] with depth,
//! [`BundleConfig::huber_delta_pixel`] without); steps are accepted on the Huber cost
//! `sum rho(d_k)`, `rho(d) = d^2/2` up to `delta` and `delta (d - delta/2)` beyond.
//!
//! [`Weights::Credibility`]: the credibility weighting of Budzyński and Dziuba (AGH study,
//! Eqs. 6-8), ported to this camera-only system. Each observation has the credibility
//!
//! ```text
//! alpha_k = exp(-d_k) (1 - e_k),     e_k = H2(dynamic_probability_k)  (binary entropy in bits, 0..1)
//! alpha_k = 0  when  d_k > tau_d  and  e_k > tau_e
//! ```
//!
//! with `d_k` the same normalised residual norm as above, and the bundle minimises
//!
//! ```text
//! E = 1/2 sum_k alpha_k d_k^2  +  lambda_c sum_j rho(|X_j - X_j^0| / sigma_prior)
//! ```
//!
//! where `X_j^0` is the point as added ([`LocalBundle::add_point`], its map position), `rho` the
//! Huber function with [`BundleConfig::huber_delta`], `lambda_c` = [`CredibilityConfig::lambda`]
//! and `sigma_prior` = [`CredibilityConfig::prior_sigma_m`]. The port: the study's
//! credibility `alpha_k = exp(-d_k) (1 - e_k)` and its exclusion rule are kept as they are, with
//! `d_k` the normalised reprojection-and-depth residual of this camera-only system, and the
//! static-map consistency term of its Eq. 6 (weight `lambda`) becomes a Huber prior tying each
//! point to its map position, since the window has no other map geometry. `alpha_k` is
//! recomputed at every accepted state (never inside the derivative: it is a weight, as in
//! IRLS) and frozen while the damping is searched, so a step is accepted on `E` with the
//! weights of the state it starts from. Observations whose `alpha_k` the
//! `tau_d && tau_e` rule zeroes are counted in
//! [`BundleReport::observations_excluded_by_credibility`]. Note that `e_k` is small for both
//! `p = 0` and `p = 1`: the entropy discounts *uncertain* observations; points known to be
//! dynamic should not be added at all.
//!
//! ## Size
//!
//! `core::mem::size_of::<LocalBundle<10, 1000, 4000>>()` is 193 824 bytes on x86-64 (the
//! same on 32-bit targets: nothing in it is pointer-sized but the three lengths), measured by
//! the test `size_of_local_bundle`: 34 bytes per observation, 40 per point, 340 per pose and 144
//! per pose pair (`LocalBundle<8, 256, 1600>` is 76 600 bytes). Build large ones in a `static` or a `Box`.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over small fixed-size matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::geometry::camera::{PinholeCamera, MIN_PROJECT_DEPTH_M};
use crate::geometry::se3::{hat, Pose};
use crate::Error;
use heapless::Vec;
use nalgebra::{
    ArrayStorage, Cholesky, ComplexField, Matrix3, Matrix6, SMatrix, Vector3, Vector6, U3,
};

/// A 6x3 block: pose rows, point columns.
type Matrix6x3 = SMatrix<f32, 6, 3>;
/// A 3x6 block: residual rows, pose columns.
type Matrix3x6 = SMatrix<f32, 3, 6>;

/// Smallest Levenberg-Marquardt damping.
const MIN_LAMBDA: f32 = 1e-9;
/// Largest Levenberg-Marquardt damping; beyond it the solve stops.
const MAX_LAMBDA: f32 = 1e8;
/// Damping floor, relative to a block's largest diagonal entry.
const DAMPING_FLOOR: f32 = 1e-6;

const ZERO6: Vector6<f32> = Vector6::from_array_storage(ArrayStorage([[0.0; 6]; 1]));
const ZERO66: Matrix6<f32> = Matrix6::from_array_storage(ArrayStorage([[0.0; 6]; 6]));
const ZERO63: Matrix6x3 = Matrix6x3::from_array_storage(ArrayStorage([[0.0; 6]; 3]));
const ZERO3: Vector3<f32> = Vector3::new(0.0, 0.0, 0.0);

/// One observation: point `point` seen in keyframe `pose`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Observation {
    /// Index of the keyframe pose ([`LocalBundle::add_pose`]).
    pub pose: u16,
    /// Index of the point ([`LocalBundle::add_point`]).
    pub point: u16,
    /// The undistorted pixel `(column, row)` where the keyframe sees the point, at level-0
    /// resolution.
    pub pixel: [f32; 2],
    /// The measured depth (camera `z`) in metres, when the depth image has one.
    pub depth_m: Option<f32>,
    /// Pyramid level the feature was detected at; its pixel noise is
    /// `pixel_sigma_px * level_scale^level`.
    pub level: u8,
    /// Probability in `[0, 1]` that the point is on a moving object; 0 when unknown. Only the
    /// credibility weighting uses it.
    pub dynamic_probability: f32,
}

/// The parameters of the credibility weighting (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CredibilityConfig {
    /// Normalised residual `d` above which an uncertain observation is excluded. Default 3.7,
    /// the study's value. At least 0 (infinity disables the rule).
    pub tau_d: f32,
    /// Entropy (bits) of the dynamic probability above which an observation with a large
    /// residual is excluded. Default 0.21, the study's value (probabilities between about 0.033
    /// and 0.967). In `[0, 1]`.
    pub tau_e: f32,
    /// Weight `lambda_c` of the static-map consistency term (the point prior). Default 0.6, the
    /// study's value. At least 0.
    pub lambda: f32,
    /// Standard deviation of a point's position about its map position in the prior, in metres.
    /// Default 0.01 m. Positive.
    pub prior_sigma_m: f32,
}

impl Default for CredibilityConfig {
    fn default() -> Self {
        Self {
            tau_d: 3.7,
            tau_e: 0.21,
            lambda: 0.6,
            prior_sigma_m: 0.01,
        }
    }
}

/// How observations are weighted.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Weights {
    /// Huber IRLS weights `min(1, delta / d)`.
    Huber,
    /// Credibility weights `exp(-d) (1 - e)` and a point prior.
    Credibility(CredibilityConfig),
}

/// Bundle adjustment parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct BundleConfig {
    /// Largest number of Levenberg-Marquardt iterations (each solves the damped system once,
    /// whether its step is accepted or not). Default 5.
    pub iterations: u32,
    /// Pixel noise (standard deviation per axis) at pyramid level 0, in pixels. Default 1.0.
    /// Positive.
    pub pixel_sigma_px: f32,
    /// Factor by which the pixel noise grows per pyramid level. Default `1 / 0.6 = 1.667`, the
    /// inverse of the pyramid's default scale of 0.6. Positive.
    pub level_scale: f32,
    /// Quadratic coefficient of the depth noise `s_z = a z^2 + b`, in 1/m. Default 0.0012
    /// (structured-light and time-of-flight RGB-D sensors, about 5 mm at 2 m). At least 0.
    pub depth_sigma_quadratic: f32,
    /// Constant term `b` of the depth noise, in metres. Default 0.001 m. At least 0, and
    /// `a + b` positive.
    pub depth_sigma_constant: f32,
    /// Huber threshold on the normalised residual norm of observations with depth. Default
    /// 2.80, about `sqrt(7.815) = 2.796`, the 95% quantile of chi-square with 3 degrees of freedom (ORB-SLAM's
    /// RGB-D value). Also the threshold of the credibility point prior. Positive.
    pub huber_delta: f32,
    /// Huber threshold of observations without depth. Default 2.448 = `sqrt(5.991)`, the 95%
    /// quantile of chi-square with 2 degrees of freedom. Positive.
    pub huber_delta_pixel: f32,
    /// The observation weighting. Default [`Weights::Huber`].
    pub weights: Weights,
    /// Initial Levenberg-Marquardt damping (relative to the diagonal). Default `1e-4`: nearly
    /// Gauss-Newton, right for a window that starts near its solution. Positive.
    pub initial_lambda: f32,
    /// Converged when the largest step component is below this (metres for translations and
    /// points, radians for rotations). Default `1e-6`. At least 0.
    pub step_tolerance: f32,
    /// Converged when a step changes the cost by less than this fraction of it (an accepted
    /// step lowering it or a rejected one raising it). Default `1e-5`: above the rounding noise
    /// of the `f32` cost, about `3e-6` relative on a window of 1000 observations (steps of
    /// `1e-6` m at the optimum change it that much either way). At least 0.
    pub cost_tolerance: f32,
}

impl Default for BundleConfig {
    fn default() -> Self {
        Self {
            iterations: 5,
            pixel_sigma_px: 1.0,
            level_scale: 1.0 / 0.6,
            depth_sigma_quadratic: 0.0012,
            depth_sigma_constant: 0.001,
            huber_delta: 2.80,
            huber_delta_pixel: 2.448,
            weights: Weights::Huber,
            initial_lambda: 1e-4,
            step_tolerance: 1e-6,
            cost_tolerance: 1e-5,
        }
    }
}

/// True when `x` is finite and positive.
fn positive(x: f32) -> bool {
    x.is_finite() && x > 0.0
}

/// True when `x` is finite and not negative.
fn non_negative(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}

impl BundleConfig {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        if !positive(self.pixel_sigma_px) {
            return Err(Error::BadParameter("BundleConfig::pixel_sigma_px"));
        }
        if !positive(self.level_scale) {
            return Err(Error::BadParameter("BundleConfig::level_scale"));
        }
        if !non_negative(self.depth_sigma_quadratic) {
            return Err(Error::BadParameter("BundleConfig::depth_sigma_quadratic"));
        }
        if !non_negative(self.depth_sigma_constant)
            || !positive(self.depth_sigma_quadratic + self.depth_sigma_constant)
        {
            return Err(Error::BadParameter("BundleConfig::depth_sigma_constant"));
        }
        if !positive(self.huber_delta) {
            return Err(Error::BadParameter("BundleConfig::huber_delta"));
        }
        if !positive(self.huber_delta_pixel) {
            return Err(Error::BadParameter("BundleConfig::huber_delta_pixel"));
        }
        if !positive(self.initial_lambda) {
            return Err(Error::BadParameter("BundleConfig::initial_lambda"));
        }
        if !non_negative(self.step_tolerance) {
            return Err(Error::BadParameter("BundleConfig::step_tolerance"));
        }
        if !non_negative(self.cost_tolerance) {
            return Err(Error::BadParameter("BundleConfig::cost_tolerance"));
        }
        if let Weights::Credibility(c) = self.weights {
            if !(c.tau_d >= 0.0) {
                return Err(Error::BadParameter("CredibilityConfig::tau_d"));
            }
            if !(c.tau_e >= 0.0 && c.tau_e <= 1.0) {
                return Err(Error::BadParameter("CredibilityConfig::tau_e"));
            }
            if !non_negative(c.lambda) {
                return Err(Error::BadParameter("CredibilityConfig::lambda"));
            }
            if !positive(c.prior_sigma_m) {
                return Err(Error::BadParameter("CredibilityConfig::prior_sigma_m"));
            }
        }
        Ok(())
    }
}

/// Why [`LocalBundle::solve`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Termination {
    /// The camera or the configuration is invalid; nothing was changed.
    InvalidInput,
    /// No observation contributes (none added, all skipped or all excluded); nothing changed.
    NothingToSolve,
    /// The step or the cost decrease fell below its tolerance.
    Converged,
    /// [`BundleConfig::iterations`] ran out.
    IterationLimit,
    /// The damping grew past its limit without finding a step that lowers the cost.
    LambdaLimit,
}

/// What [`LocalBundle::solve`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BundleReport {
    /// Levenberg-Marquardt iterations run (damped systems solved, accepted or not).
    pub iterations: u32,
    /// Steps accepted.
    pub accepted_steps: u32,
    /// Cost at the start (see the module documentation: the Huber cost, or the credibility
    /// objective `E`), with the weights of the initial state.
    pub initial_cost: f32,
    /// Cost at the end, with the weights of the final state.
    pub final_cost: f32,
    /// Observations that contribute at the final state (weight above 0).
    pub observations: usize,
    /// Observations skipped at the final state: point too near or behind the camera, or a
    /// residual that is not finite.
    pub observations_skipped: usize,
    /// Observations whose credibility the `tau_d && tau_e` rule set to 0 at the final state.
    pub observations_excluded_by_credibility: usize,
    /// Observations whose normalised residual exceeds their Huber threshold at the final state
    /// (downweighted in Huber mode; counted in both modes).
    pub observations_beyond_huber: usize,
    /// The damping at the end.
    pub final_lambda: f32,
    /// True when the solve stopped on [`Termination::Converged`].
    pub converged: bool,
    /// Why the solve stopped.
    pub termination: Termination,
}

impl BundleReport {
    /// A report of no work.
    const fn empty(termination: Termination) -> Self {
        Self {
            iterations: 0,
            accepted_steps: 0,
            initial_cost: 0.0,
            final_cost: 0.0,
            observations: 0,
            observations_skipped: 0,
            observations_excluded_by_credibility: 0,
            observations_beyond_huber: 0,
            final_lambda: 0.0,
            converged: false,
            termination,
        }
    }
}

/// A pose slot.
#[derive(Clone, Copy)]
struct PoseSlot {
    world_from_camera: Pose,
    fixed: bool,
    /// The pose before the current trial step.
    saved: Pose,
}

/// A point slot.
#[derive(Clone, Copy)]
struct PointSlot {
    position: Vector3<f32>,
    /// The position as added (the credibility prior's mean).
    prior: Vector3<f32>,
    /// The position before the current trial step.
    saved: Vector3<f32>,
    /// First entry of this point's observations in `by_point`.
    first: u16,
    /// Number of this point's observations.
    count: u16,
}

/// An observation slot.
#[derive(Clone, Copy)]
struct ObservationSlot {
    obs: Observation,
    /// Weight at the current state; 0 when skipped or excluded.
    weight: f32,
}

/// Counts of one weighting pass.
#[derive(Clone, Copy, Default)]
struct Counts {
    used: usize,
    skipped: usize,
    excluded: usize,
    beyond_huber: usize,
}

/// The normalised residual of one observation and its Jacobians.
#[derive(Clone, Copy)]
struct Linear {
    /// Normalised residual; the third entry is 0 without depth.
    r: Vector3<f32>,
    /// `dr / dxi` for the right perturbation of `world_from_camera`.
    jp: Matrix3x6,
    /// `dr / dX`.
    jx: Matrix3<f32>,
}

/// Compensated (Neumaier) summation: the costs sum thousands of terms in `f32`, and the
/// accept/reject test compares two such sums that differ by little near the optimum.
#[derive(Clone, Copy, Default)]
struct Sum {
    sum: f32,
    compensation: f32,
}

impl Sum {
    fn add(&mut self, x: f32) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }

    fn value(&self) -> f32 {
        self.sum + self.compensation
    }
}

/// Pixel noise at a pyramid level.
fn level_sigma(cfg: &BundleConfig, level: u8) -> Option<f32> {
    let mut s = cfg.pixel_sigma_px;
    for _ in 0..level {
        s *= cfg.level_scale;
    }
    positive(s).then_some(s)
}

/// The residual of `obs` (and, when `jacobians`, its Jacobians; zero otherwise). `None` when
/// the point is too near or behind the camera or the result is not finite.
fn evaluate(
    camera: &PinholeCamera,
    cfg: &BundleConfig,
    world_from_camera: &Pose,
    x: &Vector3<f32>,
    obs: &Observation,
    jacobians: bool,
) -> Option<Linear> {
    let rcw = world_from_camera.rotation.inverse();
    let p = rcw * (x - world_from_camera.translation);
    if !(p.z >= MIN_PROJECT_DEPTH_M) {
        return None;
    }
    let [u, v] = camera.project([p.x, p.y, p.z])?;
    let s_px = level_sigma(cfg, obs.level)?;
    let (rz, inv_sz) = match obs.depth_m {
        Some(z) => {
            let sz = cfg.depth_sigma_quadratic * z * z + cfg.depth_sigma_constant;
            if !positive(sz) {
                return None;
            }
            ((p.z - z) / sz, 1.0 / sz)
        }
        None => (0.0, 0.0),
    };
    let r = Vector3::new((u - obs.pixel[0]) / s_px, (v - obs.pixel[1]) / s_px, rz);
    if !r.iter().all(|c| c.is_finite()) {
        return None;
    }
    let mut lin = Linear {
        r,
        jp: Matrix3x6::zeros(),
        jx: Matrix3::zeros(),
    };
    if jacobians {
        let iz = 1.0 / p.z;
        let inv_s = 1.0 / s_px;
        // d r / d p.
        let dr = Matrix3::new(
            camera.fx * iz * inv_s,
            0.0,
            -camera.fx * p.x * iz * iz * inv_s,
            0.0,
            camera.fy * iz * inv_s,
            -camera.fy * p.y * iz * iz * inv_s,
            0.0,
            0.0,
            inv_sz,
        );
        // d p / d xi = [-I, p^].
        let mut dp = Matrix3x6::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-Matrix3::identity()));
        dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&hat(&p));
        lin.jp = dr * dp;
        lin.jx = dr * rcw.matrix();
        let finite = lin.jp.iter().chain(lin.jx.iter()).all(|c| c.is_finite());
        if !finite {
            return None;
        }
    }
    Some(lin)
}

/// The Huber cost `rho(d)` and IRLS weight `rho'(d) / d`.
fn huber(d: f32, delta: f32) -> (f32, f32) {
    if d <= delta {
        (0.5 * d * d, 1.0)
    } else {
        (delta * (d - 0.5 * delta), delta / d)
    }
}

/// Binary entropy in bits of a probability; 0 outside `(0, 1)`.
fn binary_entropy_bits(p: f32) -> f32 {
    if !(p > 0.0 && p < 1.0) {
        return 0.0;
    }
    let q = 1.0 - p;
    let h = -(p * ComplexField::ln(p) + q * ComplexField::ln(q)) * core::f32::consts::LOG2_E;
    h.clamp(0.0, 1.0)
}

/// `m + lambda diag(m)` with the damping floor; `None` when `m` has no positive diagonal.
fn damp<const N: usize>(m: &SMatrix<f32, N, N>, lambda: f32) -> Option<SMatrix<f32, N, N>> {
    let mut max_diag = 0f32;
    for k in 0..N {
        max_diag = max_diag.max(m[(k, k)]);
    }
    if !positive(max_diag) {
        return None;
    }
    let floor = max_diag * DAMPING_FLOOR;
    let mut out = *m;
    for k in 0..N {
        out[(k, k)] += lambda * m[(k, k)].max(floor);
    }
    Some(out)
}

/// The normal-equation blocks of one point.
struct PointSystem<const P: usize> {
    /// `V_j` (undamped).
    v: Matrix3<f32>,
    /// Gradient `g_j = sum w J_X^T r`.
    g: Vector3<f32>,
    /// `W_ij` per pose.
    w: [Matrix6x3; P],
    /// Which free poses see the point.
    present: [bool; P],
}

/// The problem: poses, points and observations.
struct Problem<const P: usize, const L: usize, const O: usize> {
    poses: Vec<PoseSlot, P>,
    points: Vec<PointSlot, L>,
    observations: Vec<ObservationSlot, O>,
    /// Observation indices grouped by point.
    by_point: [u16; O],
}

impl<const P: usize, const L: usize, const O: usize> Problem<P, L, O> {
    /// Fills `by_point` and each point's `first`/`count` (a counting sort).
    fn group(&mut self) {
        for p in self.points.iter_mut() {
            p.count = 0;
        }
        for o in self.observations.iter() {
            if let Some(p) = self.points.get_mut(usize::from(o.obs.point)) {
                p.count = p.count.saturating_add(1);
            }
        }
        let mut next = 0u16;
        for p in self.points.iter_mut() {
            p.first = next;
            next = next.saturating_add(p.count);
            p.count = 0;
        }
        for (k, o) in self.observations.iter().enumerate() {
            let Ok(k) = u16::try_from(k) else { break };
            if let Some(p) = self.points.get_mut(usize::from(o.obs.point)) {
                let at = usize::from(p.first) + usize::from(p.count);
                if let Some(slot) = self.by_point.get_mut(at) {
                    *slot = k;
                    p.count = p.count.saturating_add(1);
                }
            }
        }
    }

    /// The credibility prior's cost and IRLS factor `lambda_c w / sigma^2` for a point.
    fn prior_term(cfg: &BundleConfig, point: &PointSlot) -> Option<(f32, f32)> {
        let Weights::Credibility(c) = cfg.weights else {
            return None;
        };
        let d = (point.position - point.prior).norm() / c.prior_sigma_m;
        let (cost, w) = huber(d, cfg.huber_delta);
        Some((
            c.lambda * cost,
            c.lambda * w / (c.prior_sigma_m * c.prior_sigma_m),
        ))
    }

    /// The weight and cost of an observation with normalised residual `r`.
    fn weigh(
        cfg: &BundleConfig,
        obs: &Observation,
        r: &Vector3<f32>,
        counts: &mut Counts,
    ) -> (f32, f32) {
        let d = r.norm();
        let delta = if obs.depth_m.is_some() {
            cfg.huber_delta
        } else {
            cfg.huber_delta_pixel
        };
        if d > delta {
            counts.beyond_huber += 1;
        }
        match cfg.weights {
            Weights::Huber => {
                let (cost, w) = huber(d, delta);
                (w, cost)
            }
            Weights::Credibility(c) => {
                let e = binary_entropy_bits(obs.dynamic_probability);
                if d > c.tau_d && e > c.tau_e {
                    counts.excluded += 1;
                    (0.0, 0.0)
                } else {
                    let a = ComplexField::exp(-d) * (1.0 - e);
                    (a, 0.5 * a * d * d)
                }
            }
        }
    }

    /// Recomputes every weight at the current state; returns the cost and the counts.
    fn reweigh(&mut self, camera: &PinholeCamera, cfg: &BundleConfig) -> (f32, Counts) {
        let mut counts = Counts::default();
        let mut cost = Sum::default();
        for o in self.observations.iter_mut() {
            o.weight = 0.0;
            let pose = self.poses.get(usize::from(o.obs.pose));
            let point = self.points.get(usize::from(o.obs.point));
            let (Some(pose), Some(point)) = (pose, point) else {
                counts.skipped += 1;
                continue;
            };
            let lin = evaluate(
                camera,
                cfg,
                &pose.world_from_camera,
                &point.position,
                &o.obs,
                false,
            );
            let Some(lin) = lin else {
                counts.skipped += 1;
                continue;
            };
            let (w, c) = Self::weigh(cfg, &o.obs, &lin.r, &mut counts);
            o.weight = w;
            cost.add(c);
            if w > 0.0 {
                counts.used += 1;
            }
        }
        for p in self.points.iter() {
            if let Some((c, _)) = Self::prior_term(cfg, p) {
                cost.add(c);
            }
        }
        (cost.value(), counts)
    }

    /// The cost at the current state with the weights frozen (Huber: the Huber cost itself).
    /// `None` when an observation with a positive weight can no longer be evaluated.
    fn frozen_cost(&self, camera: &PinholeCamera, cfg: &BundleConfig) -> Option<f32> {
        let mut cost = Sum::default();
        for o in self.observations.iter() {
            if !(o.weight > 0.0) {
                continue;
            }
            let pose = self.poses.get(usize::from(o.obs.pose))?;
            let point = self.points.get(usize::from(o.obs.point))?;
            let lin = evaluate(
                camera,
                cfg,
                &pose.world_from_camera,
                &point.position,
                &o.obs,
                false,
            )?;
            let d = lin.r.norm();
            cost.add(match cfg.weights {
                Weights::Huber => {
                    let delta = if o.obs.depth_m.is_some() {
                        cfg.huber_delta
                    } else {
                        cfg.huber_delta_pixel
                    };
                    huber(d, delta).0
                }
                Weights::Credibility(_) => 0.5 * o.weight * d * d,
            });
        }
        for p in self.points.iter() {
            if let Some((c, _)) = Self::prior_term(cfg, p) {
                cost.add(c);
            }
        }
        let cost = cost.value();
        cost.is_finite().then_some(cost)
    }

    /// The normal-equation blocks of point `j` at the current state, with the current
    /// weights; `pose_term(i, lin, w)` is called for every contributing observation in a free
    /// pose `i`.
    fn point_system(
        &self,
        j: usize,
        camera: &PinholeCamera,
        cfg: &BundleConfig,
        mut pose_term: impl FnMut(usize, &Linear, f32),
    ) -> Option<PointSystem<P>> {
        let point = self.points.get(j)?;
        let mut sys = PointSystem {
            v: Matrix3::zeros(),
            g: ZERO3,
            w: [ZERO63; P],
            present: [false; P],
        };
        if let Some((_, f)) = Self::prior_term(cfg, point) {
            sys.v += Matrix3::identity() * f;
            sys.g += (point.position - point.prior) * f;
        }
        let first = usize::from(point.first);
        let end = first + usize::from(point.count);
        for &k in self.by_point.get(first..end).unwrap_or(&[]) {
            let Some(o) = self.observations.get(usize::from(k)) else {
                continue;
            };
            if !(o.weight > 0.0) {
                continue;
            }
            let i = usize::from(o.obs.pose);
            let Some(pose) = self.poses.get(i) else {
                continue;
            };
            let lin = evaluate(
                camera,
                cfg,
                &pose.world_from_camera,
                &point.position,
                &o.obs,
                true,
            );
            let Some(lin) = lin else {
                continue;
            };
            let w = o.weight;
            let jxt = lin.jx.transpose();
            sys.v += jxt * lin.jx * w;
            sys.g += jxt * lin.r * w;
            if !pose.fixed {
                pose_term(i, &lin, w);
                if let (Some(block), Some(present)) = (sys.w.get_mut(i), sys.present.get_mut(i)) {
                    *block += lin.jp.transpose() * lin.jx * w;
                    *present = true;
                }
            }
        }
        Some(sys)
    }
}

/// Solver workspace: the reduced camera system.
struct Workspace<const P: usize> {
    /// Lower block triangle of `S`, then of its Cholesky factor.
    s: [[Matrix6<f32>; P]; P],
    /// Pose blocks `U_i` of the Hessian.
    u: [Matrix6<f32>; P],
    /// Pose gradients `g_i`.
    g: [Vector6<f32>; P],
    /// Right-hand side of the reduced system.
    rhs: [Vector6<f32>; P],
    /// Jacobi scaling of the reduced system.
    scale: [Vector6<f32>; P],
    /// The pose steps.
    step: [Vector6<f32>; P],
}

/// Solves the lower-block-triangle system `S x = rhs` (first `n` blocks) in place by Jacobi
/// scaling and block Cholesky; `false` when `S` is not positive definite.
fn block_cholesky_solve<const P: usize>(ws: &mut Workspace<P>, n: usize) -> bool {
    let n = n.min(P);
    // Jacobi scaling to unit diagonal. All indices below are below `n <= P`.
    for i in 0..n {
        let mut sc = ZERO6;
        for k in 0..6 {
            let d = ws.s[i][i][(k, k)];
            if !positive(d) {
                return false;
            }
            sc[k] = 1.0 / ComplexField::sqrt(d);
        }
        ws.scale[i] = sc;
    }
    for i in 0..n {
        for j in 0..=i {
            let (si, sj) = (ws.scale[i], ws.scale[j]);
            let b = &mut ws.s[i][j];
            for r in 0..6 {
                for c in 0..6 {
                    b[(r, c)] *= si[r] * sj[c];
                }
            }
        }
        ws.rhs[i] = ws.rhs[i].component_mul(&ws.scale[i]);
    }
    // Factor S = L L^T, L overwriting the lower blocks.
    for j in 0..n {
        let mut d = ws.s[j][j];
        for k in 0..j {
            let l = ws.s[j][k];
            d -= l * l.transpose();
        }
        let Some(c) = Cholesky::new(d) else {
            return false;
        };
        let ljj = c.l();
        ws.s[j][j] = ljj;
        for i in j + 1..n {
            let mut a = ws.s[i][j];
            for k in 0..j {
                a -= ws.s[i][k] * ws.s[j][k].transpose();
            }
            // L_ij = a L_jj^-T, i.e. L_ij^T = L_jj^-1 a^T.
            let Some(lt) = ljj.solve_lower_triangular(&a.transpose()) else {
                return false;
            };
            ws.s[i][j] = lt.transpose();
        }
    }
    // L y = rhs.
    for j in 0..n {
        let mut t = ws.rhs[j];
        for k in 0..j {
            t -= ws.s[j][k] * ws.step[k];
        }
        let Some(y) = ws.s[j][j].solve_lower_triangular(&t) else {
            return false;
        };
        ws.step[j] = y;
    }
    // L^T x = y.
    for j in (0..n).rev() {
        let mut t = ws.step[j];
        for k in j + 1..n {
            t -= ws.s[k][j].transpose() * ws.step[k];
        }
        let Some(x) = ws.s[j][j].tr_solve_lower_triangular(&t) else {
            return false;
        };
        ws.step[j] = x;
    }
    for j in 0..n {
        ws.step[j] = ws.step[j].component_mul(&ws.scale[j]);
        if !ws.step[j].iter().all(|v| v.is_finite()) {
            return false;
        }
    }
    true
}

/// A fixed-capacity local bundle adjuster over up to `P` keyframe poses, `L` points and `O`
/// observations (see the module documentation). `O` must be below 65536.
pub struct LocalBundle<const P: usize, const L: usize, const O: usize> {
    problem: Problem<P, L, O>,
    ws: Workspace<P>,
}

impl<const P: usize, const L: usize, const O: usize> Default for LocalBundle<P, L, O> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const P: usize, const L: usize, const O: usize> LocalBundle<P, L, O> {
    /// Observation indices are stored as `u16`.
    const CAPACITY_OK: () = assert!(O <= 65535, "LocalBundle: O must be below 65536");

    /// An empty bundle.
    #[allow(clippy::let_unit_value)]
    pub const fn new() -> Self {
        let () = Self::CAPACITY_OK;
        Self {
            problem: Problem {
                poses: Vec::new(),
                points: Vec::new(),
                observations: Vec::new(),
                by_point: [0; O],
            },
            ws: Workspace {
                s: [[ZERO66; P]; P],
                u: [ZERO66; P],
                g: [ZERO6; P],
                rhs: [ZERO6; P],
                scale: [ZERO6; P],
                step: [ZERO6; P],
            },
        }
    }

    /// Removes every pose, point and observation.
    pub fn clear(&mut self) {
        self.problem.poses.clear();
        self.problem.points.clear();
        self.problem.observations.clear();
    }

    /// Adds a keyframe pose (`world_from_camera`); a `fixed` pose is a constant of the problem.
    /// Returns its index, or `None` when the bundle is full or the pose is not finite.
    pub fn add_pose(&mut self, world_from_camera: Pose, fixed: bool) -> Option<usize> {
        if !world_from_camera.is_finite() || self.problem.poses.len() > usize::from(u16::MAX) {
            return None;
        }
        let index = self.problem.poses.len();
        self.problem
            .poses
            .push(PoseSlot {
                world_from_camera,
                fixed,
                saved: world_from_camera,
            })
            .ok()?;
        Some(index)
    }

    /// Adds a point (world, metres), which is also its map position for the credibility prior.
    /// Returns its index, or `None` when the bundle is full or the point is not finite.
    pub fn add_point(&mut self, world: [f32; 3]) -> Option<usize> {
        if !world.iter().all(|v| v.is_finite()) || self.problem.points.len() > usize::from(u16::MAX)
        {
            return None;
        }
        let index = self.problem.points.len();
        let p = Vector3::from(world);
        self.problem
            .points
            .push(PointSlot {
                position: p,
                prior: p,
                saved: p,
                first: 0,
                count: 0,
            })
            .ok()?;
        Some(index)
    }

    /// Adds an observation. `false` when the bundle is full, the pose or point index is not
    /// one added, the pixel is not finite, the depth is not finite and positive, or the dynamic
    /// probability is outside `[0, 1]`.
    pub fn add_observation(&mut self, obs: Observation) -> bool {
        let valid = usize::from(obs.pose) < self.problem.poses.len()
            && usize::from(obs.point) < self.problem.points.len()
            && obs.pixel.iter().all(|v| v.is_finite())
            && obs.depth_m.is_none_or(positive)
            && obs.dynamic_probability >= 0.0
            && obs.dynamic_probability <= 1.0;
        valid
            && self
                .problem
                .observations
                .push(ObservationSlot { obs, weight: 0.0 })
                .is_ok()
    }

    /// Number of poses added.
    pub fn pose_count(&self) -> usize {
        self.problem.poses.len()
    }

    /// Number of points added.
    pub fn point_count(&self) -> usize {
        self.problem.points.len()
    }

    /// Number of observations added.
    pub fn observation_count(&self) -> usize {
        self.problem.observations.len()
    }

    /// The current `world_from_camera` of pose `i`.
    pub fn pose(&self, i: usize) -> Option<Pose> {
        self.problem.poses.get(i).map(|p| p.world_from_camera)
    }

    /// True when pose `i` exists and is fixed.
    pub fn is_fixed(&self, i: usize) -> bool {
        self.problem.poses.get(i).is_some_and(|p| p.fixed)
    }

    /// The current position of point `j` (world, metres).
    pub fn point(&self, j: usize) -> Option<[f32; 3]> {
        self.problem
            .points
            .get(j)
            .map(|p| [p.position.x, p.position.y, p.position.z])
    }

    /// Observation `k` as added.
    pub fn observation(&self, k: usize) -> Option<Observation> {
        self.problem.observations.get(k).map(|o| o.obs)
    }

    /// The weight of observation `k` after the last [`LocalBundle::solve`]: the Huber weight
    /// or the credibility `alpha_k`; 0 when it was skipped or excluded (and before any solve).
    pub fn observation_weight(&self, k: usize) -> Option<f32> {
        self.problem.observations.get(k).map(|o| o.weight)
    }

    /// Adjusts the free poses and the points (see the module documentation). Never panics;
    /// with an invalid camera or configuration it changes nothing and reports
    /// [`Termination::InvalidInput`].
    pub fn solve(&mut self, camera: &PinholeCamera, cfg: &BundleConfig) -> BundleReport {
        if !camera.is_valid() || cfg.validate().is_err() {
            return BundleReport::empty(Termination::InvalidInput);
        }
        self.problem.group();
        let (mut cost, mut counts) = self.problem.reweigh(camera, cfg);
        let mut report = BundleReport::empty(Termination::IterationLimit);
        report.initial_cost = cost;
        let mut lambda = cfg.initial_lambda;
        if counts.used == 0 {
            report.termination = Termination::NothingToSolve;
        } else if !(cost > 0.0) {
            report.termination = Termination::Converged;
        } else {
            for _ in 0..cfg.iterations {
                report.iterations += 1;
                let max_step = self.step(camera, cfg, lambda);
                let new_cost = match max_step {
                    Some(_) => self.problem.frozen_cost(camera, cfg),
                    None => None,
                };
                let tiny = max_step.is_some_and(|s| s < cfg.step_tolerance);
                // A rejected step that leaves the cost flat: the optimum to working precision.
                let flat = new_cost.is_some_and(|c| !(c - cost > cfg.cost_tolerance * cost));
                match new_cost {
                    Some(c) if c < cost => {
                        let decrease = (cost - c) / cost;
                        report.accepted_steps += 1;
                        lambda = (lambda * 0.1).max(MIN_LAMBDA);
                        (cost, counts) = self.problem.reweigh(camera, cfg);
                        if tiny || decrease < cfg.cost_tolerance || counts.used == 0 {
                            report.termination = Termination::Converged;
                            break;
                        }
                    }
                    _ => {
                        if max_step.is_some() {
                            self.restore();
                        }
                        if tiny || flat {
                            report.termination = Termination::Converged;
                            break;
                        }
                        lambda *= 10.0;
                        if lambda > MAX_LAMBDA {
                            report.termination = Termination::LambdaLimit;
                            break;
                        }
                    }
                }
            }
        }
        report.final_cost = cost;
        report.final_lambda = lambda;
        report.observations = counts.used;
        report.observations_skipped = counts.skipped;
        report.observations_excluded_by_credibility = counts.excluded;
        report.observations_beyond_huber = counts.beyond_huber;
        report.converged = report.termination == Termination::Converged;
        report
    }

    /// Puts back the state saved by the last [`LocalBundle::step`].
    fn restore(&mut self) {
        for p in self.problem.poses.iter_mut() {
            p.world_from_camera = p.saved;
        }
        for p in self.problem.points.iter_mut() {
            p.position = p.saved;
        }
    }

    /// Builds and solves the damped reduced system, then applies the step (saving the state
    /// first). Returns the largest step component, or `None` (nothing changed) when the system
    /// cannot be solved.
    fn step(&mut self, camera: &PinholeCamera, cfg: &BundleConfig, lambda: f32) -> Option<f32> {
        if !self.solve_system(camera, cfg, lambda) {
            return None;
        }
        let mut max_step = 0f32;
        // Points first: their back-substitution reads the poses before the step.
        for j in 0..self.problem.points.len() {
            let dx = self.point_step(j, camera, cfg, lambda);
            if let Some(p) = self.problem.points.get_mut(j) {
                p.saved = p.position;
                p.position += dx;
                max_step = max_step.max(dx.amax());
            }
        }
        for (p, xi) in self.problem.poses.iter_mut().zip(self.ws.step.iter()) {
            p.saved = p.world_from_camera;
            if !p.fixed {
                let xi = [xi[0], xi[1], xi[2], xi[3], xi[4], xi[5]];
                p.world_from_camera = p.world_from_camera.compose(&Pose::exp(&xi)).renormalised();
                max_step = max_step.max(xi.iter().fold(0f32, |m, v| m.max(v.abs())));
            }
        }
        Some(max_step)
    }

    /// Builds the reduced camera system with damping `lambda` and solves it into `ws.step`.
    fn solve_system(&mut self, camera: &PinholeCamera, cfg: &BundleConfig, lambda: f32) -> bool {
        let n = self.problem.poses.len().min(P);
        let ws = &mut self.ws;
        for i in 0..n {
            ws.u[i] = ZERO66;
            ws.g[i] = ZERO6;
            ws.rhs[i] = ZERO6;
            ws.step[i] = ZERO6;
            for j in 0..n {
                ws.s[i][j] = ZERO66;
            }
        }
        for j in 0..self.problem.points.len() {
            let (u, g) = (&mut ws.u, &mut ws.g);
            let sys = self.problem.point_system(j, camera, cfg, |i, lin, w| {
                let jpt = lin.jp.transpose();
                if let (Some(u), Some(g)) = (u.get_mut(i), g.get_mut(i)) {
                    *u += jpt * lin.jp * w;
                    *g += jpt * lin.r * w;
                }
            });
            let Some(sys) = sys else {
                continue;
            };
            let Some(vinv) = damp(&sys.v, lambda)
                .and_then(Cholesky::<f32, U3>::new)
                .map(|c| c.inverse())
            else {
                continue;
            };
            for a in 0..n {
                if !sys.present[a] {
                    continue;
                }
                let wa_vinv = sys.w[a] * vinv;
                ws.rhs[a] += wa_vinv * sys.g;
                for b in 0..=a {
                    if sys.present[b] {
                        ws.s[a][b] -= wa_vinv * sys.w[b].transpose();
                    }
                }
            }
        }
        for i in 0..n {
            let fixed = self.problem.poses.get(i).is_none_or(|p| p.fixed);
            match damp(&ws.u[i], lambda) {
                Some(ud) if !fixed => {
                    ws.s[i][i] += ud;
                    ws.rhs[i] -= ws.g[i];
                }
                _ => {
                    // Not a variable: an identity row with a zero right-hand side.
                    for j in 0..n {
                        ws.s[i][j] = ZERO66;
                        ws.s[j][i] = ZERO66;
                    }
                    ws.s[i][i] = Matrix6::identity();
                    ws.rhs[i] = ZERO6;
                }
            }
        }
        block_cholesky_solve(ws, n)
    }

    /// The back-substituted step of point `j` (zero when it is not constrained).
    fn point_step(
        &self,
        j: usize,
        camera: &PinholeCamera,
        cfg: &BundleConfig,
        lambda: f32,
    ) -> Vector3<f32> {
        let Some(sys) = self.problem.point_system(j, camera, cfg, |_, _, _| {}) else {
            return ZERO3;
        };
        let Some(chol) = damp(&sys.v, lambda).and_then(Cholesky::<f32, U3>::new) else {
            return ZERO3;
        };
        let mut t = -sys.g;
        for ((w, present), xi) in sys
            .w
            .iter()
            .zip(sys.present.iter())
            .zip(self.ws.step.iter())
        {
            if *present {
                t -= w.transpose() * xi;
            }
        }
        let dx = chol.solve(&t);
        if dx.iter().all(|v| v.is_finite()) {
            dx
        } else {
            ZERO3
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random::XorShift32;
    use crate::geometry::se3::exp_so3;
    use crate::optim::dense::dense_solve;
    use std::boxed::Box;
    use std::vec::Vec as StdVec;

    const CAMERA: PinholeCamera = PinholeCamera::TUM_FR1;

    fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
    }

    /// Approximately standard normal (sum of four uniforms).
    fn gauss(rng: &mut XorShift32) -> f32 {
        let s: f32 = (0..4).map(|_| uniform(rng, -0.5, 0.5)).sum();
        s * 3f32.sqrt()
    }

    fn unit(rng: &mut XorShift32) -> Vector3<f32> {
        loop {
            let v = Vector3::new(
                uniform(rng, -1.0, 1.0),
                uniform(rng, -1.0, 1.0),
                uniform(rng, -1.0, 1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }

    struct Scene {
        poses: StdVec<Pose>,
        points: StdVec<Vector3<f32>>,
        obs: StdVec<Observation>,
    }

    /// `n_poses` keyframes along a curved path, `n_points` points in front, every visible
    /// point observed in every keyframe with noise `noise_px` (pixels) and `noise_depth`
    /// (fraction of the depth sigma).
    fn scene(seed: u32, n_poses: usize, n_points: usize, noise_px: f32, noise_depth: f32) -> Scene {
        let mut rng = XorShift32::new(seed);
        let cfg = BundleConfig::default();
        let poses: StdVec<Pose> = (0..n_poses)
            .map(|i| {
                let t = i as f32;
                Pose::new(
                    exp_so3(&Vector3::new(0.01 * t, 0.04 * t, -0.005 * t)),
                    Vector3::new(0.12 * t, 0.01 * t * t * 0.3, 0.05 * t),
                )
            })
            .collect();
        let mut points = StdVec::new();
        let mut obs = StdVec::new();
        while points.len() < n_points {
            let x = Vector3::new(
                uniform(&mut rng, -1.5, 2.5),
                uniform(&mut rng, -1.2, 1.2),
                uniform(&mut rng, 2.0, 5.0),
            );
            let j = points.len();
            let mut seen = StdVec::new();
            for (i, pose) in poses.iter().enumerate() {
                let p = pose.inverse().transform(&x);
                let Some(px) = CAMERA.project([p.x, p.y, p.z]) else {
                    continue;
                };
                if !(px[0] >= 0.0 && px[0] < 640.0 && px[1] >= 0.0 && px[1] < 480.0) {
                    continue;
                }
                let level = (rng.next_u32() % 3) as u8;
                let s_px = level_sigma(&cfg, level).unwrap();
                let sz = cfg.depth_sigma_quadratic * p.z * p.z + cfg.depth_sigma_constant;
                let depth = if rng.next_u32().is_multiple_of(4) {
                    None
                } else {
                    Some(p.z + noise_depth * sz * gauss(&mut rng))
                };
                seen.push(Observation {
                    pose: i as u16,
                    point: j as u16,
                    pixel: [
                        px[0] + noise_px * s_px * gauss(&mut rng),
                        px[1] + noise_px * s_px * gauss(&mut rng),
                    ],
                    depth_m: depth,
                    level,
                    dynamic_probability: 0.0,
                });
            }
            if seen.len() >= 2 {
                points.push(x);
                obs.extend(seen);
            }
        }
        Scene { poses, points, obs }
    }

    /// Fills `b` from `s`, the first `fixed` poses fixed, the others perturbed by
    /// `dt` metres and `dr` radians and the points by `dp` metres.
    fn load<const P: usize, const L: usize, const O: usize>(
        b: &mut LocalBundle<P, L, O>,
        s: &Scene,
        fixed: usize,
        (dt, dr, dp): (f32, f32, f32),
        seed: u32,
    ) {
        let mut rng = XorShift32::new(seed);
        b.clear();
        for (i, pose) in s.poses.iter().enumerate() {
            let pose = if i < fixed {
                *pose
            } else {
                let d = Pose::new(exp_so3(&(unit(&mut rng) * dr)), unit(&mut rng) * dt);
                Pose::new(d.rotation * pose.rotation, pose.translation + d.translation)
            };
            assert_eq!(b.add_pose(pose, i < fixed), Some(i));
        }
        for (j, x) in s.points.iter().enumerate() {
            let x = x + unit(&mut rng) * dp;
            assert_eq!(b.add_point([x.x, x.y, x.z]), Some(j));
        }
        for o in &s.obs {
            assert!(b.add_observation(*o));
        }
    }

    /// Largest translation (m) and rotation (rad) error of the poses.
    fn pose_errors<const P: usize, const L: usize, const O: usize>(
        b: &LocalBundle<P, L, O>,
        s: &Scene,
    ) -> (f32, f32) {
        let mut et = 0f32;
        let mut er = 0f32;
        for (i, truth) in s.poses.iter().enumerate() {
            let p = b.pose(i).unwrap();
            et = et.max((p.translation - truth.translation).norm());
            er = er.max(p.inverse().compose(truth).angle());
        }
        (et, er)
    }

    #[test]
    fn jacobians_match_central_differences() {
        let mut rng = XorShift32::new(11);
        let mut worst = 0f32;
        for trial in 0..50 {
            let twc = Pose::exp(&[
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -0.5, 0.5),
                uniform(&mut rng, -0.5, 0.5),
                uniform(&mut rng, -0.5, 0.5),
            ]);
            let pc = Vector3::new(
                uniform(&mut rng, -1.0, 1.0),
                uniform(&mut rng, -0.8, 0.8),
                uniform(&mut rng, 1.0, 4.0),
            );
            let x = twc.transform(&pc);
            let obs = Observation {
                pose: 0,
                point: 0,
                pixel: [300.0, 200.0],
                depth_m: (trial % 2 == 0).then_some(pc.z + 0.01),
                level: (trial % 3) as u8,
                dynamic_probability: 0.0,
            };
            let cfg = BundleConfig::default();
            let lin = evaluate(&CAMERA, &cfg, &twc, &x, &obs, true).unwrap();
            let r = |pose: &Pose, x: &Vector3<f32>| {
                evaluate(&CAMERA, &cfg, pose, x, &obs, false).unwrap().r
            };
            for k in 0..6 {
                let h = 1e-3;
                let mut e = [0f32; 6];
                e[k] = h;
                let plus = twc.compose(&Pose::exp(&e));
                e[k] = -h;
                let minus = twc.compose(&Pose::exp(&e));
                let num = (r(&plus, &x) - r(&minus, &x)) / (2.0 * h);
                let ana = lin.jp.column(k).into_owned();
                let err = (num - ana).norm() / ana.norm().max(1.0);
                worst = worst.max(err);
                assert!(
                    err < 2e-3,
                    "trial {trial} pose column {k}: {num:?} vs {ana:?}"
                );
            }
            for k in 0..3 {
                let h = 1e-3;
                let mut e = Vector3::zeros();
                e[k] = h;
                let num = (r(&twc, &(x + e)) - r(&twc, &(x - e))) / (2.0 * h);
                let ana = lin.jx.column(k).into_owned();
                let err = (num - ana).norm() / ana.norm().max(1.0);
                worst = worst.max(err);
                assert!(
                    err < 2e-3,
                    "trial {trial} point column {k}: {num:?} vs {ana:?}"
                );
            }
        }
        std::println!("jacobians: worst relative column error {worst:.2e}");
    }

    #[test]
    fn schur_step_matches_dense_f64_solve() {
        let s = scene(5, 4, 30, 0.5, 0.5);
        let cred = Weights::Credibility(CredibilityConfig::default());
        for (weights, lambda) in [
            (Weights::Huber, 1e-3f32),
            (Weights::Huber, 1.0),
            (cred, 1e-2),
        ] {
            let cfg = BundleConfig {
                weights,
                ..BundleConfig::default()
            };
            let mut b = Box::new(LocalBundle::<4, 32, 128>::new());
            load(&mut b, &s, 1, (0.01, 0.01, 0.005), 9);
            b.problem.group();
            let (_, counts) = b.problem.reweigh(&CAMERA, &cfg);
            assert!(counts.used > 60);
            // Dense system over the free poses (1..4) and the points.
            let free = 3;
            let n = 6 * free + 3 * s.points.len();
            let mut h = vec![vec![0f64; n]; n];
            let mut g = vec![0f64; n];
            for o in b.problem.observations.iter() {
                if !(o.weight > 0.0) {
                    continue;
                }
                let pi = usize::from(o.obs.pose);
                let pj = usize::from(o.obs.point);
                let pose = b.problem.poses[pi].world_from_camera;
                let x = b.problem.points[pj].position;
                let lin = evaluate(&CAMERA, &cfg, &pose, &x, &o.obs, true).unwrap();
                // Jacobian rows over the dense variables.
                let mut cols: StdVec<(usize, [f64; 3])> = StdVec::new();
                if pi >= 1 {
                    for c in 0..6 {
                        let col = lin.jp.column(c);
                        cols.push((
                            6 * (pi - 1) + c,
                            [col[0] as f64, col[1] as f64, col[2] as f64],
                        ));
                    }
                }
                for c in 0..3 {
                    let col = lin.jx.column(c);
                    cols.push((
                        6 * free + 3 * pj + c,
                        [col[0] as f64, col[1] as f64, col[2] as f64],
                    ));
                }
                let w = o.weight as f64;
                for &(a, ja) in &cols {
                    g[a] += w * (0..3).map(|r| ja[r] * lin.r[r] as f64).sum::<f64>();
                    for &(c, jc) in &cols {
                        h[a][c] += w * (0..3).map(|r| ja[r] * jc[r]).sum::<f64>();
                    }
                }
            }
            for (j, p) in b.problem.points.iter().enumerate() {
                if let Some((_, f)) = Problem::<4, 32, 128>::prior_term(&cfg, p) {
                    for c in 0..3 {
                        let a = 6 * free + 3 * j + c;
                        h[a][a] += f as f64;
                        g[a] += f as f64 * (p.position[c] - p.prior[c]) as f64;
                    }
                }
            }
            // Marquardt damping per block, as `damp`.
            let mut blocks: StdVec<(usize, usize)> = (0..free).map(|i| (6 * i, 6)).collect();
            blocks.extend((0..s.points.len()).map(|j| (6 * free + 3 * j, 3)));
            for (start, len) in blocks {
                let maxd = (start..start + len).map(|k| h[k][k]).fold(0f64, f64::max);
                for k in start..start + len {
                    h[k][k] += lambda as f64 * h[k][k].max(maxd * DAMPING_FLOOR as f64);
                }
            }
            let dense = dense_solve(h, g.iter().map(|v| -v).collect());
            let max_step = b.step(&CAMERA, &cfg, lambda).unwrap();
            let mut ours = StdVec::new();
            for i in 1..4 {
                ours.extend(b.ws.step[i].iter().map(|v| *v as f64));
            }
            for p in b.problem.points.iter() {
                ours.extend((p.position - p.saved).iter().map(|v| *v as f64));
            }
            let diff: f64 = ours
                .iter()
                .zip(&dense)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            let norm: f64 = dense.iter().map(|v| v * v).sum::<f64>().sqrt();
            let pose_diff: f64 = ours[..18]
                .iter()
                .zip(&dense[..18])
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            let pose_norm: f64 = dense[..18].iter().map(|v| v * v).sum::<f64>().sqrt();
            std::println!(
                "{weights:?} lambda {lambda}: step norm {norm:.3e}, relative difference {:.2e} (poses {:.2e}), max step {max_step:.2e}",
                diff / norm,
                pose_diff / pose_norm
            );
            assert!(norm > 1e-3);
            assert!(diff / norm < 1e-3, "relative difference {}", diff / norm);
            assert!(pose_diff / pose_norm < 1e-3);
        }
    }

    #[test]
    fn synthetic_scene_returns_to_truth() {
        let s = scene(21, 6, 200, 0.3, 0.3);
        std::println!(
            "scene: {} points, {} observations",
            s.points.len(),
            s.obs.len()
        );
        let mut b = Box::new(LocalBundle::<8, 256, 1600>::new());
        load(&mut b, &s, 1, (0.02, 1f32.to_radians(), 0.01), 3);
        let fixed_before = b.pose(0).unwrap();
        let (t0, r0) = pose_errors(&b, &s);
        let report = b.solve(&CAMERA, &BundleConfig::default());
        let (t1, r1) = pose_errors(&b, &s);
        let point_err = s
            .points
            .iter()
            .enumerate()
            .map(|(j, x)| (Vector3::from(b.point(j).unwrap()) - x).norm())
            .fold(0f32, f32::max);
        std::println!(
            "before: {:.1} mm, {:.3} deg; after: {:.2} mm, {:.4} deg; worst point {:.1} mm; {report:?}",
            t0 * 1e3,
            r0.to_degrees(),
            t1 * 1e3,
            r1.to_degrees(),
            point_err * 1e3
        );
        assert!(t0 > 0.015 && r0.to_degrees() > 0.8);
        assert!(t1 < 0.003, "translation error {t1} m");
        assert!(
            r1.to_degrees() < 0.05,
            "rotation error {} deg",
            r1.to_degrees()
        );
        assert_eq!(b.pose(0).unwrap(), fixed_before);
        assert!(report.final_cost < 0.1 * report.initial_cost);
        assert!(report.accepted_steps >= 1);
        assert_eq!(report.observations, s.obs.len());

        // Without noise the truth is the optimum: recovered to float precision.
        let exact = scene(21, 6, 200, 0.0, 0.0);
        load(&mut b, &exact, 1, (0.02, 1f32.to_radians(), 0.01), 3);
        let report = b.solve(&CAMERA, &BundleConfig::default());
        let (t2, r2) = pose_errors(&b, &exact);
        std::println!(
            "noise-free: {:.4} mm, {:.5} deg, {report:?}",
            t2 * 1e3,
            r2.to_degrees()
        );
        assert!(t2 < 1e-4 && r2.to_degrees() < 1e-3, "{t2} m, {r2} rad");
        assert!(report.converged);
    }

    #[test]
    fn outlier_is_downweighted_and_credibility_excludes_it() {
        let mut s = scene(21, 6, 200, 0.3, 0.3);
        // Observation 100 is 40 px off.
        let k = 100;
        s.obs[k].pixel[0] += 40.0;
        let mut b = Box::new(LocalBundle::<8, 256, 1600>::new());
        let perturb = (0.02, 1f32.to_radians(), 0.01);

        // Huber.
        load(&mut b, &s, 1, perturb, 3);
        let report = b.solve(&CAMERA, &BundleConfig::default());
        let (t, r) = pose_errors(&b, &s);
        let w = b.observation_weight(k).unwrap();
        std::println!(
            "huber: outlier weight {w:.3}, {:.2} mm, {:.4} deg, {report:?}",
            t * 1e3,
            r.to_degrees()
        );
        assert!(w < 0.2, "outlier weight {w}");
        assert!(report.observations_beyond_huber >= 1);
        assert!(t < 0.003 && r.to_degrees() < 0.05);
        let wmin_others = (0..s.obs.len())
            .filter(|&i| i != k)
            .map(|i| b.observation_weight(i).unwrap())
            .fold(1f32, f32::min);
        assert!(wmin_others > 0.5, "an inlier weighted {wmin_others}");

        // Credibility: the outlier is uncertain (p = 0.5, entropy 1 bit) and far off: excluded.
        s.obs[k].dynamic_probability = 0.5;
        let cfg = BundleConfig {
            weights: Weights::Credibility(CredibilityConfig::default()),
            iterations: 10,
            ..BundleConfig::default()
        };
        load(&mut b, &s, 1, perturb, 3);
        let report = b.solve(&CAMERA, &cfg);
        let (t, r) = pose_errors(&b, &s);
        std::println!(
            "credibility: {:.2} mm, {:.4} deg, {report:?}",
            t * 1e3,
            r.to_degrees()
        );
        assert_eq!(b.observation_weight(k), Some(0.0));
        assert_eq!(report.observations_excluded_by_credibility, 1);
        assert_eq!(report.observations, s.obs.len() - 1);
        assert!(t < 0.005 && r.to_degrees() < 0.1, "{t} m, {r} rad");
        // An inlier has alpha = exp(-d) with p = 0.
        let w0 = b.observation_weight(0).unwrap();
        assert!(w0 > 0.0 && w0 <= 1.0);
        // The same observation with p = 0 (certainly static) keeps a small positive weight.
        s.obs[k].dynamic_probability = 0.0;
        load(&mut b, &s, 1, perturb, 3);
        let report = b.solve(&CAMERA, &cfg);
        assert_eq!(report.observations_excluded_by_credibility, 0);
        let wk = b.observation_weight(k).unwrap();
        assert!(wk > 0.0 && wk < 1e-10, "{wk}");
    }

    #[test]
    fn degenerate_input_does_not_panic_or_change_anything() {
        let cfg = BundleConfig::default();
        let mut b = Box::new(LocalBundle::<3, 8, 16>::new());
        // Empty.
        let r = b.solve(&CAMERA, &cfg);
        assert_eq!(r.termination, Termination::NothingToSolve);
        assert_eq!((r.iterations, r.observations, r.converged), (0, 0, false));

        // Poses and points but no observations: nothing moves, bit for bit.
        let p0 = Pose::exp(&[0.1, 0.2, 0.3, 0.01, 0.02, 0.03]);
        let p1 = Pose::exp(&[0.3, 0.2, 0.1, -0.01, 0.02, 0.0]);
        assert_eq!(b.add_pose(p0, true), Some(0));
        assert_eq!(b.add_pose(p1, false), Some(1));
        let x = p0.transform_array([0.2, -0.1, 2.0]);
        assert_eq!(b.add_point(x), Some(0));
        let r = b.solve(&CAMERA, &cfg);
        assert_eq!(r.termination, Termination::NothingToSolve);
        assert_eq!(
            (b.pose(0), b.pose(1), b.point(0)),
            (Some(p0), Some(p1), Some(x))
        );

        // Rejected input.
        let good = Observation {
            pose: 0,
            point: 0,
            pixel: [300.0, 200.0],
            depth_m: Some(2.0),
            level: 0,
            dynamic_probability: 0.0,
        };
        assert!(!b.add_observation(Observation {
            pixel: [f32::NAN, 1.0],
            ..good
        }));
        assert!(!b.add_observation(Observation {
            depth_m: Some(f32::NAN),
            ..good
        }));
        assert!(!b.add_observation(Observation {
            depth_m: Some(-1.0),
            ..good
        }));
        assert!(!b.add_observation(Observation {
            dynamic_probability: 1.5,
            ..good
        }));
        assert!(!b.add_observation(Observation { pose: 2, ..good }));
        assert!(!b.add_observation(Observation { point: 1, ..good }));
        assert_eq!(b.add_point([f32::INFINITY, 0.0, 0.0]), None);
        let mut nan_pose = p0;
        nan_pose.translation.x = f32::NAN;
        assert_eq!(b.add_pose(nan_pose, false), None);
        assert_eq!(b.observation_count(), 0);

        // Every pose fixed, exact observations: the poses stay bit for bit, the point stays.
        let mut b = Box::new(LocalBundle::<3, 8, 16>::new());
        b.add_pose(p0, true);
        b.add_pose(p1, true);
        b.add_point(x);
        for (i, p) in [p0, p1].iter().enumerate() {
            let pc = p.inverse().transform_array(x);
            assert!(b.add_observation(Observation {
                pose: i as u16,
                pixel: CAMERA.project(pc).unwrap(),
                depth_m: Some(pc[2]),
                ..good
            }));
        }
        let r = b.solve(&CAMERA, &cfg);
        assert!(r.converged, "{r:?}");
        assert_eq!((b.pose(0), b.pose(1)), (Some(p0), Some(p1)));
        let moved = (Vector3::from(b.point(0).unwrap()) - Vector3::from(x)).norm();
        assert!(moved < 1e-5, "{moved}");

        // A point behind the camera is skipped, the others still solve.
        let behind = p0.transform_array([0.0, 0.0, -2.0]);
        let j = b.add_point(behind).unwrap();
        assert!(b.add_observation(Observation {
            point: j as u16,
            ..good
        }));
        let r = b.solve(&CAMERA, &cfg);
        assert_eq!(r.observations_skipped, 1);
        assert_eq!(r.observations, 2);
        assert_eq!(b.observation_weight(2), Some(0.0));
        assert_eq!(b.point(j), Some(behind));
        // Only a point behind: nothing to solve.
        let mut c = Box::new(LocalBundle::<3, 8, 16>::new());
        c.add_pose(p0, false);
        c.add_point(behind);
        assert!(c.add_observation(good));
        let r = c.solve(&CAMERA, &cfg);
        assert_eq!(r.termination, Termination::NothingToSolve);
        assert_eq!(c.pose(0), Some(p0));

        // Invalid camera or configuration: refused, nothing changes.
        let r = b.solve(&PinholeCamera::new(0.0, 1.0, 0.0, 0.0), &cfg);
        assert_eq!(r.termination, Termination::InvalidInput);
        let mut bad = cfg;
        bad.pixel_sigma_px = f32::NAN;
        assert_eq!(
            b.solve(&CAMERA, &bad).termination,
            Termination::InvalidInput
        );
        assert!(bad.validate().is_err() && cfg.validate().is_ok());

        // Full: capacity refusals.
        let mut d = LocalBundle::<1, 1, 1>::new();
        assert_eq!(d.add_pose(p0, false), Some(0));
        assert_eq!(d.add_pose(p0, false), None);
        assert_eq!(d.add_point(x), Some(0));
        assert_eq!(d.add_point(x), None);
        assert!(d.add_observation(good));
        assert!(!d.add_observation(good));
        // A free pose seeing one point with a huge level: sigma overflows, skipped.
        let mut e = LocalBundle::<1, 1, 1>::new();
        e.add_pose(p0, false);
        e.add_point(x);
        assert!(e.add_observation(Observation { level: 255, ..good }));
        let r = e.solve(&CAMERA, &cfg);
        assert_eq!(
            (r.termination, r.observations_skipped),
            (Termination::NothingToSolve, 1)
        );
        d.clear();
        assert_eq!(
            (d.pose_count(), d.point_count(), d.observation_count()),
            (0, 0, 0)
        );
    }

    #[test]
    fn entropy_and_weights() {
        assert_eq!(binary_entropy_bits(0.0), 0.0);
        assert_eq!(binary_entropy_bits(1.0), 0.0);
        assert!((binary_entropy_bits(0.5) - 1.0).abs() < 1e-6);
        // tau_e = 0.21 bits is reached near p = 0.033.
        assert!(binary_entropy_bits(0.03) < 0.21 && binary_entropy_bits(0.04) > 0.21);
        assert_eq!(huber(1.0, 2.0), (0.5, 1.0));
        let (c, w) = huber(4.0, 2.0);
        assert_eq!((c, w), (6.0, 0.5));
        let d = BundleConfig::default();
        assert!((d.huber_delta - 7.815f32.sqrt()).abs() < 1e-2);
        assert!((d.huber_delta_pixel - 5.991f32.sqrt()).abs() < 1e-3);
        assert!((level_sigma(&d, 2).unwrap() - 1.0 / 0.36).abs() < 1e-5);
    }

    #[test]
    fn size_of_local_bundle() {
        let big = core::mem::size_of::<LocalBundle<10, 1000, 4000>>();
        std::println!(
            "size_of LocalBundle<10, 1000, 4000> = {big} bytes; Observation {}, slots: pose {}, point {}, observation {}; LocalBundle<8, 256, 1600> = {}",
            core::mem::size_of::<Observation>(),
            core::mem::size_of::<PoseSlot>(),
            core::mem::size_of::<PointSlot>(),
            core::mem::size_of::<ObservationSlot>() + 2,
            core::mem::size_of::<LocalBundle<8, 256, 1600>>()
        );
        assert!(big < 400_000);
    }
}
