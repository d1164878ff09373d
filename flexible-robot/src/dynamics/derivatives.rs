//! Analytic derivatives of inverse dynamics, τ = RNEA(q, q', q''), with respect to q and q'
//! (Pinocchio's `computeRNEADerivatives`: `dtau_dq`, `dtau_dv`), by forward-mode
//! differentiation of the recursion of [`rnea`](super::rnea).
//!
//! [`RneaDerivatives::set_point`] runs the Newton–Euler recursion once at (q, q', q'') and
//! keeps every recursion quantity (link velocities, accelerations, forces, moments);
//! [`RneaDerivatives::tangent`] then propagates the derivative of each of them along a direction
//! (δq, δq', δq''), one tangent pass giving
//! `δτ = ∂τ/∂q δq + ∂τ/∂q' δq' + D(q) δq''` without allocating; [`RneaDerivatives::jacobians`]
//! gives the full n × n matrices from 2n such passes with unit directions. The free functions
//! [`rnea_tangent`] and [`rnea_derivatives`] do both steps in one call.
//!
//! The derivative rules (frame i, z = (0, sin α_i, cos α_i) the joint axis in frame i, R_i =
//! Rz(θ_i) Rx(α_i)):
//!
//! * a revolute joint turns R_i: ∂R_i/∂q_i = R_i [z]×, hence
//!   δ(R_iᵀ v) = R_iᵀ δv + δq_i (R_iᵀ v) × z and δ(R_i v) = R_i (δv − δq_i v × z);
//! * a prismatic joint moves O_i: ∂p*_i/∂q_i = z (p*_i = (a, d sin α, d cos α), d = q_i + d_i);
//! * everything else is the product rule on the recursion of [`rnea`](super::rnea)
//!   (Luh–Walker–Paul, link frames).
//!
//! Carpentier & Mansard, "Analytical Derivatives of Rigid Body Dynamics Algorithms" (RSS 2018)
//! derive the same Jacobians in spatial algebra in one O(n²) sweep; Pinocchio's
//! `computeRNEADerivatives` implements theirs, and tests/python/test_rnea_derivatives.py compares
//! the two (agreement ~1e-15 of the Jacobians' scale on the shipped robots).
//!
//! None of this changes the arithmetic of the existing functions: it runs on its own buffers.
//!
//! Cost (instructions per call, callgrind, `examples/rnea_cost.rs`, difference of 10⁴ and
//! 2·10⁴ calls; 10³ and 2·10³ for the full pair):
//!
//! | robot (n)    | `rnea` | `set_point` | one `tangent` | point + tangent | point + `jacobians` |
//! |--------------|-------:|------------:|--------------:|----------------:|--------------------:|
//! | SCARA (4)    |  1,962 |       2,199 |         2,280 |           4,427 |              14,274 |
//! | Puma 560 (6) |  3,187 |       3,509 |         3,714 |           7,171 |              30,301 |
//! | chain12 (12) |  6,227 |       6,855 |         7,285 |          14,088 |             104,896 |
//!
//! A tangent pass costs ~1.2 RNEAs; the Jacobians' 2n passes skip the forward recursion of the
//! links before the direction's joint (their tangents are zero), hence less than 2n tangents.

use nalgebra::{DMatrix, DVector, Vector3};

use super::{Workspace, update_kinematics};
use crate::description::JointKind;
use crate::{Error, Robot};

/// Err(Dimension) unless `robot` has n joints.
fn check_robot(robot: &Robot, n: usize) -> Result<(), Error> {
    if robot.joint_count() == n {
        Ok(())
    } else {
        Err(Error::Dimension {
            what: "robot joints",
            expected: n,
            got: robot.joint_count(),
        })
    }
}

/// Err(Dimension) unless `v` is n long.
fn check(what: &'static str, v: &[f64], n: usize) -> Result<(), Error> {
    if v.len() == n {
        Ok(())
    } else {
        Err(Error::Dimension {
            what,
            expected: n,
            got: v.len(),
        })
    }
}

/// The Newton–Euler recursion's quantities of link i at the point (frame i).
#[derive(Debug, Clone, Copy)]
struct LinkPoint {
    /// ω, dω and the acceleration of O_{i−1}, carried into frame i (before joint i's terms).
    w_par: Vector3<f64>,
    dw_par: Vector3<f64>,
    a_par: Vector3<f64>,
    /// ω_i, dω_i and the acceleration of O_i.
    w: Vector3<f64>,
    dw: Vector3<f64>,
    acc: Vector3<f64>,
    /// I_O ω_i and ω_i × p*_i, ω_i × h_i (reused by the tangent's product rule).
    iw: Vector3<f64>,
    w_ps: Vector3<f64>,
    w_h: Vector3<f64>,
    /// Force f_i and moment n_i (about O_{i−1}) exerted on link i by link i−1 (backward pass).
    f: Vector3<f64>,
    m: Vector3<f64>,
    /// q'_i.
    qd: f64,
}

