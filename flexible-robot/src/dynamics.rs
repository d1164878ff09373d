//! Rigid-body dynamics of a serial DH chain, Pinocchio-style: free functions over a
//! [`Robot`] (constants) and a [`Workspace`] (every buffer they write).
//!
//! They give the terms of the link equation (1) of the paper,
//! `D(q) q'' + C(q,q') q' + g(q) = τ`, with τ = K (r θm − q) in the plant (docs/MODEL.md §1):
//!
//! * [`rnea`]: inverse dynamics τ = D q'' + C q' + g (recursive Newton–Euler);
//! * [`crba`]: D(q) (composite rigid-body algorithm); rotor inertia is NOT in D (docs/MODEL.md §1);
//! * [`nonlinear_effects`] = C q' + g, [`coriolis_vector`] = C q', [`gravity_vector`] = g;
//! * [`forward_dynamics`]: q'' = D⁻¹(τ − C q' − g) by Cholesky in the workspace;
//! * [`rnea_tangent`], [`rnea_derivatives`], [`RneaDerivatives`]: ∂τ/∂q and ∂τ/∂q' of the RNEA,
//!   analytically (forward-mode differentiation of its recursion, `dynamics/derivatives.rs`).
//!
//! Conventions (docs/MODEL.md §1): standard DH `A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`; joint i moves
//! link i about/along z_{i−1}; link i's centre of mass and inertia (about the centre of mass)
//! are given in frame i; gravity is a vector in frame 0. Nothing here allocates.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::Robot;
use crate::description::JointKind;
use crate::robot::Link;

mod derivatives;
pub use derivatives::{RneaDerivatives, rnea_derivatives, rnea_tangent};

/// Link-frame kinematics of joint/link i at the current q (written by [`update_kinematics`]).
#[derive(Debug, Clone, Copy)]
struct Frame {
    /// cos θ_i, sin θ_i, cos α_i, sin α_i of R_i = Rz(θ_i) Rx(α_i), the orientation of frame
    /// i in frame i−1 (applied as two plane rotations, never as a 3 × 3 product).
    ct: f64,
    st: f64,
    ca: f64,
    sa: f64,
    /// α_i = 0 exactly (`Link::plain`): R_i = Rz(θ_i), the Rx(α) halves are skipped.
    plain: bool,
    /// Joint i is revolute (else prismatic).
    revolute: bool,
    /// p*_i: O_{i−1} → O_i, in frame i.
    pstar: Vector3<f64>,
    /// O_{i−1} → O_i in frame i−1: R_i p*_i = (a cos θ, a sin θ, d).
    offset: Vector3<f64>,
}

impl Frame {
    /// R_i as a matrix.
    fn rot(&self) -> Matrix3<f64> {
        let (ct, st, ca, sa) = (self.ct, self.st, self.ca, self.sa);
        #[rustfmt::skip]
        let r = Matrix3::new(
            ct, -st * ca, st * sa,
            st, ct * ca, -ct * sa,
            0.0, sa, ca,
        );
        r
    }

    /// R_i v: a vector of frame i in frame i−1 (Rx(α), then Rz(θ)).
    #[inline(always)]
    fn in_parent(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (y, z) = if self.plain {
            (v.y, v.z)
        } else {
            (self.ca * v.y - self.sa * v.z, self.sa * v.y + self.ca * v.z)
        };
        Vector3::new(self.ct * v.x - self.st * y, self.st * v.x + self.ct * y, z)
    }

    /// R_iᵀ v: a vector of frame i−1 in frame i (Rz(−θ), then Rx(−α)).
    #[inline(always)]
    fn in_child(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (x, y) = (self.ct * v.x + self.st * v.y, self.ct * v.y - self.st * v.x);
        if self.plain {
            return Vector3::new(x, y, v.z);
        }
        Vector3::new(x, self.ca * y + self.sa * v.z, self.ca * v.z - self.sa * y)
    }

    /// zᵀ v with z = (0, sin α_i, cos α_i) the joint axis in frame i (e_z for α_i = 0).
    #[inline(always)]
    fn along_axis(&self, v: &Vector3<f64>) -> f64 {
        if self.plain {
            v.z
        } else {
            v.y * self.sa + v.z * self.ca
        }
    }

    /// v × z with z the joint axis (as in [`along_axis`](Self::along_axis)).
    #[inline(always)]
    fn cross_axis(&self, v: &Vector3<f64>) -> Vector3<f64> {
        if self.plain {
            Vector3::new(v.y, -v.x, 0.0)
        } else {
            Vector3::new(
                v.y * self.ca - v.z * self.sa,
                -(v.x * self.ca),
                v.x * self.sa,
            )
        }
    }

