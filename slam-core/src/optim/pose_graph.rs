//! A fixed-capacity SE(3) pose graph for loop closure: `V` camera poses (vertices) tied by `E`
//! relative-pose measurements (edges), optimised by Levenberg-Marquardt without a heap and
//! without a dense `6V x 6V` matrix.
//!
//! ## Model
//!
//! Vertex `i` holds `T_i = world_from_camera_i`. An [`Edge`] from `i` to `j` measures
//! `Z = i_from_j`, the pose of camera `j` in camera `i`'s frame (odometry, or a loop closure).
//! Its residual is the tangent vector (`[rho, omega]`, conventions of
//! [`crate::geometry::se3`])
//!
//! ```text
//! r = log( Z^-1 * T_i^-1 * T_j ),
//! ```
//!
//! zero when the vertices agree with the measurement. Its information matrix is
//! `W = diag(tw, tw, tw, rw, rw, rw)` ([`Edge::translation_weight`] in 1/m^2,
//! [`Edge::rotation_weight`] in 1/rad^2) and the cost of the graph is the chi-squared sum
//! `sum r^T W r` over the edges.
//!
//! ## Method
//!
//! - **Perturbations** are on the right, in each camera's own frame: `T_i <- T_i exp(d_i)`.
//! - **Jacobians** are analytic. With `J = J_r^-1(r)`, the inverse right Jacobian of SE(3) at the
//!   residual, `dr/dd_j = J` and `dr/dd_i = -J Ad(T_j^-1 T_i)`, where `Ad` is the SE(3) adjoint
//!   `[[R, t^ R], [0, R]]`. `J_r^-1` is taken to second order of its series,
//!   `I + ad(r)/2 + ad(r)^2/12` with `ad([rho, omega]) = [[w^, rho^], [0, w^]]`; the neglected
//!   terms are of order `|r|^4`, far below `f32` precision for the residuals of a consistent
//!   graph, and the step-acceptance test on the true cost keeps a poorer step from being taken.
//! - **Normal equations** `(H + lambda D) d = -J^T W r` are stored block-sparse: one symmetric
//!   6x6 block per vertex and one 6x6 off-diagonal block per edge. The damping is Marquardt's,
//!   `D = diag(max(H_kk, 1e-6))` (the floor keeps a vertex without edges well-posed).
//! - **Linear solve** by preconditioned conjugate gradients with a block-Jacobi preconditioner
//!   (each damped 6x6 diagonal block inverted through its Cholesky factor), at most
//!   [`PoseGraphConfig::pcg_iterations`] iterations or until the residual norm falls below
//!   [`PoseGraphConfig::pcg_tolerance`] of the right-hand side's. An inexact solve is only a
//!   poorer step; LM still accepts it only when the cost falls.
//! - **Gauge.** Fixed vertices are not variables: their blocks are left out of the system and
//!   they never move. Fix at least one vertex (usually the first), or the whole graph is free
//!   to drift (the damping keeps that solvable, but the result floats).
//! - **Acceptance.** A step is kept only if the cost decreases; then `lambda` is multiplied by
//!   [`PoseGraphConfig::lambda_down`], otherwise the poses are restored and `lambda` is
//!   multiplied by [`PoseGraphConfig::lambda_up`].
//!
//! Rotations are re-orthonormalised after every update. Everything is `f32`.
//!
//! ## Memory
//!
//! Everything lives inside the [`PoseGraph`] value (vertices, edges, the normal-equation
//! blocks and the conjugate-gradient vectors); nothing is allocated. Measured on x86-64:
//! `size_of::<PoseGraph<64, 256>>()` is 86 096 bytes and `size_of::<PoseGraph<256, 1024>>()` is
//! 344 336 bytes: 529 bytes per vertex (the pose and its backup, two 6x6 blocks, six 6-vectors)
//! and 204 per edge (the edge and its 6x6 off-diagonal block), plus 16. Place it in a `static`
//! or a `Box`, not on a small stack.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::geometry::se3::{hat, Pose};
use nalgebra::{ArrayStorage, ComplexField, Matrix3, Matrix6, Vector6};

/// Floor of the Marquardt damping diagonal (keeps vertices without edges well-posed).
const MIN_DAMPING_DIAGONAL: f32 = 1e-6;

const ZERO6: Matrix6<f32> = Matrix6::from_array_storage(ArrayStorage([[0.0; 6]; 6]));
const ZERO_VEC6: Vector6<f32> = Vector6::from_array_storage(ArrayStorage([[0.0; 6]; 1]));

/// A relative-pose measurement between two vertices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Index of the vertex the measurement is expressed in.
    pub from: u16,
    /// Index of the measured vertex.
    pub to: u16,
    /// The measured `from_from_to`: the pose of camera `to` in camera `from`'s frame.
    pub from_from_to: Pose,
    /// Information (inverse variance) of each translation component, in 1/m^2. Finite and
    /// non-negative.
    pub translation_weight: f32,
    /// Information (inverse variance) of each rotation component, in 1/rad^2. Finite and
    /// non-negative.
    pub rotation_weight: f32,
}

impl Edge {
    /// An edge from its fields.
    pub const fn new(
        from: u16,
        to: u16,
        from_from_to: Pose,
        translation_weight: f32,
        rotation_weight: f32,
    ) -> Self {
        Self {
            from,
            to,
            from_from_to,
            translation_weight,
            rotation_weight,
        }
    }

    /// The information diagonal `[tw, tw, tw, rw, rw, rw]`.
    fn weights(&self) -> Vector6<f32> {
        let (t, r) = (self.translation_weight, self.rotation_weight);
        Vector6::new(t, t, t, r, r, r)
    }

    /// True when the measurement and both weights are finite and the weights non-negative.
    fn is_valid(&self) -> bool {
        self.from_from_to.is_finite()
            && self.translation_weight.is_finite()
            && self.rotation_weight.is_finite()
            && self.translation_weight >= 0.0
            && self.rotation_weight >= 0.0
    }
}