impl LinkPoint {
    const ZERO: Self = Self {
        w_par: Vector3::new(0.0, 0.0, 0.0),
        dw_par: Vector3::new(0.0, 0.0, 0.0),
        a_par: Vector3::new(0.0, 0.0, 0.0),
        w: Vector3::new(0.0, 0.0, 0.0),
        dw: Vector3::new(0.0, 0.0, 0.0),
        acc: Vector3::new(0.0, 0.0, 0.0),
        iw: Vector3::new(0.0, 0.0, 0.0),
        w_ps: Vector3::new(0.0, 0.0, 0.0),
        w_h: Vector3::new(0.0, 0.0, 0.0),
        f: Vector3::new(0.0, 0.0, 0.0),
        m: Vector3::new(0.0, 0.0, 0.0),
        qd: 0.0,
    };
}

/// Tangent of the forward pass of link i: δ of the link's net force and moment.
#[derive(Debug, Clone, Copy)]
struct LinkTangent {
    force: Vector3<f64>,
    moment: Vector3<f64>,
}

/// Buffers of the RNEA derivatives of one robot (allocated once in [`new`](Self::new)): the
/// recursion at the point of the last [`set_point`](Self::set_point), the tangent of the last
/// [`tangent`](Self::tangent) and the Jacobians of the last [`jacobians`](Self::jacobians).
///
/// Unlike a [`Workspace`], it does carry information between calls on purpose: the point set
/// by `set_point`, which every `tangent` reads (so several directions at one state cost one
/// primal pass). A new one holds the point q = q' = q'' = 0 with gravity.
#[derive(Debug, Clone)]
pub struct RneaDerivatives {
    n: usize,
    /// Frames at the point's q (its `frames`), plus scratch for [`update_kinematics`].
    ws: Workspace,
    point: Vec<LinkPoint>,
    tangents: Vec<LinkTangent>,
    /// τ at the point.
    tau: DVector<f64>,
    /// The last directional derivative δτ.
    dtau: DVector<f64>,
    /// ∂τ/∂q and ∂τ/∂q' at the point (column j: the derivative along q_j, q'_j).
    dtau_dq: DMatrix<f64>,
    dtau_dv: DMatrix<f64>,
    /// Unit and zero directions for the Jacobians' passes.
    unit: Vec<f64>,
    zero: Vec<f64>,
}

impl RneaDerivatives {
    /// Allocates the buffers for `robot`.
    pub fn new(robot: &Robot) -> Self {
        let n = robot.joint_count();
        let zero3 = Vector3::zeros();
        let mut d = Self {
            n,
            ws: Workspace::new(robot),
            point: vec![LinkPoint::ZERO; n],
            tangents: vec![
                LinkTangent {
                    force: zero3,
                    moment: zero3,
                };
                n
            ],
            tau: DVector::zeros(n),
            dtau: DVector::zeros(n),
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dv: DMatrix::zeros(n, n),
            unit: vec![0.0; n],
            zero: vec![0.0; n],
        };
        let zero = vec![0.0; n];
        d.set_point(robot, &zero, &zero, None, true)
            .expect("n-long slices");
        d
    }

    /// Number of joints these buffers are sized for.
    pub fn joint_count(&self) -> usize {
        self.n
    }

    /// Runs the Newton–Euler recursion at (q, q', q'') and keeps its quantities for
    /// [`tangent`](Self::tangent). `ddq = None` means q'' = 0; `with_gravity` adds g(q) (so
    /// `None, true` is the point of C(q,q') q' + g(q)). Returns τ at the point.
    ///
    /// `robot` must be the one the buffers were made for. Errors if a slice is not n long
    /// (the point is then unchanged).
    pub fn set_point(
        &mut self,
        robot: &Robot,
        q: &[f64],
        dq: &[f64],
        ddq: Option<&[f64]>,
        with_gravity: bool,
    ) -> Result<&DVector<f64>, Error> {
        let n = self.n;
        check_robot(robot, n)?;
        check("q", q, n)?;
        check("dq", dq, n)?;
        if let Some(ddq) = ddq {
            check("ddq", ddq, n)?;
        }
        update_kinematics(robot, &mut self.ws, q);
        match n {
            4 => point_sized(robot, self, dq, ddq, with_gravity, 4),
            6 => point_sized(robot, self, dq, ddq, with_gravity, 6),
            12 => point_sized(robot, self, dq, ddq, with_gravity, 12),
            n => point_sized(robot, self, dq, ddq, with_gravity, n),
        }
        Ok(&self.tau)
    }