    /// R_i S R_iᵀ of a symmetric S: two plane rotations of its six entries.
    #[inline(always)]
    fn rotate_to_parent(&self, s: &Symmetric3) -> Symmetric3 {
        let Symmetric3 {
            xx,
            yy,
            zz,
            xy,
            xz,
            yz,
        } = *s;
        // Rx(α) S Rx(α)ᵀ (nothing to do for α = 0).
        let (xy, xz, yy, zz, yz) = if self.plain {
            (xy, xz, yy, zz, yz)
        } else {
            let (c, sn) = (self.ca, self.sa);
            let (cc, ss, cs) = (c * c, sn * sn, c * sn);
            let (xy, xz) = (c * xy - sn * xz, sn * xy + c * xz);
            let (yy, zz, yz) = (
                cc * yy - 2.0 * cs * yz + ss * zz,
                ss * yy + 2.0 * cs * yz + cc * zz,
                cs * (yy - zz) + (cc - ss) * yz,
            );
            (xy, xz, yy, zz, yz)
        };
        // Rz(θ) (·) Rz(θ)ᵀ.
        let (c, sn) = (self.ct, self.st);
        let (cc, ss, cs) = (c * c, sn * sn, c * sn);
        let (xz, yz) = (c * xz - sn * yz, sn * xz + c * yz);
        let (xx, yy, xy) = (
            cc * xx - 2.0 * cs * xy + ss * yy,
            ss * xx + 2.0 * cs * xy + cc * yy,
            cs * (xx - yy) + (cc - ss) * xy,
        );
        Symmetric3 {
            xx,
            yy,
            zz,
            xy,
            xz,
            yz,
        }
    }
}

/// A symmetric 3 × 3 matrix (an inertia tensor) by its six entries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Symmetric3 {
    pub(crate) xx: f64,
    pub(crate) yy: f64,
    pub(crate) zz: f64,
    pub(crate) xy: f64,
    pub(crate) xz: f64,
    pub(crate) yz: f64,
}

impl Symmetric3 {
    /// The upper triangle of `m` (assumed symmetric).
    pub(crate) fn from_matrix(m: &Matrix3<f64>) -> Self {
        Self {
            xx: m[(0, 0)],
            yy: m[(1, 1)],
            zz: m[(2, 2)],
            xy: m[(0, 1)],
            xz: m[(0, 2)],
            yz: m[(1, 2)],
        }
    }

    const ZERO: Self = Self {
        xx: 0.0,
        yy: 0.0,
        zz: 0.0,
        xy: 0.0,
        xz: 0.0,
        yz: 0.0,
    };

    #[inline(always)]
    fn mul(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }
}

/// Composite body of links i..n about O_i, frame i (CRBA).
#[derive(Debug, Clone, Copy)]
struct Composite {
    mass: f64,
    /// First moment Σ m r_c about O_i.
    first_moment: Vector3<f64>,
    /// Rotational inertia about O_i.
    inertia: Symmetric3,
}

/// Every buffer the algorithms write (Pinocchio's "data"). Build one per robot with
/// [`Workspace::new`] or [`Robot::workspace`]; it is reused without allocation.
///
/// Its contents are scratch: every algorithm overwrites what it reads, so a workspace never
/// carries information from one call to the next (which keeps restored simulations
/// bit-identical).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) n: usize,
    frames: Vec<Frame>,
    /// Net force m a_c on link i and net moment about O_i (frame i), from the forward pass.
    link_wrench: Vec<(Vector3<f64>, Vector3<f64>)>,
    composite: Vec<Composite>,
    /// Joint forces from [`rnea`] and friends.
    pub(crate) tau: DVector<f64>,
    /// D(q) from [`crba`].
    pub(crate) mass_matrix: DMatrix<f64>,
    /// Cholesky factor L of D, row-major lower triangle (n × n, upper part unused).
    chol: Vec<f64>,
    /// q'' from [`forward_dynamics`].
    pub(crate) ddq: DVector<f64>,
}

impl Workspace {
    /// Allocates the buffers for `robot`.
    pub fn new(robot: &Robot) -> Self {
        let n = robot.joint_count();
        let frame = Frame {
            ct: 1.0,
            st: 0.0,
            ca: 1.0,
            sa: 0.0,
            plain: true,
            revolute: true,
            pstar: Vector3::zeros(),
            offset: Vector3::zeros(),
        };
        let composite = Composite {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            inertia: Symmetric3::ZERO,
        };
        Self {
            n,
            frames: vec![frame; n],
            link_wrench: vec![(Vector3::zeros(), Vector3::zeros()); n],
            composite: vec![composite; n],
            tau: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            chol: vec![0.0; n * n],
            ddq: DVector::zeros(n),
        }
    }

    /// Number of joints this workspace is sized for.
    pub fn joint_count(&self) -> usize {
        self.n
    }

    /// The last D(q) computed by [`crba`] (or by the plant).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass_matrix
    }
}

/// Link-frame kinematics at q: R_i = Rz(θ_i) Rx(α_i), p*_i = (a_i, d_i sin α_i, d_i cos α_i)
/// and the motion subspaces S_i. sin/cos from `libm` (the same bits on every platform).
pub(crate) fn update_kinematics(robot: &Robot, ws: &mut Workspace, q: &[f64]) {
    debug_assert_eq!(q.len(), ws.n);
    for ((link, frame), &qi) in robot.links.iter().zip(ws.frames.iter_mut()).zip(q) {
        (frame.ca, frame.sa, frame.plain) = (link.cos_alpha, link.sin_alpha, link.plain);
        frame.revolute = link.kind == JointKind::Revolute;
        match link.kind {
            // Rotation about the axis through O_{i−1}: the velocity of O_i is z × p*_i
            // (p*_i and z × p*_i are constants of the link).
            JointKind::Revolute => {
                let (st, ct) = libm::sincos(qi + link.theta);
                (frame.ct, frame.st) = (ct, st);
                frame.pstar = link.pstar;
                frame.offset = Vector3::new(link.a * ct, link.a * st, link.d);
            }
            JointKind::Prismatic => {
                let (st, ct, d) = (link.sin_theta, link.cos_theta, qi + link.d);
                let (sa, ca) = (link.sin_alpha, link.cos_alpha);
                (frame.ct, frame.st) = (ct, st);
                frame.pstar = Vector3::new(link.a, d * sa, d * ca);
                frame.offset = Vector3::new(link.a * ct, link.a * st, d);
            }
        }
    }
}