/// Parameters of [`PoseGraph::optimise`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct PoseGraphConfig {
    /// Largest number of Levenberg-Marquardt iterations (accepted or rejected steps). Default
    /// 20: the drifted 60-pose loop of the tests converges in 12 (11 accepted steps).
    pub iterations: u32,
    /// Largest number of conjugate-gradient iterations per linear solve. Default 50. A chain
    /// of `n` poses has a condition number growing like `n^2`, so long chains are solved
    /// inexactly per step and finish over several LM iterations.
    pub pcg_iterations: u32,
    /// The conjugate gradients stop when the residual norm is below this fraction of the
    /// right-hand side's norm. Default `1e-6`, about ten times `f32` epsilon.
    pub pcg_tolerance: f32,
    /// Starting Marquardt damping. Default `1e-4`: pose graphs are nearly linear near a good
    /// initial guess, so the first step is almost a Gauss-Newton step. Positive.
    pub initial_lambda: f32,
    /// Factor applied to `lambda` after a rejected step. Default 10. Above 1.
    pub lambda_up: f32,
    /// Factor applied to `lambda` after an accepted step. Default 0.1. In `(0, 1]`.
    pub lambda_down: f32,
    /// The optimisation stops (not converged) when `lambda` would exceed this. Default `1e10`.
    pub max_lambda: f32,
    /// Converged when an accepted step lowers the cost by less than this fraction of it.
    /// Default `1e-6`, near the precision of an `f32` sum over many edges.
    pub cost_tolerance: f32,
    /// Converged when every component of a step is below this, in metres or radians (after an
    /// accepted or a rejected step: a rejected step that small cannot be improved on). Default
    /// `1e-6`.
    pub step_tolerance: f32,
}

impl Default for PoseGraphConfig {
    fn default() -> Self {
        Self {
            iterations: 20,
            pcg_iterations: 50,
            pcg_tolerance: 1e-6,
            initial_lambda: 1e-4,
            lambda_up: 10.0,
            lambda_down: 0.1,
            max_lambda: 1e10,
            cost_tolerance: 1e-6,
            step_tolerance: 1e-6,
        }
    }
}

impl PoseGraphConfig {
    /// True when every field is in its documented range.
    pub fn is_valid(&self) -> bool {
        self.pcg_tolerance.is_finite()
            && self.pcg_tolerance >= 0.0
            && self.initial_lambda.is_finite()
            && self.initial_lambda > 0.0
            && self.lambda_up.is_finite()
            && self.lambda_up > 1.0
            && self.lambda_down > 0.0
            && self.lambda_down <= 1.0
            && self.max_lambda >= self.initial_lambda
            && !self.cost_tolerance.is_nan()
            && !self.step_tolerance.is_nan()
    }
}

/// Why [`PoseGraph::optimise`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PoseGraphStop {
    /// The cost or the step fell below its tolerance (or the cost is zero).
    Converged,
    /// [`PoseGraphConfig::iterations`] ran out first.
    IterationLimit,
    /// Steps kept being rejected until `lambda` passed [`PoseGraphConfig::max_lambda`].
    LambdaLimit,
    /// No free vertex or no edge: nothing was changed.
    NothingToOptimise,
    /// The configuration is out of range ([`PoseGraphConfig::is_valid`]): nothing was changed.
    BadConfig,
}

/// What [`PoseGraph::optimise`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PoseGraphReport {
    /// Levenberg-Marquardt iterations run (accepted and rejected steps).
    pub iterations: u32,
    /// Steps accepted.
    pub accepted: u32,
    /// Conjugate-gradient iterations over all linear solves.
    pub pcg_iterations: u32,
    /// Cost `sum r^T W r` before optimising.
    pub initial_cost: f32,
    /// Cost after optimising (never above `initial_cost`).
    pub final_cost: f32,
    /// True when the stop was [`PoseGraphStop::Converged`] or there was nothing to optimise.
    pub converged: bool,
    /// Why the optimisation stopped.
    pub stop: PoseGraphStop,
}

/// The normal-equation blocks and the conjugate-gradient vectors.
struct Scratch<const V: usize, const E: usize> {
    /// Per-vertex diagonal blocks of `J^T W J` (undamped).
    diag: [Matrix6<f32>; V],
    /// Per-vertex inverse of the damped diagonal block (the preconditioner).
    precond: [Matrix6<f32>; V],
    /// Per-edge off-diagonal block `J_from^T W J_to` (zero when either end is fixed).
    off: [Matrix6<f32>; E],
    /// The right-hand side `-J^T W r`.
    rhs: [Vector6<f32>; V],
    /// The solution (the step).
    x: [Vector6<f32>; V],
    /// Conjugate-gradient residual.
    r: [Vector6<f32>; V],
    /// Preconditioned residual.
    z: [Vector6<f32>; V],
    /// Search direction.
    p: [Vector6<f32>; V],
    /// System matrix times the search direction.
    ap: [Vector6<f32>; V],
    /// Poses before the step under test.
    backup: [Pose; V],
}

impl<const V: usize, const E: usize> Scratch<V, E> {
    const fn new() -> Self {
        Self {
            diag: [ZERO6; V],
            precond: [ZERO6; V],
            off: [ZERO6; E],
            rhs: [ZERO_VEC6; V],
            x: [ZERO_VEC6; V],
            r: [ZERO_VEC6; V],
            z: [ZERO_VEC6; V],
            p: [ZERO_VEC6; V],
            ap: [ZERO_VEC6; V],
            backup: [Pose::IDENTITY; V],
        }
    }
}

/// A pose graph of at most `V` vertices and `E` edges (see the module documentation).
pub struct PoseGraph<const V: usize, const E: usize> {
    poses: [Pose; V],
    fixed: [bool; V],
    vertex_count: usize,
    edges: [Edge; E],
    edge_count: usize,
    scratch: Scratch<V, E>,
}