    /// τ at the last point.
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// One tangent pass at the last [`set_point`](Self::set_point):
    /// δτ = ∂τ/∂q δq + ∂τ/∂q' δq' (+ D(q) δq'' when `dir_ddq` is given). No allocation.
    ///
    /// Errors if a slice is not n long.
    pub fn tangent(
        &mut self,
        robot: &Robot,
        dir_q: &[f64],
        dir_dq: &[f64],
        dir_ddq: Option<&[f64]>,
    ) -> Result<&DVector<f64>, Error> {
        let n = self.n;
        check_robot(robot, n)?;
        check("dir_q", dir_q, n)?;
        check("dir_dq", dir_dq, n)?;
        if let Some(dir_ddq) = dir_ddq {
            check("dir_ddq", dir_ddq, n)?;
        }
        // Links before the first non-zero direction entry have a zero tangent: start there.
        let first = (0..n)
            .find(|&i| dir_q[i] != 0.0 || dir_dq[i] != 0.0 || dir_ddq.is_some_and(|a| a[i] != 0.0))
            .unwrap_or(n);
        let Self {
            ws,
            point,
            tangents,
            dtau,
            ..
        } = self;
        let out = dtau.as_mut_slice();
        let args = (robot, &*ws, &point[..], &mut tangents[..], out);
        match n {
            4 => tangent_sized(args, dir_q, dir_dq, dir_ddq, first, 4),
            6 => tangent_sized(args, dir_q, dir_dq, dir_ddq, first, 6),
            12 => tangent_sized(args, dir_q, dir_dq, dir_ddq, first, 12),
            n => tangent_sized(args, dir_q, dir_dq, dir_ddq, first, n),
        }
        Ok(&self.dtau)
    }

    /// ∂τ/∂q and ∂τ/∂q' at the last [`set_point`](Self::set_point), from 2n tangent passes
    /// along the unit vectors (column j of each: the pass along e_j). No allocation. Errors if
    /// `robot` does not have the buffers' n joints.
    pub fn jacobians(&mut self, robot: &Robot) -> Result<(&DMatrix<f64>, &DMatrix<f64>), Error> {
        let n = self.n;
        check_robot(robot, n)?;
        // Moved out and back (no allocation) so that `tangent` can borrow `self`.
        let (mut unit, zero) = (
            std::mem::take(&mut self.unit),
            std::mem::take(&mut self.zero),
        );
        for j in 0..n {
            unit[j] = 1.0;
            self.tangent(robot, &unit, &zero, None)
                .expect("n-long slices");
            self.dtau_dq.column_mut(j).copy_from(&self.dtau);
            self.tangent(robot, &zero, &unit, None)
                .expect("n-long slices");
            self.dtau_dv.column_mut(j).copy_from(&self.dtau);
            unit[j] = 0.0;
        }
        (self.unit, self.zero) = (unit, zero);
        Ok((&self.dtau_dq, &self.dtau_dv))
    }

    /// ∂τ/∂q of the last [`jacobians`](Self::jacobians).
    pub fn dtau_dq(&self) -> &DMatrix<f64> {
        &self.dtau_dq
    }

    /// ∂τ/∂q' of the last [`jacobians`](Self::jacobians).
    pub fn dtau_dv(&self) -> &DMatrix<f64> {
        &self.dtau_dv
    }
}

/// The directional derivative of inverse dynamics at (q, q', q''):
/// δτ = ∂τ/∂q δq + ∂τ/∂q' δq' (one primal and one tangent pass; no allocation). Errors if a
/// slice is not n long.
pub fn rnea_tangent<'a>(
    robot: &Robot,
    d: &'a mut RneaDerivatives,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    dir_q: &[f64],
    dir_dq: &[f64],
) -> Result<&'a DVector<f64>, Error> {
    d.set_point(robot, q, dq, Some(ddq), true)?;
    d.tangent(robot, dir_q, dir_dq, None)
}

/// ∂τ/∂q and ∂τ/∂q' of τ = RNEA(q, q', q'') (Pinocchio's `computeRNEADerivatives`:
/// `dtau_dq`, `dtau_dv`), analytically: one primal and 2n tangent passes. No allocation.
/// Errors if a slice is not n long.
pub fn rnea_derivatives<'a>(
    robot: &Robot,
    d: &'a mut RneaDerivatives,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> Result<(&'a DMatrix<f64>, &'a DMatrix<f64>), Error> {
    d.set_point(robot, q, dq, Some(ddq), true)?;
    d.jacobians(robot)
}