/// Recursive Newton–Euler on the kinematics already in `ws`; writes `ws.tau`.
/// `ddq = None` means q'' = 0; `with_gravity` adds g(q) (base accelerated by −gravity).
fn rnea_from_kinematics(
    robot: &Robot,
    ws: &mut Workspace,
    dq: Option<&[f64]>,
    ddq: Option<&[f64]>,
    with_gravity: bool,
) {
    match ws.n {
        4 => rnea_sized(robot, ws, dq, ddq, with_gravity, 4),
        6 => rnea_sized(robot, ws, dq, ddq, with_gravity, 6),
        12 => rnea_sized(robot, ws, dq, ddq, with_gravity, 12),
        n => rnea_sized(robot, ws, dq, ddq, with_gravity, n),
    }
}

#[inline(always)]
fn rnea_sized(
    robot: &Robot,
    ws: &mut Workspace,
    dq: Option<&[f64]>,
    ddq: Option<&[f64]>,
    with_gravity: bool,
    n: usize,
) {
    // Slices of the length n (a constant for the shipped sizes): no bounds checks below.
    let links = &robot.links[..n];
    let frames = &ws.frames[..n];
    let link_wrench = &mut ws.link_wrench[..n];
    let tau = &mut ws.tau.as_mut_slice()[..n];
    let dq = dq.map(|v| &v[..n]);
    let ddq = ddq.map(|v| &v[..n]);
    let mut w = Vector3::zeros();
    let mut dw = Vector3::zeros();
    // Gravity enters as an upward acceleration of the base (Luh–Walker–Paul).
    let mut acc = if with_gravity {
        -robot.gravity
    } else {
        Vector3::zeros()
    };
    // Forward recursion: velocities and accelerations of each link (frame i, O_i), and the
    // link's net force m a_c and net moment about O_i:
    // f = m a + dω × h + ω × (ω × h), n = I_O dω + ω × (I_O ω) + h × a (h = m r_c).
    // The joint axis z = (0, sin α, cos α) has no x component, and for α = 0 it is e_z: the
    // products by its 0 and 1 entries are left out (the same numbers).
    for i in 0..n {
        let (link, frame) = (&links[i], &frames[i]);
        let (za, zb) = (link.axis.y, link.axis.z);
        let ps = frame.pstar;
        let qd = dq.map_or(0.0, |v| v[i]);
        let w_par = frame.in_child(&w);
        let mut dw_par = frame.in_child(&dw);
        let mut a_par = frame.in_child(&acc);
        match link.kind {
            JointKind::Revolute => {
                // ω = ω_par + z q', dω = dω_par + z q'' + (ω_par × z) q'.
                if let Some(ddq) = ddq {
                    dw_par += link.axis * ddq[i];
                }
                if frame.plain {
                    w = Vector3::new(w_par.x, w_par.y, w_par.z + qd);
                    dw = Vector3::new(dw_par.x + w_par.y * qd, dw_par.y + -w_par.x * qd, dw_par.z);
                } else {
                    w = Vector3::new(w_par.x, w_par.y + za * qd, w_par.z + zb * qd);
                    dw = Vector3::new(
                        dw_par.x + (w_par.y * zb - w_par.z * za) * qd,
                        dw_par.y + -(w_par.x * zb) * qd,
                        dw_par.z + (w_par.x * za) * qd,
                    );
                }
                acc = a_par + dw.cross(&ps) + w.cross(&w.cross(&ps));
            }
            JointKind::Prismatic => {
                w = w_par;
                dw = dw_par;
                if let Some(ddq) = ddq {
                    a_par += link.axis * ddq[i];
                }
                // a = a_par + z q'' + 2 (ω × z) q' + dω × p* + ω × (ω × p*).
                acc = a_par
                    + frame.cross_axis(&w) * (2.0 * qd)
                    + dw.cross(&ps)
                    + w.cross(&w.cross(&ps));
            }
        }
        let h = link.first_moment;
        let force = acc * link.mass + dw.cross(&h) + w.cross(&w.cross(&h));
        let inertia = &link.inertia_origin;
        let moment = inertia.mul(&dw) + w.cross(&inertia.mul(&w)) + h.cross(&acc);
        link_wrench[i] = (force, moment);
    }
    // Backward recursion: force f_i and moment n_i (about O_{i−1}) that link i−1 exerts on
    // link i, frame i; the joint force is their component along the joint axis.
    let mut f = Vector3::zeros();
    let mut m = Vector3::zeros();
    for i in (0..n).rev() {
        let link = &links[i];
        let frame = &frames[i];
        let (force, moment) = link_wrench[i];
        if i + 1 < n {
            let child = &frames[i + 1];
            f = child.in_parent(&f);
            m = child.in_parent(&m);
        }
        f += force;
        m += frame.pstar.cross(&f) + moment;
        let along = match link.kind {
            JointKind::Revolute => m,
            JointKind::Prismatic => f,
        };
        tau[i] = frame.along_axis(&along);
    }
}