impl<const V: usize, const E: usize> Default for PoseGraph<V, E> {
    fn default() -> Self {
        Self::new()
    }
}

/// The SE(3) adjoint `[[R, t^ R], [0, R]]` of a pose (tangent order `[rho, omega]`).
fn adjoint(p: &Pose) -> Matrix6<f32> {
    let r = p.rotation.matrix();
    let mut m = ZERO6;
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(hat(&p.translation) * r));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    m
}

/// `ad([rho, omega]) = [[w^, rho^], [0, w^]]`, the adjoint of the Lie algebra.
fn small_adjoint(xi: &Vector6<f32>) -> Matrix6<f32> {
    let rho = hat(&xi.fixed_rows::<3>(0).into_owned());
    let w: Matrix3<f32> = hat(&xi.fixed_rows::<3>(3).into_owned());
    let mut m = ZERO6;
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&rho);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    m
}

/// The residual of an edge.
fn edge_error(from: &Pose, to: &Pose, from_from_to: &Pose) -> Vector6<f32> {
    let e = from_from_to
        .inverse()
        .compose(&from.inverse())
        .compose(to)
        .log();
    Vector6::from_column_slice(&e)
}

/// The residual of an edge and its Jacobians with respect to right perturbations of its two
/// vertices (see the module documentation).
pub(crate) fn linearise_edge(
    from: &Pose,
    to: &Pose,
    from_from_to: &Pose,
) -> (Vector6<f32>, Matrix6<f32>, Matrix6<f32>) {
    let r = edge_error(from, to, from_from_to);
    let ad = small_adjoint(&r);
    let jinv = Matrix6::identity() + ad * 0.5 + ad * ad * (1.0 / 12.0);
    let a_from = -(jinv * adjoint(&to.inverse().compose(from)));
    (r, a_from, jinv)
}

/// The Marquardt damping of a diagonal block.
fn damping(block: &Matrix6<f32>, lambda: f32) -> Vector6<f32> {
    block
        .diagonal()
        .map(|d| lambda * d.max(MIN_DAMPING_DIAGONAL))
}