/// The recursion of `rnea_sized` (the same formulas), keeping its quantities.
#[inline(always)]
fn point_sized(
    robot: &Robot,
    d: &mut RneaDerivatives,
    dq: &[f64],
    ddq: Option<&[f64]>,
    with_gravity: bool,
    n: usize,
) {
    let links = &robot.links[..n];
    let frames = &d.ws.frames[..n];
    let point = &mut d.point[..n];
    let tau = &mut d.tau.as_mut_slice()[..n];
    let dq = &dq[..n];
    let ddq = ddq.map(|v| &v[..n]);
    let mut w = Vector3::zeros();
    let mut dw = Vector3::zeros();
    let mut acc = if with_gravity {
        -robot.gravity
    } else {
        Vector3::zeros()
    };
    for i in 0..n {
        let (link, frame) = (&links[i], &frames[i]);
        let ps = frame.pstar;
        let qd = dq[i];
        let w_par = frame.in_child(&w);
        let dw_par = frame.in_child(&dw);
        let a_par = frame.in_child(&acc);
        let qdd = ddq.map_or(0.0, |v| v[i]);
        let z = link.axis;
        match link.kind {
            JointKind::Revolute => {
                // ω = ω_par + z q', dω = dω_par + z q'' + (ω_par × z) q'.
                w = w_par + z * qd;
                dw = dw_par + z * qdd + frame.cross_axis(&w_par) * qd;
                acc = a_par + dw.cross(&ps) + w.cross(&w.cross(&ps));
            }
            JointKind::Prismatic => {
                // a = a_par + z q'' + 2 (ω × z) q' + dω × p* + ω × (ω × p*).
                w = w_par;
                dw = dw_par;
                acc = a_par
                    + z * qdd
                    + frame.cross_axis(&w) * (2.0 * qd)
                    + dw.cross(&ps)
                    + w.cross(&w.cross(&ps));
            }
        }
        let inertia = &link.inertia_origin;
        let iw = inertia.mul(&w);
        point[i] = LinkPoint {
            w_par,
            dw_par,
            a_par,
            w,
            dw,
            acc,
            iw,
            w_ps: w.cross(&ps),
            w_h: w.cross(&link.first_moment),
            f: Vector3::zeros(),
            m: Vector3::zeros(),
            qd,
        };
    }
    // Backward pass: f_i = R_{i+1} f_{i+1} + m a_c, n_i = R_{i+1} n_{i+1} + p*_i × f_i + n_c.
    let mut f = Vector3::zeros();
    let mut m = Vector3::zeros();
    for i in (0..n).rev() {
        let (link, frame) = (&links[i], &frames[i]);
        let p = &point[i];
        let h = link.first_moment;
        let force = p.acc * link.mass + p.dw.cross(&h) + p.w.cross(&p.w_h);
        let moment = link.inertia_origin.mul(&p.dw) + p.w.cross(&p.iw) + h.cross(&p.acc);
        if i + 1 < n {
            let child = &frames[i + 1];
            f = child.in_parent(&f);
            m = child.in_parent(&m);
        }
        f += force;
        m += frame.pstar.cross(&f) + moment;
        point[i].f = f;
        point[i].m = m;
        tau[i] = frame.along_axis(if frame.revolute { &m } else { &f });
    }
}