/// Composite rigid-body algorithm on the kinematics already in `ws`; writes `ws.mass_matrix`.
fn crba_from_kinematics(robot: &Robot, ws: &mut Workspace) {
    match ws.n {
        4 => crba_sized(robot, ws, 4),
        6 => crba_sized(robot, ws, 6),
        12 => crba_sized(robot, ws, 12),
        n => crba_sized(robot, ws, n),
    }
}

#[inline(always)]
fn crba_sized(robot: &Robot, ws: &mut Workspace, n: usize) {
    // Composite inertia of links i..n about O_i in frame i, tip to base.
    let links = &robot.links[..n];
    for i in (0..n).rev() {
        let link = &links[i];
        let mut c = Composite {
            mass: link.mass,
            first_moment: link.first_moment,
            inertia: link.inertia_origin,
        };
        if i + 1 < n {
            let frame = &ws.frames[..n][i + 1];
            let child = &ws.composite[..n][i + 1];
            let (p, mc) = (frame.offset, child.mass);
            let rh = frame.in_parent(&child.first_moment);
            c.mass += mc;
            c.first_moment += rh + p * mc;
            // Parallel-axis shift of a rotated inertia about a new origin:
            // Ī_A = R Ī_B Rᵀ − m [p]×² − [p]×[u]× − [u]×[p]× with u = R h, i.e. (using
            // [a]×[b]× = b aᵀ − (a·b) I)
            // Ī_A = R Ī_B Rᵀ + (m |p|² + 2 p·u) I − m p pᵀ − u pᵀ − p uᵀ.
            let w = p * mc + rh; // m p + u
            let diagonal = mc * p.norm_squared() + 2.0 * p.dot(&rh);
            let r = frame.rotate_to_parent(&child.inertia);
            // −(w pᵀ + p uᵀ) is symmetric: w pᵀ + p uᵀ = m p pᵀ + u pᵀ + p uᵀ.
            let off = |a: usize, b: usize| -(w[a] * p[b] + p[a] * rh[b]);
            let ci = &mut c.inertia;
            ci.xx += r.xx + diagonal + off(0, 0);
            ci.yy += r.yy + diagonal + off(1, 1);
            ci.zz += r.zz + diagonal + off(2, 2);
            ci.xy += r.xy + off(0, 1);
            ci.xz += r.xz + off(0, 2);
            ci.yz += r.yz + off(1, 2);
        }
        ws.composite[..n][i] = c;
    }
    // Column i: spatial force F = I_c S_i carried to each ancestor j, D_ji = S_jᵀ F. S_i is
    // (z, z × p*_i) for a revolute joint, (0, z) for a prismatic one: the products by the
    // zero angular part and by the 0 and 1 entries of z are left out (the same numbers).
    let (frames, composite) = (&ws.frames[..n], &ws.composite[..n]);
    let d = &mut ws.mass_matrix.as_mut_slice()[..n * n];
    let subspace_dot = |link: &Link, frame: &Frame, torque: &Vector3<f64>, force: &Vector3<f64>| {
        if frame.revolute {
            frame.along_axis(torque) + link.s_v.dot(force)
        } else {
            frame.along_axis(force)
        }
    };
    for i in 0..n {
        let (link, frame) = (&links[i], &frames[i]);
        let c = &composite[i];
        let h = c.first_moment;
        let (mut torque, mut force) = if frame.revolute {
            let s_v = link.s_v;
            let i_z = if frame.plain {
                Vector3::new(c.inertia.xz, c.inertia.yz, c.inertia.zz)
            } else {
                c.inertia.mul(&link.axis)
            };
            (i_z + h.cross(&s_v), s_v * c.mass - frame.cross_axis(&h))
        } else {
            (h.cross(&link.axis), link.axis * c.mass)
        };
        d[i * n + i] = subspace_dot(link, frame, &torque, &force);
        for j in (0..i).rev() {
            let child = &frames[j + 1];
            force = child.in_parent(&force);
            torque = child.in_parent(&torque) + child.offset.cross(&force);
            let dji = subspace_dot(&links[j], &frames[j], &torque, &force);
            d[i * n + j] = dji;
            d[j * n + i] = dji;
        }
    }
}

/// In-place Cholesky D = L Lᵀ into `ws.chol`; Err(pivot index) if D is not positive definite.
fn cholesky_factor(ws: &mut Workspace) -> Result<(), usize> {
    // D is symmetric: its column-major storage read row-major is D itself.
    let (a, l) = (ws.mass_matrix.as_slice(), &mut ws.chol[..]);
    match ws.n {
        4 => cholesky_factor_sized(a, l, 4),
        6 => cholesky_factor_sized(a, l, 6),
        12 => cholesky_factor_sized(a, l, 12),
        n => cholesky_factor_sized(a, l, n),
    }
}

#[inline(always)]
fn cholesky_factor_sized(a: &[f64], l: &mut [f64], n: usize) -> Result<(), usize> {
    let (a, l) = (&a[..n * n], &mut l[..n * n]);
    for j in 0..n {
        let (done, rest) = l.split_at_mut(j * n);
        let row_j = &mut rest[..n];
        // Row j of L: L_jk = (D_jk − Σ_{m<k} L_jm L_km) / L_kk for k < j, then the pivot.
        for k in 0..j {
            let row_k = &done[k * n..k * n + k + 1];
            let s = subtract_products(a[j * n + k], &row_j[..k], &row_k[..k]);
            row_j[k] = s / row_k[k];
        }
        let s = subtract_products(a[j * n + j], &row_j[..j], &row_j[..j]);
        if s.is_nan() || s <= 0.0 {
            return Err(j);
        }
        row_j[j] = libm::sqrt(s);
    }
    Ok(())
}