/// The sum of the dot products of two block vectors.
fn dot(a: &[Vector6<f32>], b: &[Vector6<f32>]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

impl<const V: usize, const E: usize> PoseGraph<V, E> {
    /// An empty graph.
    pub const fn new() -> Self {
        Self {
            poses: [Pose::IDENTITY; V],
            fixed: [false; V],
            vertex_count: 0,
            edges: [Edge::new(0, 0, Pose::IDENTITY, 0.0, 0.0); E],
            edge_count: 0,
            scratch: Scratch::new(),
        }
    }

    /// Removes every vertex and edge.
    pub fn clear(&mut self) {
        self.vertex_count = 0;
        self.edge_count = 0;
    }

    /// Adds a vertex at `world_from_camera`; `fixed` vertices never move (fix at least one, the
    /// gauge). Returns its index, or `None` when the graph is full, the index would not fit the
    /// `u16` of an [`Edge`], or the pose is not finite.
    pub fn add_vertex(&mut self, world_from_camera: Pose, fixed: bool) -> Option<usize> {
        let i = self.vertex_count;
        if !world_from_camera.is_finite() || u16::try_from(i).is_err() {
            return None;
        }
        *self.poses.get_mut(i)? = world_from_camera.renormalised();
        *self.fixed.get_mut(i)? = fixed;
        self.vertex_count = i + 1;
        Some(i)
    }

    /// Adds an edge. Returns false (and adds nothing) when the graph's edges are full, an index
    /// is not a vertex, both ends are the same vertex, or the measurement or a weight is not
    /// finite or a weight is negative.
    pub fn add_edge(&mut self, edge: Edge) -> bool {
        let (from, to) = (usize::from(edge.from), usize::from(edge.to));
        if from >= self.vertex_count || to >= self.vertex_count || from == to || !edge.is_valid() {
            return false;
        }
        let Some(slot) = self.edges.get_mut(self.edge_count) else {
            return false;
        };
        *slot = Edge {
            from_from_to: edge.from_from_to.renormalised(),
            ..edge
        };
        self.edge_count += 1;
        true
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertex_count
    }

    /// True when there is no vertex.
    pub fn is_empty(&self) -> bool {
        self.vertex_count == 0
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.edge_count
    }

    /// The pose (`world_from_camera`) of vertex `i`.
    pub fn vertex(&self, i: usize) -> Option<Pose> {
        self.vertices().get(i).copied()
    }

    /// The poses of all vertices, in order.
    pub fn vertices(&self) -> &[Pose] {
        self.poses.get(..self.vertex_count).unwrap_or(&[])
    }

    /// True when vertex `i` exists and is fixed.
    pub fn is_fixed(&self, i: usize) -> bool {
        i < self.vertex_count && self.fixed.get(i).copied().unwrap_or(false)
    }

    /// Moves vertex `i` to `world_from_camera` (for example to a new initial guess). Returns
    /// false when there is no such vertex or the pose is not finite.
    pub fn set_vertex(&mut self, i: usize, world_from_camera: Pose) -> bool {
        if i >= self.vertex_count || !world_from_camera.is_finite() {
            return false;
        }
        match self.poses.get_mut(i) {
            Some(p) => {
                *p = world_from_camera.renormalised();
                true
            }
            None => false,
        }
    }

    /// Edge `i`.
    pub fn edge(&self, i: usize) -> Option<Edge> {
        self.edge_slice().get(i).copied()
    }

    /// The residual `[rho, omega]` of edge `i` under the current poses.
    pub fn edge_residual(&self, i: usize) -> Option<[f32; 6]> {
        let e = self.edge_slice().get(i)?;
        let (from, to) = self.ends(e)?;
        let r = edge_error(from, to, &e.from_from_to);
        Some([r[0], r[1], r[2], r[3], r[4], r[5]])
    }

    /// The cost `sum r^T W r` over all edges under the current poses.
    pub fn cost(&self) -> f32 {
        self.edge_slice()
            .iter()
            .filter_map(|e| {
                let (from, to) = self.ends(e)?;
                let r = edge_error(from, to, &e.from_from_to);
                Some(r.component_mul(&r).dot(&e.weights()))
            })
            .sum()
    }

    fn edge_slice(&self) -> &[Edge] {
        self.edges.get(..self.edge_count).unwrap_or(&[])
    }

    /// The poses at both ends of an edge.
    fn ends(&self, e: &Edge) -> Option<(&Pose, &Pose)> {
        let v = self.vertices();
        Some((v.get(usize::from(e.from))?, v.get(usize::from(e.to))?))
    }

    /// True when vertex `i` is a variable.
    fn is_free(&self, i: usize) -> bool {
        i < self.vertex_count && !self.fixed.get(i).copied().unwrap_or(true)
    }

    /// Fills the normal-equation blocks and the right-hand side at the current poses.
    pub(crate) fn linearise(&mut self) {
        let n = self.vertex_count;
        let s = &mut self.scratch;
        for (d, g) in s.diag.iter_mut().zip(s.rhs.iter_mut()).take(n) {
            *d = ZERO6;
            *g = ZERO_VEC6;
        }
        let edges = self
            .edges
            .iter()
            .zip(s.off.iter_mut())
            .take(self.edge_count);
        for (e, off) in edges {
            *off = ZERO6;
            let (i, j) = (usize::from(e.from), usize::from(e.to));
            let (Some(ti), Some(tj)) = (self.poses.get(i), self.poses.get(j)) else {
                continue;
            };
            let (r, a_i, a_j) = linearise_edge(ti, tj, &e.from_from_to);
            let w = Matrix6::from_diagonal(&e.weights());
            let (wa_i, wa_j, wr) = (w * a_i, w * a_j, w * r);
            let free_i = i < n && !self.fixed.get(i).copied().unwrap_or(true);
            let free_j = j < n && !self.fixed.get(j).copied().unwrap_or(true);
            if free_i {
                if let (Some(d), Some(g)) = (s.diag.get_mut(i), s.rhs.get_mut(i)) {
                    *d += a_i.transpose() * wa_i;
                    *g -= a_i.transpose() * wr;
                }
            }
            if free_j {
                if let (Some(d), Some(g)) = (s.diag.get_mut(j), s.rhs.get_mut(j)) {
                    *d += a_j.transpose() * wa_j;
                    *g -= a_j.transpose() * wr;
                }
            }
            if free_i && free_j {
                *off = a_i.transpose() * wa_j;
            }
        }
    }

    /// `y = (H + lambda D) x` over the block-sparse system.
    fn multiply(&mut self, lambda: f32) {
        let n = self.vertex_count;
        let s = &mut self.scratch;
        for ((y, d), x) in s.ap.iter_mut().zip(&s.diag).zip(&s.p).take(n) {
            *y = d * x + damping(d, lambda).component_mul(x);
        }
        let edges = self.edges.iter().zip(&s.off).take(self.edge_count);
        for (e, off) in edges {
            let (i, j) = (usize::from(e.from), usize::from(e.to));
            // Blocks of fixed ends are zero, and so are their entries of `p`.
            let (Some(xi), Some(xj)) = (s.p.get(i).copied(), s.p.get(j).copied()) else {
                continue;
            };
            if let Some(yi) = s.ap.get_mut(i) {
                *yi += off * xj;
            }
            if let Some(yj) = s.ap.get_mut(j) {
                *yj += off.tr_mul(&xi);
            }
        }
    }

    /// Solves the damped normal equations into the step `scratch.x` by block-Jacobi
    /// preconditioned conjugate gradients. Returns the iterations run.
    pub(crate) fn solve(&mut self, lambda: f32, cfg: &PoseGraphConfig) -> u32 {
        let n = self.vertex_count;
        for i in 0..n {
            let free = self.is_free(i);
            let s = &mut self.scratch;
            let (Some(d), Some(m)) = (s.diag.get(i), s.precond.get_mut(i)) else {
                continue;
            };
            *m = ZERO6;
            if free {
                let damped = d + Matrix6::from_diagonal(&damping(d, lambda));
                if let Some(c) = damped.cholesky() {
                    *m = c.inverse();
                }
            }
        }
        let s = &mut self.scratch;
        let rhs = s.rhs.get(..n).unwrap_or(&[]);
        for (((x, r), b), (z, p)) in
            s.x.iter_mut()
                .zip(s.r.iter_mut())
                .zip(rhs)
                .zip(s.z.iter_mut().zip(s.p.iter_mut()))
        {
            *x = ZERO_VEC6;
            *r = *b;
            *z = ZERO_VEC6;
            *p = ZERO_VEC6;
        }
        let b_norm = ComplexField::sqrt(dot(rhs, rhs));
        if !(b_norm > 0.0) || !b_norm.is_finite() {
            return 0;
        }
        let tol = cfg.pcg_tolerance * b_norm;
        self.precondition();
        let mut rz = {
            let s = &mut self.scratch;
            for (p, z) in s.p.iter_mut().zip(&s.z).take(n) {
                *p = *z;
            }
            dot(s.r.get(..n).unwrap_or(&[]), s.z.get(..n).unwrap_or(&[]))
        };
        let mut iterations = 0;
        while iterations < cfg.pcg_iterations {
            iterations += 1;
            self.multiply(lambda);
            let s = &mut self.scratch;
            let p_ap = dot(s.p.get(..n).unwrap_or(&[]), s.ap.get(..n).unwrap_or(&[]));
            if !(p_ap > 0.0) || !p_ap.is_finite() {
                break;
            }
            let alpha = rz / p_ap;
            for (((x, r), p), ap) in
                s.x.iter_mut()
                    .zip(s.r.iter_mut())
                    .zip(&s.p)
                    .zip(&s.ap)
                    .take(n)
            {
                *x += p * alpha;
                *r -= ap * alpha;
            }
            let r = s.r.get(..n).unwrap_or(&[]);
            if !(ComplexField::sqrt(dot(r, r)) > tol) {
                break;
            }
            self.precondition();
            let s = &mut self.scratch;
            let rz_new = dot(s.r.get(..n).unwrap_or(&[]), s.z.get(..n).unwrap_or(&[]));
            if !(rz > 0.0) {
                break;
            }
            let beta = rz_new / rz;
            rz = rz_new;
            for (p, z) in s.p.iter_mut().zip(&s.z).take(n) {
                *p = z + *p * beta;
            }
        }
        iterations
    }

    /// `z = M^-1 r` with the block-Jacobi preconditioner.
    fn precondition(&mut self) {
        let n = self.vertex_count;
        let s = &mut self.scratch;
        for ((z, m), r) in s.z.iter_mut().zip(&s.precond).zip(&s.r).take(n) {
            *z = m * r;
        }
    }

    /// The step of the last [`PoseGraph::solve`] for vertex `i`.
    #[cfg(test)]
    pub(crate) fn step(&self, i: usize) -> Option<Vector6<f32>> {
        self.scratch.x.get(i).copied()
    }

    /// Applies the step `scratch.x` to the free vertices, keeping the old poses in
    /// `scratch.backup`. Returns the largest step component, or `None` (and changes nothing)
    /// when the step is not finite.
    fn apply_step(&mut self) -> Option<f32> {
        let n = self.vertex_count;
        let s = &mut self.scratch;
        let mut largest = 0.0f32;
        for x in s.x.iter().take(n) {
            if !x.iter().all(|v| v.is_finite()) {
                return None;
            }
            largest = largest.max(x.amax());
        }
        for (((pose, backup), x), fixed) in self
            .poses
            .iter_mut()
            .zip(s.backup.iter_mut())
            .zip(&s.x)
            .zip(&self.fixed)
            .take(n)
        {
            *backup = *pose;
            if !*fixed {
                let d = [x[0], x[1], x[2], x[3], x[4], x[5]];
                *pose = pose.compose(&Pose::exp(&d)).renormalised();
            }
        }
        Some(largest)
    }

    /// Restores the poses saved by [`PoseGraph::apply_step`].
    fn restore(&mut self) {
        let n = self.vertex_count;
        for (pose, backup) in self.poses.iter_mut().zip(&self.scratch.backup).take(n) {
            *pose = *backup;
        }
    }

    /// Runs Levenberg-Marquardt on the free vertices (see the module documentation). Fixed
    /// vertices never move; the cost never increases; every pose stays finite.
    pub fn optimise(&mut self, cfg: &PoseGraphConfig) -> PoseGraphReport {
        let initial_cost = self.cost();
        let mut report = PoseGraphReport {
            iterations: 0,
            accepted: 0,
            pcg_iterations: 0,
            initial_cost,
            final_cost: initial_cost,
            converged: false,
            stop: PoseGraphStop::IterationLimit,
        };
        if !cfg.is_valid() {
            report.stop = PoseGraphStop::BadConfig;
            return report;
        }
        let any_free = (0..self.vertex_count).any(|i| self.is_free(i));
        if !any_free || self.edge_count == 0 {
            report.stop = PoseGraphStop::NothingToOptimise;
            report.converged = true;
            return report;
        }
        let mut cost = initial_cost;
        let mut lambda = cfg.initial_lambda;
        self.linearise();
        while report.iterations < cfg.iterations {
            if !(cost > 0.0) {
                report.stop = PoseGraphStop::Converged;
                break;
            }
            report.iterations += 1;
            report.pcg_iterations = report
                .pcg_iterations
                .saturating_add(self.solve(lambda, cfg));
            let step = self.apply_step();
            let new_cost = if step.is_some() {
                self.cost()
            } else {
                f32::NAN
            };
            let largest = step.unwrap_or(f32::INFINITY);
            if new_cost.is_finite() && new_cost < cost {
                report.accepted += 1;
                let decrease = cost - new_cost;
                cost = new_cost;
                lambda = (lambda * cfg.lambda_down).max(f32::MIN_POSITIVE);
                if !(decrease > cfg.cost_tolerance * cost) || !(largest >= cfg.step_tolerance) {
                    report.stop = PoseGraphStop::Converged;
                    break;
                }
                self.linearise();
            } else {
                if step.is_some() {
                    self.restore();
                }
                if !(largest >= cfg.step_tolerance) {
                    report.stop = PoseGraphStop::Converged;
                    break;
                }
                lambda *= cfg.lambda_up;
                if !(lambda <= cfg.max_lambda) {
                    report.stop = PoseGraphStop::LambdaLimit;
                    break;
                }
            }
        }
        report.final_cost = cost;
        report.converged = report.stop == PoseGraphStop::Converged;
        report
    }
}

#[cfg(test)]
mod tests {
    // Index loops over the dense reference matrices read like the formulas they implement.
    #![allow(clippy::needless_range_loop)]
    use super::*;
    use crate::geometry::random::XorShift32;
    use crate::geometry::se3::exp_so3;
    use crate::optim::dense::dense_solve;
    use nalgebra::Vector3;

    fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
    }

    fn random_tangent(rng: &mut XorShift32, t: f32, r: f32) -> [f32; 6] {
        let mut xi = [0f32; 6];
        for (k, v) in xi.iter_mut().enumerate() {
            let s = if k < 3 { t } else { r };
            *v = uniform(rng, -s, s);
        }
        xi
    }

    fn boxed<const V: usize, const E: usize>() -> Box<PoseGraph<V, E>> {
        Box::new(PoseGraph::new())
    }

    /// Truth of the circle test: radius 2 m, facing along the tangent, a gentle vertical wave.
    fn circle_pose(k: usize, n: usize) -> Pose {
        let a = 2.0 * core::f32::consts::PI * k as f32 / n as f32;
        let rotation = exp_so3(&Vector3::new(0.0, 0.0, a + core::f32::consts::FRAC_PI_2));
        let translation = Vector3::new(2.0 * a.cos(), 2.0 * a.sin(), 0.2 * (3.0 * a).sin());
        Pose::new(rotation, translation)
    }

    fn max_position_error(g: &PoseGraph<64, 128>, truth: &[Pose]) -> f32 {
        truth
            .iter()
            .enumerate()
            .map(|(i, t)| (g.vertex(i).unwrap().translation - t.translation).norm())
            .fold(0.0, f32::max)
    }

    /// A circle of `N` poses with exact odometry and one exact loop edge (last to first), whose
    /// vertices start from a chain of slightly wrong odometry. Returns the graph and the truth.
    fn drifted_circle() -> (Box<PoseGraph<64, 128>>, Vec<Pose>) {
        const N: usize = 60;
        let truth: Vec<Pose> = (0..N).map(|k| circle_pose(k, N)).collect();
        let mut g = boxed::<64, 128>();
        let mut rng = XorShift32::new(11);
        let mut drifted = truth[0];
        for k in 0..N {
            assert_eq!(g.add_vertex(drifted, k == 0), Some(k));
            let odo = truth[k].inverse().compose(&truth[(k + 1) % N]);
            // A biased and noisy odometry: 0.4 degrees of yaw and 1 cm too far every step.
            let mut noise = random_tangent(&mut rng, 0.005, 0.002);
            noise[0] += 0.01;
            noise[5] += 0.007;
            drifted = drifted.compose(&odo).compose(&Pose::exp(&noise));
        }
        for k in 0..N {
            let odo = truth[k].inverse().compose(&truth[(k + 1) % N]);
            let (from, to) = (k as u16, ((k + 1) % N) as u16);
            assert!(g.add_edge(Edge::new(from, to, odo, 100.0, 1000.0)));
        }
        (g, truth)
    }

    #[test]
    fn first_step_matches_dense_solve() {
        const NV: usize = 6;
        let mut rng = XorShift32::new(5);
        let truth: Vec<Pose> = (0..NV)
            .map(|_| Pose::exp(&random_tangent(&mut rng, 2.0, 1.0)))
            .collect();
        let mut g = boxed::<8, 8>();
        for (i, t) in truth.iter().enumerate() {
            let start = t.compose(&Pose::exp(&random_tangent(&mut rng, 0.1, 0.1)));
            g.add_vertex(start, i == 0).unwrap();
        }
        let pairs = [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 4),
            (4, 5),
            (5, 0),
            (1, 4),
            (3, 0),
        ];
        for (k, &(i, j)) in pairs.iter().enumerate() {
            let z = truth[i]
                .inverse()
                .compose(&truth[j])
                .compose(&Pose::exp(&random_tangent(&mut rng, 0.05, 0.05)));
            let (tw, rw) = (1.0 + k as f32, 10.0 + 3.0 * k as f32);
            assert!(g.add_edge(Edge::new(i as u16, j as u16, z, tw, rw)));
        }
        let lambda = 1e-3;
        let cfg = PoseGraphConfig {
            pcg_iterations: 200,
            pcg_tolerance: 1e-7,
            ..PoseGraphConfig::default()
        };
        g.linearise();
        let its = g.solve(lambda, &cfg);

        // The same normal equations, dense, in f64, over the free vertices 1..NV.
        let m = 6 * (NV - 1);
        let mut h = vec![vec![0f64; m]; m];
        let mut b = vec![0f64; m];
        for e in g.edge_slice() {
            let (i, j) = (usize::from(e.from), usize::from(e.to));
            let (r, a_i, a_j) = linearise_edge(
                &g.vertex(i).unwrap(),
                &g.vertex(j).unwrap(),
                &e.from_from_to,
            );
            let w = e.weights();
            for (vi, ai) in [(i, &a_i), (j, &a_j)] {
                if vi == 0 {
                    continue;
                }
                for (vj, aj) in [(i, &a_i), (j, &a_j)] {
                    if vj == 0 {
                        continue;
                    }
                    for p in 0..6 {
                        for q in 0..6 {
                            let s: f64 = (0..6)
                                .map(|k| ai[(k, p)] as f64 * w[k] as f64 * aj[(k, q)] as f64)
                                .sum();
                            h[6 * (vi - 1) + p][6 * (vj - 1) + q] += s;
                        }
                    }
                }
                for p in 0..6 {
                    let s: f64 = (0..6)
                        .map(|k| ai[(k, p)] as f64 * w[k] as f64 * r[k] as f64)
                        .sum();
                    b[6 * (vi - 1) + p] -= s;
                }
            }
        }
        for k in 0..m {
            h[k][k] += lambda as f64 * h[k][k].max(MIN_DAMPING_DIAGONAL as f64);
        }
        let dense = dense_solve(h, b);
        let scale = dense.iter().fold(0f64, |a, v| a.max(v.abs()));
        let mut worst = 0f64;
        for v in 1..NV {
            let x = g.step(v).unwrap();
            for p in 0..6 {
                worst = worst.max((x[p] as f64 - dense[6 * (v - 1) + p]).abs());
            }
        }
        assert!(g.step(0).unwrap().iter().all(|v| *v == 0.0));
        println!(
            "first step: {its} PCG iterations, max |step| {scale:.4}, max |PCG - dense| {worst:.2e} ({:.2e} relative)",
            worst / scale
        );
        assert!(scale > 1e-2, "the step is not trivial");
        assert!(worst <= 1e-3 * scale, "{worst} vs {scale}");
    }

    #[test]
    fn jacobians_match_central_differences() {
        let mut rng = XorShift32::new(9);
        let mut worst = 0f32;
        for _ in 0..50 {
            let ti = Pose::exp(&random_tangent(&mut rng, 1.0, 1.5));
            let tj = Pose::exp(&random_tangent(&mut rng, 1.0, 1.5));
            // A measurement a moderate residual (components up to 0.3) away from agreeing.
            let z = ti
                .inverse()
                .compose(&tj)
                .compose(&Pose::exp(&random_tangent(&mut rng, 0.3, 0.3)));
            let (_, a_i, a_j) = linearise_edge(&ti, &tj, &z);
            // Large enough to average out the f32 rounding of `Pose::log` (its closed-form
            // coefficients cancel for angles of a few hundredths), small enough for the
            // truncation error `eps^2` of central differences.
            let eps = 1e-2;
            for k in 0..6 {
                let mut d = [0f32; 6];
                d[k] = eps;
                let plus = Pose::exp(&d);
                d[k] = -eps;
                let minus = Pose::exp(&d);
                let ni = (edge_error(&ti.compose(&plus), &tj, &z)
                    - edge_error(&ti.compose(&minus), &tj, &z))
                    / (2.0 * eps);
                let nj = (edge_error(&ti, &tj.compose(&plus), &z)
                    - edge_error(&ti, &tj.compose(&minus), &z))
                    / (2.0 * eps);
                worst = worst.max((ni - a_i.column(k)).amax());
                worst = worst.max((nj - a_j.column(k)).amax());
            }
        }
        println!("analytic vs numeric Jacobians: max difference {worst:.2e}");
        assert!(worst < 2e-3, "{worst}");
    }

    #[test]
    fn drifted_loop_closes() {
        let (mut g, truth) = drifted_circle();
        let n = truth.len();
        let loop_z = truth[n - 1].inverse().compose(&truth[0]);
        let before = max_position_error(&g, &truth);
        let first = g.vertex(0);
        let loop_edge = g.edge_count() - 1;
        let loop_before = g.edge_residual(loop_edge).unwrap();
        let report = g.optimise(&PoseGraphConfig::default());
        let after = max_position_error(&g, &truth);
        let r = g.edge_residual(loop_edge).unwrap();
        let loop_after = r.iter().fold(0f32, |a, v| a.max(v.abs()));
        println!(
            "60-pose loop: max position error {before:.4} m -> {after:.2e} m; loop residual {:.4} -> {loop_after:.2e}; {report:?}",
            loop_before.iter().fold(0f32, |a, v| a.max(v.abs()))
        );
        assert!(before > 0.3, "the drift is large ({before})");
        assert!(after < 0.25 * before, "{after} vs {before}");
        assert!(after < 0.01, "{after}");
        assert!(loop_after < 1e-3, "{r:?}");
        assert!(report.final_cost <= report.initial_cost);
        assert!(report.converged, "{report:?}");
        assert_eq!(g.vertex(0), first);
        let stored = g.edge(loop_edge).unwrap().from_from_to;
        assert_eq!(stored.translation, loop_z.translation);
    }

    #[test]
    fn wrong_low_weight_edge_does_not_wreck() {
        let (mut g, truth) = drifted_circle();
        // A false loop closure: vertices 10 and 40 measured 1 m and 0.5 rad away from the truth,
        // at a hundredth of the odometry's weight.
        let wrong = truth[10]
            .inverse()
            .compose(&truth[40])
            .compose(&Pose::exp(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.5]));
        assert!(g.add_edge(Edge::new(10, 40, wrong, 1.0, 10.0)));
        let report = g.optimise(&PoseGraphConfig::default());
        let low = max_position_error(&g, &truth);
        // The same edge at the odometry's weight, to show that the weight is what bounds it.
        let (mut h, _) = drifted_circle();
        assert!(h.add_edge(Edge::new(10, 40, wrong, 100.0, 1000.0)));
        h.optimise(&PoseGraphConfig::default());
        let full = max_position_error(&h, &truth);
        println!("wrong edge: max position error {low:.4} m at weight 1/100, {full:.4} m at full weight; {report:?}");
        assert!(g.vertices().iter().all(|p| p.is_finite()));
        assert!(report.final_cost < report.initial_cost);
        // Under a fifth of the false edge's 1 m, and well under what the same edge does at the
        // odometry's weight.
        assert!(low < 0.2, "{low}");
        assert!(low < 0.5 * full, "{low} vs {full}");
    }

    #[test]
    fn bad_input_is_refused() {
        let mut g = boxed::<4, 4>();
        let cfg = PoseGraphConfig::default();
        // Empty graph.
        assert!(g.is_empty());
        let r = g.optimise(&cfg);
        assert_eq!(r.stop, PoseGraphStop::NothingToOptimise);
        assert_eq!((r.initial_cost, r.final_cost), (0.0, 0.0));
        assert_eq!(g.vertex(0), None);
        assert_eq!(g.edge_residual(0), None);
        // Edges need existing, distinct vertices.
        let z = Pose::exp(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.1]);
        assert!(!g.add_edge(Edge::new(0, 1, z, 1.0, 1.0)));
        let a = g.add_vertex(Pose::IDENTITY, true).unwrap();
        let b = g.add_vertex(Pose::IDENTITY, false).unwrap();
        assert_eq!((a, b), (0, 1));
        assert!(!g.add_edge(Edge::new(0, 2, z, 1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(7, 1, z, 1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(1, 1, z, 1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(0, 1, z, -1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(0, 1, z, 1.0, f32::INFINITY)));
        // Non-finite measurements and poses.
        let mut nan = z;
        nan.translation.x = f32::NAN;
        assert!(!g.add_edge(Edge::new(0, 1, nan, 1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(0, 1, z, f32::NAN, 1.0)));
        assert_eq!(g.add_vertex(nan, false), None);
        assert!(!g.set_vertex(1, nan));
        assert!(!g.set_vertex(5, Pose::IDENTITY));
        assert_eq!(g.edge_count(), 0);
        // Full: vertices and edges.
        assert!(g.add_edge(Edge::new(0, 1, z, 1.0, 1.0)));
        assert!(g.add_edge(Edge::new(1, 0, z.inverse(), 1.0, 1.0)));
        g.add_vertex(Pose::IDENTITY, false).unwrap();
        g.add_vertex(Pose::IDENTITY, false).unwrap();
        assert_eq!(g.add_vertex(Pose::IDENTITY, false), None);
        assert!(g.add_edge(Edge::new(2, 3, z, 1.0, 1.0)));
        assert!(g.add_edge(Edge::new(1, 2, z, 1.0, 1.0)));
        assert!(!g.add_edge(Edge::new(0, 3, z, 1.0, 1.0)));
        assert_eq!((g.len(), g.edge_count()), (4, 4));
        // A bad configuration changes nothing.
        let bad = PoseGraphConfig {
            initial_lambda: f32::NAN,
            ..cfg
        };
        assert_eq!(g.optimise(&bad).stop, PoseGraphStop::BadConfig);
        assert_eq!(g.vertex(1), Some(Pose::IDENTITY));
        // It solves, and stays finite.
        let r = g.optimise(&cfg);
        assert!(r.converged, "{r:?}");
        assert!(r.final_cost < 1e-6 * r.initial_cost, "{r:?}");
        let p1 = g.vertex(1).unwrap();
        assert!((p1.translation - z.translation).norm() < 1e-4);
        assert!(g.vertices().iter().all(|p| p.is_finite()));
        // All vertices fixed: nothing moves.
        let mut f = boxed::<4, 4>();
        f.add_vertex(Pose::IDENTITY, true).unwrap();
        f.add_vertex(Pose::IDENTITY, true).unwrap();
        assert!(f.add_edge(Edge::new(0, 1, z, 1.0, 1.0)));
        let r = f.optimise(&cfg);
        assert_eq!(r.stop, PoseGraphStop::NothingToOptimise);
        assert!(r.initial_cost > 0.0 && r.final_cost == r.initial_cost);
        assert_eq!(f.vertex(1), Some(Pose::IDENTITY));
        assert!(f.is_fixed(1) && !f.is_fixed(9));
        // Huge but finite values: no panic, poses stay finite.
        let mut h = boxed::<4, 4>();
        h.add_vertex(Pose::IDENTITY, true).unwrap();
        h.add_vertex(Pose::IDENTITY, false).unwrap();
        let far = Pose::new(z.rotation, Vector3::new(3e37, -3e37, 1e30));
        assert!(h.add_edge(Edge::new(0, 1, far, 1e30, 1e30)));
        let r = h.optimise(&cfg);
        assert!(h.vertices().iter().all(|p| p.is_finite()), "{r:?}");
        // A vertex without edges stays where it is.
        let mut k = boxed::<4, 4>();
        k.add_vertex(Pose::IDENTITY, true).unwrap();
        k.add_vertex(Pose::IDENTITY, false).unwrap();
        k.add_vertex(z, false).unwrap();
        assert!(k.add_edge(Edge::new(0, 1, z, 1.0, 1.0)));
        assert!(k.optimise(&cfg).converged);
        assert_eq!(k.vertex(2), Some(z.renormalised()));
        g.clear();
        assert!(g.is_empty() && g.edge_count() == 0);
    }

    #[test]
    fn large_drifted_loop_with_chords() {
        // 256 poses on the circle, exact odometry and exact chords every 16 poses across the
        // circle, starting from drifted odometry: the full capacity of `PoseGraph<256, 1024>`.
        const N: usize = 256;
        let truth: Vec<Pose> = (0..N).map(|k| circle_pose(k, N)).collect();
        let mut g = boxed::<256, 1024>();
        let mut rng = XorShift32::new(3);
        let mut drifted = truth[0];
        for k in 0..N {
            g.add_vertex(drifted, k == 0).unwrap();
            let odo = truth[k].inverse().compose(&truth[(k + 1) % N]);
            let mut noise = random_tangent(&mut rng, 0.002, 0.001);
            noise[5] += 0.002;
            drifted = drifted.compose(&odo).compose(&Pose::exp(&noise));
        }
        for k in 0..N {
            let j = (k + 1) % N;
            let odo = truth[k].inverse().compose(&truth[j]);
            assert!(g.add_edge(Edge::new(k as u16, j as u16, odo, 100.0, 1000.0)));
            if k % 16 == 0 {
                let j = (k + N / 2) % N;
                let z = truth[k].inverse().compose(&truth[j]);
                assert!(g.add_edge(Edge::new(k as u16, j as u16, z, 100.0, 1000.0)));
            }
        }
        let err = |g: &PoseGraph<256, 1024>| {
            (0..N)
                .map(|i| (g.vertex(i).unwrap().translation - truth[i].translation).norm())
                .fold(0f32, f32::max)
        };
        let before = err(&g);
        let start = std::time::Instant::now();
        let report = g.optimise(&PoseGraphConfig::default());
        let took = start.elapsed();
        let after = err(&g);
        println!(
            "256-pose loop, {} edges: max position error {before:.4} m -> {after:.2e} m in {took:?}; {report:?}",
            g.edge_count()
        );
        assert!(before > 0.3, "{before}");
        assert!(after < 0.05 * before, "{after} vs {before}");
        assert!(g.vertices().iter().all(|p| p.is_finite()));
    }

    #[test]
    fn sizes() {
        println!(
            "size_of PoseGraph<64, 256> = {}, PoseGraph<256, 1024> = {}",
            core::mem::size_of::<PoseGraph<64, 256>>(),
            core::mem::size_of::<PoseGraph<256, 1024>>()
        );
    }
}