/// One tangent pass (see the module documentation for the rules), links `first..n` forward
/// (the tangents of links before `first` are zero), all links backward.
#[inline(always)]
fn tangent_sized(
    (robot, ws, point, tangents, out): (
        &Robot,
        &Workspace,
        &[LinkPoint],
        &mut [LinkTangent],
        &mut [f64],
    ),
    dir_q: &[f64],
    dir_dq: &[f64],
    dir_ddq: Option<&[f64]>,
    first: usize,
    n: usize,
) {
    let links = &robot.links[..n];
    let frames = &ws.frames[..n];
    let point = &point[..n];
    let tangents = &mut tangents[..n];
    let out = &mut out[..n];
    let (dir_q, dir_dq) = (&dir_q[..n], &dir_dq[..n]);
    let dir_ddq = dir_ddq.map(|v| &v[..n]);
    let zero = Vector3::zeros();
    // Forward: δω, δdω, δa of the previous link (frame i−1); zero before `first`.
    let (mut tw, mut tdw, mut tacc) = (zero, zero, zero);
    for i in first..n {
        let (link, frame, p) = (&links[i], &frames[i], &point[i]);
        let (sq, sqd) = (dir_q[i], dir_dq[i]);
        let sqdd = dir_ddq.map_or(0.0, |v| v[i]);
        let z = link.axis;
        let ps = frame.pstar;
        // δ(R_iᵀ v) = R_iᵀ δv + δq_i (R_iᵀ v) × z for a revolute joint, R_iᵀ δv otherwise.
        let mut tw_par = frame.in_child(&tw);
        let mut tdw_par = frame.in_child(&tdw);
        let mut ta_par = frame.in_child(&tacc);
        let revolute = frame.revolute;
        if revolute && sq != 0.0 {
            tw_par += frame.cross_axis(&p.w_par) * sq;
            tdw_par += frame.cross_axis(&p.dw_par) * sq;
            ta_par += frame.cross_axis(&p.a_par) * sq;
        }
        let (w, dw) = (p.w, p.dw);
        if revolute {
            // δω = δω_par + z δq', δdω = δdω_par + z δq'' + (δω_par × z) q' + (ω_par × z) δq',
            // δa = δa_par + δdω × p* + δω × (ω × p*) + ω × (δω × p*).
            tw = tw_par + z * sqd;
            tdw = tdw_par
                + z * sqdd
                + frame.cross_axis(&tw_par) * p.qd
                + frame.cross_axis(&p.w_par) * sqd;
            tacc = ta_par + tdw.cross(&ps) + tw.cross(&p.w_ps) + w.cross(&tw.cross(&ps));
        } else {
            // δa = δa_par + z δq'' + 2 (δω × z) q' + 2 (ω × z) δq' + δdω × p* + dω × δp*
            //      + δω × (ω × p*) + ω × (δω × p* + ω × δp*), δp* = z δq_i.
            tw = tw_par;
            tdw = tdw_par;
            let tps = z * sq;
            tacc = ta_par
                + z * sqdd
                + frame.cross_axis(&tw) * (2.0 * p.qd)
                + frame.cross_axis(&w) * (2.0 * sqd)
                + tdw.cross(&ps)
                + dw.cross(&tps)
                + tw.cross(&p.w_ps)
                + w.cross(&(tw.cross(&ps) + w.cross(&tps)));
        }
        // δf = m δa + δdω × h + δω × (ω × h) + ω × (δω × h),
        // δn = I_O δdω + δω × (I_O ω) + ω × (I_O δω) + h × δa.
        let h = link.first_moment;
        let inertia = &link.inertia_origin;
        tangents[i] = LinkTangent {
            force: tacc * link.mass + tdw.cross(&h) + tw.cross(&p.w_h) + w.cross(&tw.cross(&h)),
            moment: inertia.mul(&tdw)
                + tw.cross(&p.iw)
                + w.cross(&inertia.mul(&tw))
                + h.cross(&tacc),
        };
    }
    // Backward: δ(R_{i+1} v) = R_{i+1} (δv − δq_{i+1} v × z_{i+1}) for a revolute joint i+1;
    // δn_i also has δp*_i × f_i = δq_i z × f_i for a prismatic joint i.
    let (mut tf, mut tm) = (zero, zero);
    for i in (0..n).rev() {
        let (frame, p) = (&frames[i], &point[i]);
        if i + 1 < n {
            let child = &frames[i + 1];
            let sq = dir_q[i + 1];
            if child.revolute && sq != 0.0 {
                let c = &point[i + 1];
                tf -= child.cross_axis(&c.f) * sq;
                tm -= child.cross_axis(&c.m) * sq;
            }
            tf = child.in_parent(&tf);
            tm = child.in_parent(&tm);
        }
        if i >= first {
            tf += tangents[i].force;
            tm += tangents[i].moment;
        }
        tm += frame.pstar.cross(&tf);
        if !frame.revolute && dir_q[i] != 0.0 {
            tm += (links[i].axis * dir_q[i]).cross(&p.f);
        }
        out[i] = frame.along_axis(if frame.revolute { &tm } else { &tf });
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::RobotDescription;
    use crate::description::{InertiaDescription, JointDescription, LinkDescription};
    use crate::dynamics::{crba, rnea};
    use crate::test_robots::{assert_close, sample, shipped_robots, spec_motor};

    /// ∂τ/∂q, ∂τ/∂q' by central differences of [`rnea`] with step `h` per coordinate: the
    /// 3-point (f(h) − f(−h))/2h, or with `fourth_order` the 5-point
    /// (8 (f(h) − f(−h)) − (f(2h) − f(−2h)))/12h (truncation error O(h⁴)).
    fn central_differences(
        robot: &Robot,
        (q, dq, ddq): (&[f64], &[f64], &[f64]),
        h: f64,
        fourth_order: bool,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = robot.joint_count();
        let mut ws = robot.workspace();
        let (mut jq, mut jv) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        for j in 0..n {
            for (velocity, target) in [(false, &mut jq), (true, &mut jv)] {
                let mut at = |s: f64| -> DVector<f64> {
                    let (mut qs, mut dqs) = (q.to_vec(), dq.to_vec());
                    if velocity {
                        dqs[j] += s;
                    } else {
                        qs[j] += s;
                    }
                    rnea(robot, &mut ws, &qs, &dqs, ddq).clone()
                };
                let column = if fourth_order {
                    ((at(h) - at(-h)) * 8.0 - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h)
                } else {
                    (at(h) - at(-h)) / (2.0 * h)
                };
                target.set_column(j, &column);
            }
        }
        (jq, jv)
    }

    /// max |a − b| over both Jacobians / max |a| over both (the pair's scale: with gravity,
    /// ∂τ/∂q' can be 100× smaller than ∂τ/∂q, and the differences' rounding scales with |τ|).
    fn relative_difference(
        (aq, av): (&DMatrix<f64>, &DMatrix<f64>),
        (bq, bv): (&DMatrix<f64>, &DMatrix<f64>),
    ) -> f64 {
        (aq - bq).amax().max((av - bv).amax()) / aq.amax().max(av.amax())
    }

    /// The analytic Jacobians against central differences of `rnea` on 20 random states per
    /// robot (q ∈ [−2, 2], q' ∈ [−1.5, 1.5], q'' ∈ [−3, 3]); relative difference as in
    /// `relative_difference`.
    /// The 3-point difference with h = 1e-5 is limited by its own rounding (ε|τ|/h; measured: the
    /// difference grows ×10 at h = 1e-6 and falls ×100 from h = 1e-3 to 1e-4, its h² truncation),
    /// so the 5-point one with h = 5e-4 (truncation O(h⁴)) is the sharper check.
    #[test]
    fn jacobians_match_central_differences_of_rnea() {
        let mut seed = 11;
        for robot in shipped_robots() {
            let n = robot.joint_count();
            let mut d = RneaDerivatives::new(&robot);
            let (mut worst3, mut worst5): (f64, f64) = (0.0, 0.0);
            for _ in 0..20 {
                let q = sample(&mut seed, n, 2.0);
                let dq = sample(&mut seed, n, 1.5);
                let ddq = sample(&mut seed, n, 3.0);
                let (jq, jv) = rnea_derivatives(&robot, &mut d, &q, &dq, &ddq).unwrap();
                let state = (&q[..], &dq[..], &ddq[..]);
                let (fq, fv) = central_differences(&robot, state, 1e-5, false);
                worst3 = worst3.max(relative_difference((jq, jv), (&fq, &fv)));
                let (fq, fv) = central_differences(&robot, state, 5e-4, true);
                worst5 = worst5.max(relative_difference((jq, jv), (&fq, &fv)));
            }
            eprintln!(
                "{}: largest relative difference to central differences: {worst3:.2e} (3-point, \
                 h = 1e-5), {worst5:.2e} (5-point, h = 5e-4)",
                robot.description().name
            );
            assert!(worst3 < 1e-8, "{}: {worst3:e}", robot.description().name);
            assert!(worst5 < 1e-10, "{}: {worst5:e}", robot.description().name);
        }
    }

    /// The point's τ is the RNEA's; a tangent pass is linear in the direction and agrees with
    /// the Jacobians; the q'' direction gives D(q) δq''; ∂(C q' + g)/∂q' is C-like (a point
    /// with q'' = 0), and at q' = 0 the velocity derivative vanishes.
    #[test]
    fn tangent_pass_is_the_jacobians_applied_to_the_direction() {
        let mut seed = 12;
        for robot in shipped_robots() {
            let n = robot.joint_count();
            let mut ws = robot.workspace();
            let mut d = RneaDerivatives::new(&robot);
            for _ in 0..10 {
                let q = sample(&mut seed, n, 2.0);
                let dq = sample(&mut seed, n, 1.5);
                let ddq = sample(&mut seed, n, 3.0);
                let (sq, sv, sa) = (
                    sample(&mut seed, n, 1.0),
                    sample(&mut seed, n, 1.0),
                    sample(&mut seed, n, 1.0),
                );
                let tau = rnea(&robot, &mut ws, &q, &dq, &ddq).clone();
                let point = d
                    .set_point(&robot, &q, &dq, Some(&ddq), true)
                    .unwrap()
                    .clone();
                assert_close(point.as_slice(), tau.as_slice(), 1e-12, 1e-12);
                let (jq, jv) = d.jacobians(&robot).unwrap();
                let expected =
                    jq * DVector::from_column_slice(&sq) + jv * DVector::from_column_slice(&sv);
                let scale = expected.amax();
                let got = d.tangent(&robot, &sq, &sv, None).unwrap().clone();
                assert_close(got.as_slice(), expected.as_slice(), 1e-12 * scale, 0.0);
                let one_call = rnea_tangent(&robot, &mut d, &q, &dq, &ddq, &sq, &sv)
                    .unwrap()
                    .clone();
                assert_eq!(one_call, got);
                d.set_point(&robot, &q, &dq, Some(&ddq), true).unwrap();
                let zero = vec![0.0; n];
                let along_ddq = d.tangent(&robot, &zero, &zero, Some(&sa)).unwrap().clone();
                let mass = crba(&robot, &mut ws, &q).clone();
                let d_sa = &mass * DVector::from_column_slice(&sa);
                assert_close(
                    along_ddq.as_slice(),
                    d_sa.as_slice(),
                    1e-12 * d_sa.amax(),
                    0.0,
                );
            }
            // At rest ∂τ/∂q' = 0 (τ is quadratic in q' with no linear part).
            let q = sample(&mut seed, n, 2.0);
            let ddq = sample(&mut seed, n, 3.0);
            d.set_point(&robot, &q, &vec![0.0; n], Some(&ddq), true)
                .unwrap();
            let (_, jv) = d.jacobians(&robot).unwrap();
            assert_eq!(jv.amax(), 0.0, "{jv}");
        }
    }

    /// Wrong lengths and another robot's size are errors naming the argument, not panics; a
    /// failed `set_point` leaves the point as it was.
    #[test]
    fn bad_arguments_are_errors() {
        let robot = Robot::scara();
        let puma = Robot::new(RobotDescription::puma560()).unwrap();
        let mut d = RneaDerivatives::new(&robot);
        let (q, short) = ([0.1, 0.2, 0.3, 0.4], [0.0; 3]);
        let tau = d.set_point(&robot, &q, &q, Some(&q), true).unwrap().clone();
        let what = |e: Error| match e {
            Error::Dimension { what, .. } => what,
            other => panic!("{other}"),
        };
        assert_eq!(
            what(d.set_point(&robot, &short, &q, None, true).unwrap_err()),
            "q"
        );
        assert_eq!(
            what(d.set_point(&robot, &q, &short, None, true).unwrap_err()),
            "dq"
        );
        let bad = d.set_point(&robot, &q, &q, Some(&short), true).unwrap_err();
        assert_eq!(what(bad), "ddq");
        assert_eq!(
            what(d.set_point(&puma, &q, &q, None, true).unwrap_err()),
            "robot joints"
        );
        assert_eq!(d.tau(), &tau);
        assert_eq!(
            what(d.tangent(&robot, &short, &q, None).unwrap_err()),
            "dir_q"
        );
        assert_eq!(
            what(d.tangent(&robot, &q, &short, None).unwrap_err()),
            "dir_dq"
        );
        let bad = d.tangent(&robot, &q, &q, Some(&short)).unwrap_err();
        assert_eq!(what(bad), "dir_ddq");
        assert_eq!(what(d.jacobians(&puma).unwrap_err()), "robot joints");
        // A new one differentiates at rest at q = 0 (with gravity): the SCARA's g is constant.
        let mut fresh = RneaDerivatives::new(&robot);
        let (jq, jv) = fresh.jacobians(&robot).unwrap();
        assert_eq!((jq.amax(), jv.amax()), (0.0, 0.0));
    }

    /// The integrator's use: ∂(C q' + g)/∂q along a direction (a point with q'' = 0 and
    /// gravity), and ∂(C q')/∂q' (no gravity), against central differences of
    /// [`nonlinear_effects`](crate::nonlinear_effects) and [`coriolis_vector`](crate::coriolis_vector)
    /// (h = 1e-5, relative to the largest entry of the result).
    #[test]
    fn tangents_of_nonlinear_effects_and_coriolis_vector() {
        use crate::dynamics::{coriolis_vector, nonlinear_effects};
        let mut seed = 15;
        let h = 1e-5;
        for robot in shipped_robots() {
            let n = robot.joint_count();
            let mut ws = robot.workspace();
            let mut d = RneaDerivatives::new(&robot);
            let zero = vec![0.0; n];
            for _ in 0..10 {
                let q = sample(&mut seed, n, 2.0);
                let dq = sample(&mut seed, n, 1.5);
                let dir = sample(&mut seed, n, 1.0);
                let shifted = |x: &[f64], s: f64| -> Vec<f64> {
                    x.iter().zip(&dir).map(|(x, d)| x + s * d).collect()
                };
                d.set_point(&robot, &q, &dq, None, true).unwrap();
                let got = d.tangent(&robot, &dir, &zero, None).unwrap().clone();
                let plus = nonlinear_effects(&robot, &mut ws, &shifted(&q, h), &dq).clone();
                let minus = nonlinear_effects(&robot, &mut ws, &shifted(&q, -h), &dq).clone();
                let expected = (plus - minus) / (2.0 * h);
                assert_close(
                    got.as_slice(),
                    expected.as_slice(),
                    1e-7 * expected.amax(),
                    0.0,
                );
                d.set_point(&robot, &q, &dq, None, false).unwrap();
                let got = d.tangent(&robot, &zero, &dir, None).unwrap().clone();
                let plus = coriolis_vector(&robot, &mut ws, &q, &shifted(&dq, h)).clone();
                let minus = coriolis_vector(&robot, &mut ws, &q, &shifted(&dq, -h)).clone();
                let expected = (plus - minus) / (2.0 * h);
                assert_close(
                    got.as_slice(),
                    expected.as_slice(),
                    1e-7 * expected.amax(),
                    0.0,
                );
            }
        }
    }

    /// A prismatic joint whose position matters: a horizontal polar (R–P) arm, joint 1 about
    /// the vertical z0 (α1 = π/2), joint 2 sliding along the radial z1 with link 2's centre of
    /// mass at O_2, distance r = q2 from the axis. Lagrange: with J = I1_yy + I2_yy (z0 is y1 =
    /// y2), τ1 = (J + m r²) q1'' + 2 m r r' q1', τ2 = m (r'' − r q1'²), gravity along z0 does no
    /// work. Hence ∂τ1/∂r = 2 m (r q1'' + r' q1'), ∂τ1/∂q1' = 2 m r r', ∂τ1/∂r' = 2 m r q1',
    /// ∂τ2/∂r = −m q1'², ∂τ2/∂q1' = −2 m r q1', the rest zero.
    #[test]
    fn polar_arm_with_prismatic_joint_matches_closed_form() {
        let (i1, i2, m) = (0.07, 0.04, 1.9);
        let inertia = |yy| InertiaDescription {
            xx: 0.05,
            yy,
            zz: 0.05,
            xy: 0.0,
            xz: 0.0,
            yz: 0.0,
        };
        let joint = |kind, alpha, mass, yy| JointDescription {
            kind,
            theta: 0.0,
            d: 0.0,
            a: 0.0,
            alpha,
            link: LinkDescription {
                mass,
                com: [0.0; 3],
                inertia: inertia(yy),
            },
            motor: spec_motor(750.0),
        };
        let description = RobotDescription {
            name: "polar arm".to_owned(),
            gravity: [0.0, 0.0, -9.81],
            joints: vec![
                joint(JointKind::Revolute, std::f64::consts::FRAC_PI_2, 1.2, i1),
                joint(JointKind::Prismatic, 0.0, m, i2),
            ],
            max_internal_step: None,
        };
        let robot = Robot::new(description).unwrap();
        let mut d = RneaDerivatives::new(&robot);
        let mut seed = 13;
        for _ in 0..20 {
            let q = sample(&mut seed, 2, 2.0);
            let dq = sample(&mut seed, 2, 1.5);
            let ddq = sample(&mut seed, 2, 3.0);
            let (r, w) = (q[1], dq[0]);
            let tau = d
                .set_point(&robot, &q, &dq, Some(&ddq), true)
                .unwrap()
                .clone();
            let tau1 = (i1 + i2 + m * r * r) * ddq[0] + 2.0 * m * r * dq[1] * w;
            let tau2 = m * (ddq[1] - r * w * w);
            assert_close(tau.as_slice(), &[tau1, tau2], 1e-12, 1e-12);
            let (jq, jv) = d.jacobians(&robot).unwrap();
            #[rustfmt::skip]
            let expected_q = [0.0, 0.0, 2.0 * m * (r * ddq[0] + dq[1] * w), -m * w * w];
            #[rustfmt::skip]
            let expected_v = [2.0 * m * r * dq[1], -2.0 * m * r * w, 2.0 * m * r * w, 0.0];
            assert_close(jq.as_slice(), &expected_q, 1e-12, 1e-12);
            assert_close(jv.as_slice(), &expected_v, 1e-12, 1e-12);
        }
    }

    /// The SCARA's vertical prismatic joint 3: the dynamics do not depend on its position
    /// (every axis is vertical and gravity constant), so column 3 of ∂τ/∂q is zero, while the
    /// velocity column is the central difference of `rnea` (the prismatic tangent rules).
    #[test]
    fn scara_prismatic_joint_3() {
        let robot = Robot::scara();
        let mut d = RneaDerivatives::new(&robot);
        let mut seed = 14;
        for _ in 0..10 {
            let q = sample(&mut seed, 4, 2.0);
            let dq = sample(&mut seed, 4, 1.5);
            let ddq = sample(&mut seed, 4, 3.0);
            let (jq, jv) = rnea_derivatives(&robot, &mut d, &q, &dq, &ddq).unwrap();
            let scale = jq.amax();
            assert!(jq.column(2).amax() <= 1e-14 * scale, "{jq}");
            let (_, fv) = central_differences(&robot, (&q, &dq, &ddq), 1e-5, false);
            assert_close(
                jv.column(2).as_slice(),
                fv.column(2).as_slice(),
                1e-8 * scale,
                0.0,
            );
        }
    }
}