/// Solves L Lᵀ x = b in place (`x` holds b on entry; L row-major, n × n).
fn cholesky_solve(chol: &[f64], x: &mut [f64]) {
    // The shipped robots' sizes get a copy with the size known to the compiler.
    match x.len() {
        4 => cholesky_solve_sized(chol, x, 4),
        6 => cholesky_solve_sized(chol, x, 6),
        12 => cholesky_solve_sized(chol, x, 12),
        n => cholesky_solve_sized(chol, x, n),
    }
}

/// s − Σ_m a_m b_m, in the order m = 0, 1, … (iterators: no bounds checks in the loop).
#[inline(always)]
fn subtract_products(s: f64, a: &[f64], b: &[f64]) -> f64 {
    let mut s = s;
    for (x, y) in a.iter().zip(b) {
        s -= x * y;
    }
    s
}

#[inline(always)]
fn cholesky_solve_sized(chol: &[f64], x: &mut [f64], n: usize) {
    let (chol, x) = (&chol[..n * n], &mut x[..n]);
    forward_substitution(chol, x, 0, n);
    back_substitution(chol, x, n);
}

/// L y = b in place for L row-major n × n, when b_i = 0 for i < `first` (then y_i = 0 there,
/// exactly what the full substitution gives, +0, so the rows and sums start at `first`).
#[inline(always)]
fn forward_substitution(chol: &[f64], x: &mut [f64], first: usize, n: usize) {
    let (chol, x) = (&chol[..n * n], &mut x[..n]);
    for i in first..n {
        let row = &chol[i * n..i * n + i + 1];
        let mut s = x[i];
        for k in first..i {
            s -= row[k] * x[k];
        }
        x[i] = s / row[i];
    }
}

/// Lᵀ x = y in place (L row-major n × n: column i of L is row i of Lᵀ).
#[inline(always)]
fn back_substitution(chol: &[f64], x: &mut [f64], n: usize) {
    let (chol, x) = (&chol[..n * n], &mut x[..n]);
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= chol[k * n + i] * x[k];
        }
        x[i] = s / chol[i * n + i];
    }
}

/// Inverse dynamics τ = D(q) q'' + C(q,q') q' + g(q) (left side of eq. (1)), by recursive
/// Newton–Euler. Returns `ws`'s τ buffer.
pub fn rnea<'a>(
    robot: &Robot,
    ws: &'a mut Workspace,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> &'a DVector<f64> {
    update_kinematics(robot, ws, q);
    rnea_from_kinematics(robot, ws, Some(dq), Some(ddq), true);
    &ws.tau
}

/// The link inertia matrix D(q) of eq. (1) (composite rigid-body algorithm). Rotor inertia
/// is not included (docs/MODEL.md §1).
pub fn crba<'a>(robot: &Robot, ws: &'a mut Workspace, q: &[f64]) -> &'a DMatrix<f64> {
    update_kinematics(robot, ws, q);
    crba_from_kinematics(robot, ws);
    &ws.mass_matrix
}

/// C(q,q') q' + g(q), the nonlinear effects of eq. (1) (RNEA with q'' = 0).
pub fn nonlinear_effects<'a>(
    robot: &Robot,
    ws: &'a mut Workspace,
    q: &[f64],
    dq: &[f64],
) -> &'a DVector<f64> {
    update_kinematics(robot, ws, q);
    rnea_from_kinematics(robot, ws, Some(dq), None, true);
    &ws.tau
}

/// The full Coriolis/centrifugal vector C(q,q') q' of eq. (1) (RNEA, no gravity, q'' = 0).
pub fn coriolis_vector<'a>(
    robot: &Robot,
    ws: &'a mut Workspace,
    q: &[f64],
    dq: &[f64],
) -> &'a DVector<f64> {
    update_kinematics(robot, ws, q);
    rnea_from_kinematics(robot, ws, Some(dq), None, false);
    &ws.tau
}

/// The gravity vector g(q) of eq. (1) (RNEA at rest). For the SCARA, g_3 = −(m3 + m4)·9.81 N.
pub fn gravity_vector<'a>(robot: &Robot, ws: &'a mut Workspace, q: &[f64]) -> &'a DVector<f64> {
    update_kinematics(robot, ws, q);
    rnea_from_kinematics(robot, ws, None, None, true);
    &ws.tau
}

/// Forward dynamics of the rigid chain: q'' = D(q)⁻¹ (τ − C(q,q') q' − g(q)), eq. (1) solved
/// for q'' (the second block row of f(x) in eq. (6)). D is factored by Cholesky in `ws`.
///
/// Errors with the 0-based failing pivot if D(q) is not positive definite.
pub fn forward_dynamics<'a>(
    robot: &Robot,
    ws: &'a mut Workspace,
    q: &[f64],
    dq: &[f64],
    tau: &[f64],
) -> Result<&'a DVector<f64>, usize> {
    update_kinematics(robot, ws, q);
    forward_dynamics_from_kinematics(robot, ws, dq, tau)?;
    Ok(&ws.ddq)
}

/// As [`forward_dynamics`], on the kinematics already in `ws`; result in `ws.ddq`.
pub(crate) fn forward_dynamics_from_kinematics(
    robot: &Robot,
    ws: &mut Workspace,
    dq: &[f64],
    tau: &[f64],
) -> Result<(), usize> {
    rnea_from_kinematics(robot, ws, Some(dq), None, true);
    crba_from_kinematics(robot, ws);
    subtract_bias(ws, tau);
    cholesky_factor(ws)?;
    cholesky_solve(&ws.chol, ws.ddq.as_mut_slice());
    Ok(())
}

/// D(q) and its Cholesky factor in `ws` (kinematics, CRBA, factorisation; no RNEA): the
/// factor later solves of [`forward_dynamics_with_factor`] use.
///
/// Errors with the 0-based failing pivot if D(q) is not positive definite.
pub(crate) fn factor_mass_matrix(
    robot: &Robot,
    ws: &mut Workspace,
    q: &[f64],
) -> Result<(), usize> {
    update_kinematics(robot, ws, q);
    crba_from_kinematics(robot, ws);
    cholesky_factor(ws)
}

/// ws.ddq = τ − ws.tau (the right-hand side D q'' = τ − C q' − g of eq. (1)).
fn subtract_bias(ws: &mut Workspace, tau: &[f64]) {
    let bias = ws.tau.as_slice();
    for ((d, &t), &b) in ws.ddq.as_mut_slice().iter_mut().zip(tau).zip(bias) {
        *d = t - b;
    }
}

/// As [`forward_dynamics_from_kinematics`], but with the Cholesky factor of D already in
/// `ws` (from a previous call at a nearby q): RNEA only, no CRBA or factorisation.
pub(crate) fn forward_dynamics_with_factor(
    robot: &Robot,
    ws: &mut Workspace,
    dq: &[f64],
    tau: &[f64],
) {
    rnea_from_kinematics(robot, ws, Some(dq), None, true);
    subtract_bias(ws, tau);
    cholesky_solve(&ws.chol, ws.ddq.as_mut_slice());
}

/// Kinetic energy of the links, ½ q'ᵀ D(q) q'.
pub fn kinetic_energy(robot: &Robot, ws: &mut Workspace, q: &[f64], dq: &[f64]) -> f64 {
    let d = crba(robot, ws, q);
    let mut e = 0.0;
    for i in 0..dq.len() {
        for j in 0..dq.len() {
            e += dq[i] * d[(i, j)] * dq[j];
        }
    }
    0.5 * e
}

/// Gravitational potential energy of the links, −Σ m_i gᵀ p_ci(q) (frame 0, zero at O_0).
pub fn potential_energy(robot: &Robot, ws: &mut Workspace, q: &[f64]) -> f64 {
    update_kinematics(robot, ws, q);
    let mut orientation = Matrix3::identity();
    let mut origin = Vector3::zeros();
    let mut u = 0.0;
    for (i, link) in robot.links.iter().enumerate() {
        // O_i in frame 0: o_{i−1} + R_{0,i−1} R_i p*_i.
        let frame = &ws.frames[i];
        orientation *= frame.rot();
        origin += orientation * frame.pstar;
        let com = origin + orientation * link.com;
        u -= link.mass * robot.gravity.dot(&com);
    }
    u
}

/// D⁻¹ into `out` (n × n, symmetric) from the Cholesky factor of the last
/// [`forward_dynamics_from_kinematics`]: column j solves L Lᵀ x = e_j.
pub(crate) fn inverse_mass_matrix_from_factor(ws: &Workspace, out: &mut [f64]) {
    match ws.n {
        4 => inverse_from_factor_sized(&ws.chol, out, 4),
        6 => inverse_from_factor_sized(&ws.chol, out, 6),
        12 => inverse_from_factor_sized(&ws.chol, out, 12),
        n => inverse_from_factor_sized(&ws.chol, out, n),
    }
}

#[inline(always)]
fn inverse_from_factor_sized(chol: &[f64], out: &mut [f64], n: usize) {
    let chol = &chol[..n * n];
    for (j, x) in out[..n * n].chunks_exact_mut(n).enumerate() {
        // L Lᵀ x = e_j: the forward substitution starts at row j.
        x.fill(0.0);
        x[j] = 1.0;
        forward_substitution(chol, x, j, n);
        back_substitution(chol, x, n);
    }
}

#[cfg(test)]
mod tests {
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::RobotDescription;
    use crate::test_robots::{assert_close, planar_arm, planar_link, sample, shipped_robots};

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let mut seed = 1;
        for robot in shipped_robots() {
            let mut ws = robot.workspace();
            for _ in 0..20 {
                let q = sample(&mut seed, robot.joint_count(), 2.0);
                let d = crba(&robot, &mut ws, &q).clone();
                assert_close(d.as_slice(), d.transpose().as_slice(), 1e-15, 0.0);
                let eigenvalues = d.symmetric_eigenvalues();
                assert!(eigenvalues.min() > 0.0, "{eigenvalues}");
            }
        }
    }

    #[test]
    fn rnea_equals_d_ddq_plus_c_dq_plus_g() {
        let mut seed = 2;
        for robot in shipped_robots() {
            let n = robot.joint_count();
            let mut ws = robot.workspace();
            for _ in 0..20 {
                let q = sample(&mut seed, n, 2.0);
                let dq = sample(&mut seed, n, 1.5);
                let ddq = sample(&mut seed, n, 3.0);
                let tau = rnea(&robot, &mut ws, &q, &dq, &ddq).clone();
                let d = crba(&robot, &mut ws, &q).clone();
                let c = coriolis_vector(&robot, &mut ws, &q, &dq).clone();
                let g = gravity_vector(&robot, &mut ws, &q).clone();
                let expected = &d * DVector::from_column_slice(&ddq) + &c + &g;
                assert_close(tau.as_slice(), expected.as_slice(), 1e-10, 1e-11);
                let nle = nonlinear_effects(&robot, &mut ws, &q, &dq).clone();
                assert_close(nle.as_slice(), (c + g).as_slice(), 1e-12, 1e-12);
                // Forward dynamics inverts it.
                let back = forward_dynamics(&robot, &mut ws, &q, &dq, tau.as_slice()).unwrap();
                assert_close(back.as_slice(), &ddq, 1e-8, 1e-9);
            }
        }
    }

    /// q'ᵀ (Ḋ − 2C) q' = 0, with Ḋ = dD/dt along q' by central differences.
    #[test]
    fn coriolis_vector_satisfies_skew_symmetry_property() {
        let mut seed = 3;
        for robot in shipped_robots() {
            let n = robot.joint_count();
            let mut ws = robot.workspace();
            for _ in 0..20 {
                let q = sample(&mut seed, n, 2.0);
                let dq = DVector::from_vec(sample(&mut seed, n, 1.5));
                let eps = 1e-6;
                let shifted = |s: f64| -> Vec<f64> {
                    q.iter().zip(dq.iter()).map(|(q, v)| q + s * v).collect()
                };
                let d_plus: DMatrix<f64> = crba(&robot, &mut ws, &shifted(eps)).clone();
                let d_minus: DMatrix<f64> = crba(&robot, &mut ws, &shifted(-eps)).clone();
                let d_dot = (d_plus - d_minus) / (2.0 * eps);
                let c = coriolis_vector(&robot, &mut ws, &q, dq.as_slice()).clone();
                let lhs = dq.dot(&(&d_dot * &dq));
                let rhs = 2.0 * dq.dot(&c);
                let scale = lhs.abs().max(rhs.abs()).max(1e-3);
                assert!(
                    (lhs - rhs).abs() < 1e-7 * scale,
                    "{}: q'ᵀḊq' = {lhs}, 2 q'ᵀCq' = {rhs}",
                    robot.description().name
                );
            }
        }
    }

    #[test]
    fn one_link_pendulum_matches_closed_form() {
        let (l, lc, m, izz, g0) = (0.7, 0.3, 2.5, 0.04, 9.81);
        let robot = Robot::new(planar_arm(vec![planar_link(l, lc, m, izz)], g0)).unwrap();
        let mut ws = robot.workspace();
        for &(q, dq, ddq) in &[(0.0, 0.0, 0.0), (0.4, 1.3, -2.0), (-2.1, -0.7, 5.0)] {
            let inertia = izz + m * lc * lc;
            let gravity = m * g0 * lc * f64::cos(q);
            let tau = rnea(&robot, &mut ws, &[q], &[dq], &[ddq])[0];
            assert_relative_eq!(tau, inertia * ddq + gravity, epsilon = 1e-12);
            assert_relative_eq!(
                crba(&robot, &mut ws, &[q])[(0, 0)],
                inertia,
                epsilon = 1e-14
            );
            assert_relative_eq!(
                coriolis_vector(&robot, &mut ws, &[q], &[dq])[0],
                0.0,
                epsilon = 1e-14
            );
            assert_relative_eq!(
                potential_energy(&robot, &mut ws, &[q]),
                m * g0 * lc * f64::sin(q),
                epsilon = 1e-12
            );
        }
    }

    /// Spong, Hutchinson & Vidyasagar, "Robot Modeling and Control", §7.4 (two-link planar
    /// elbow arm).
    #[test]
    fn two_link_planar_arm_matches_textbook() {
        let (l1, lc1, m1, i1) = (0.8, 0.35, 3.0, 0.09);
        let (l2, lc2, m2, i2) = (0.6, 0.25, 1.7, 0.05);
        let g0 = 9.81;
        let robot = Robot::new(planar_arm(
            vec![planar_link(l1, lc1, m1, i1), planar_link(l2, lc2, m2, i2)],
            g0,
        ))
        .unwrap();
        let mut ws = robot.workspace();
        let mut seed = 4;
        for _ in 0..20 {
            let q = sample(&mut seed, 2, 3.0);
            let dq = sample(&mut seed, 2, 2.0);
            let ddq = sample(&mut seed, 2, 4.0);
            let c2 = q[1].cos();
            let d11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
            let d12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
            let d22 = m2 * lc2 * lc2 + i2;
            let h = -m2 * l1 * lc2 * q[1].sin();
            let g1 = (m1 * lc1 + m2 * l1) * g0 * q[0].cos() + m2 * lc2 * g0 * (q[0] + q[1]).cos();
            let g2 = m2 * lc2 * g0 * (q[0] + q[1]).cos();
            let tau1 = d11 * ddq[0] + d12 * ddq[1] + h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]) + g1;
            let tau2 = d12 * ddq[0] + d22 * ddq[1] - h * dq[0] * dq[0] + g2;
            let tau = rnea(&robot, &mut ws, &q, &dq, &ddq).clone();
            assert_relative_eq!(tau[0], tau1, epsilon = 1e-11);
            assert_relative_eq!(tau[1], tau2, epsilon = 1e-11);
            let d = crba(&robot, &mut ws, &q);
            assert_relative_eq!(d[(0, 0)], d11, epsilon = 1e-13);
            assert_relative_eq!(d[(0, 1)], d12, epsilon = 1e-13);
            assert_relative_eq!(d[(1, 1)], d22, epsilon = 1e-13);
        }
    }

    /// A non-planar closed form: joint 1 about the vertical z0 (α1 = π/2), joint 2 about the
    /// horizontal z1, both axes through O_0; link 2 has distinct principal inertias
    /// (Ixx, Iyy, Izz in frame 2) and its centre of mass on the joint-2 axis at distance c.
    /// Link 2's angular velocity in frame 2 is ω = (q1' sin q2, q1' cos q2, q2'), so
    /// D11 = I1 + Ixx sin² q2 + Iyy cos² q2 + m c², D12 = 0, D22 = Izz and (Lagrange)
    /// τ1 = D11 q1'' + 2 (Ixx − Iyy) sin q2 cos q2 q1' q2',
    /// τ2 = Izz q2'' − (Ixx − Iyy) sin q2 cos q2 q1'²,
    /// no gravity torque. The q1'², q1' q2' terms are the gyroscopic ω × (I ω) of link 2
    /// (no parallel-axis or centripetal part), which the planar robots cannot see.
    #[test]
    fn gimbal_matches_closed_form_with_gyroscopic_terms() {
        use crate::description::{InertiaDescription, JointDescription, LinkDescription};
        let (i1, ixx, iyy, izz, m, c) = (0.08, 0.3, 0.1, 0.35, 1.7, 0.25);
        let joint = |alpha: f64, link: LinkDescription| JointDescription {
            kind: JointKind::Revolute,
            theta: 0.0,
            d: 0.0,
            a: 0.0,
            alpha,
            link,
            motor: crate::test_robots::spec_motor(750.0),
        };
        let inertia = |xx, yy, zz| InertiaDescription {
            xx,
            yy,
            zz,
            xy: 0.0,
            xz: 0.0,
            yz: 0.0,
        };
        let link1 = LinkDescription {
            mass: 0.9,
            com: [0.0; 3],
            inertia: inertia(0.05, i1, 0.05),
        };
        let link2 = LinkDescription {
            mass: m,
            com: [0.0, 0.0, c],
            inertia: inertia(ixx, iyy, izz),
        };
        let mut description = planar_arm(
            vec![joint(std::f64::consts::FRAC_PI_2, link1), joint(0.0, link2)],
            0.0,
        );
        description.gravity = [0.0, 0.0, -9.81];
        let robot = Robot::new(description).unwrap();
        let mut ws = robot.workspace();
        let mut seed = 5;
        for _ in 0..20 {
            let q = sample(&mut seed, 2, 3.0);
            let dq = sample(&mut seed, 2, 2.0);
            let ddq = sample(&mut seed, 2, 4.0);
            let (s2, c2) = q[1].sin_cos();
            let d11 = i1 + ixx * s2 * s2 + iyy * c2 * c2 + m * c * c;
            let gyro = (ixx - iyy) * s2 * c2;
            let tau1 = d11 * ddq[0] + 2.0 * gyro * dq[0] * dq[1];
            let tau2 = izz * ddq[1] - gyro * dq[0] * dq[0];
            let tau = rnea(&robot, &mut ws, &q, &dq, &ddq).clone();
            assert_relative_eq!(tau[0], tau1, epsilon = 1e-12);
            assert_relative_eq!(tau[1], tau2, epsilon = 1e-12);
            let d = crba(&robot, &mut ws, &q).clone();
            assert_relative_eq!(d[(0, 0)], d11, epsilon = 1e-13);
            assert_relative_eq!(d[(0, 1)], 0.0, epsilon = 1e-13);
            assert_relative_eq!(d[(1, 1)], izz, epsilon = 1e-13);
            let c_dq = coriolis_vector(&robot, &mut ws, &q, &dq).clone();
            assert_relative_eq!(c_dq[0], 2.0 * gyro * dq[0] * dq[1], epsilon = 1e-12);
            assert_relative_eq!(c_dq[1], -gyro * dq[0] * dq[0], epsilon = 1e-12);
            let g = gravity_vector(&robot, &mut ws, &q);
            assert!(g.amax() < 1e-12, "{g}");
        }
    }

    #[test]
    fn scara_gravity_follows_spec_convention() {
        let robot = Robot::scara();
        let mut ws = robot.workspace();
        let g = gravity_vector(&robot, &mut ws, &[0.3, -0.2, 0.1, 0.5]).clone();
        // docs/MODEL.md §1: z2 points down, so g3 = −(m3 + m4) 9.81 N; the other axes are vertical.
        assert_relative_eq!(g[2], -(2.35 + 0.38) * 9.81, epsilon = 1e-12);
        for i in [0, 1, 3] {
            assert!(g[i].abs() < 1e-12, "g[{i}] = {}", g[i]);
        }
    }

    #[test]
    fn singular_mass_matrix_is_reported() {
        let mut d = RobotDescription::scara();
        d.joints[3].link.mass = 0.0;
        d.joints[3].link.inertia.zz = 0.0;
        let robot = Robot::new(d).unwrap();
        let mut ws = robot.workspace();
        let zero = [0.0; 4];
        assert_eq!(
            forward_dynamics(&robot, &mut ws, &zero, &zero, &zero),
            Err(3)
        );
    }
}
