//! Dynamics of a deliberately general chain, written for a mutant that survived the unit tests
//! (scripts/mutants.sh rust; README.md, "Mutation testing"): the shipped and test robots have
//! diagonal link inertias or twists of 0 and ±π/2, so a sign slip in the off-diagonal terms of
//! the inertia rotation R S Rᵀ (dynamics.rs, `rotate_to_parent`, used only by the CRBA) left
//! every test green. This chain has full inertia tensors, twists that are not multiples of π/2,
//! offsets in d, a and θ, and a prismatic joint (docs/MODEL.md §1 conventions).
//!
//! The RNEA derivatives (`dynamics/derivatives.rs`) are checked on it too: their rotation and
//! prismatic-offset rules meet every entry of a full inertia and a general twist here.
//!
//! References: the CRBA's D(q) against the columns of inverse dynamics (RNEA, which never rotates
//! an inertia tensor): D e_j = rnea(q, 0, e_j) − rnea(q, 0, 0); and the kinetic energy
//! ½ q̇ᵀ D q̇ against ½ Σ (m |v_c|² + ωᵀ R I Rᵀ ω) from link velocities obtained by central
//! differences of the DH forward kinematics, written here from scratch.

use flexible_robot::{Robot, RobotDescription, Workspace, crba, rnea, rnea_derivatives};
use nalgebra::{Matrix3, Matrix4, Vector3};

const MOTOR: &str = "[joints.motor]\nJ = 0.0002\nB = 0.001\nr = 0.01\nK = 750.0\nR = 1.6\nL = 0.001\nKb = 0.26\nKm = 0.26\nu_max = 42.0\n";

/// (kind, θ offset, d, a, α, mass, com, inertia xx yy zz xy xz yz)
type Joint = (&'static str, f64, f64, f64, f64, f64, [f64; 3], [f64; 6]);

const JOINTS: [Joint; 3] = [
    (
        "revolute",
        0.3,
        0.2,
        0.4,
        0.7,
        2.0,
        [-0.2, 0.03, 0.05],
        [0.05, 0.04, 0.03, 0.004, -0.003, 0.005],
    ),
    (
        "prismatic",
        -0.4,
        0.1,
        0.25,
        -1.1,
        1.5,
        [0.02, -0.1, 0.04],
        [0.02, 0.03, 0.025, -0.002, 0.003, 0.004],
    ),
    (
        "revolute",
        0.5,
        0.05,
        0.3,
        0.4,
        1.0,
        [-0.15, 0.02, -0.03],
        [0.01, 0.015, 0.012, 0.001, 0.002, -0.0015],
    ),
];

fn description() -> RobotDescription {
    let mut toml = String::from("name = \"General3\"\ngravity = [0.3, -9.81, 1.2]\n");
    for (kind, theta, d, a, alpha, mass, com, i) in JOINTS {
        toml += &format!(
            "[[joints]]\nkind = \"{kind}\"\ntheta = {theta}\nd = {d}\na = {a}\nalpha = {alpha}\n\
             [joints.link]\nmass = {mass}\ncom = [{}, {}, {}]\n\
             inertia = {{ xx = {}, yy = {}, zz = {}, xy = {}, xz = {}, yz = {} }}\n{MOTOR}",
            com[0], com[1], com[2], i[0], i[1], i[2], i[3], i[4], i[5]
        );
    }
    RobotDescription::from_toml_str(&toml).expect("the general chain is a valid robot")
}

/// Standard DH A_i = Rz(θ) Tz(d) Tx(a) Rx(α); for a revolute joint θ = offset + q, for a
/// prismatic one d = d + q.
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (ct, st, ca, sa) = (theta.cos(), theta.sin(), alpha.cos(), alpha.sin());
    #[rustfmt::skip]
    let m = Matrix4::new(
        ct, -st * ca, st * sa, a * ct,
        st, ct * ca, -ct * sa, a * st,
        0.0, sa, ca, d,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

/// The pose of every link frame in frame 0.
fn poses(q: &[f64]) -> Vec<Matrix4<f64>> {
    let mut t = Matrix4::identity();
    let mut out = Vec::new();
    for (j, &(kind, theta, d, a, alpha, ..)) in JOINTS.iter().enumerate() {
        let a_i = if kind == "revolute" {
            dh(theta + q[j], d, a, alpha)
        } else {
            dh(theta, d + q[j], a, alpha)
        };
        t *= a_i;
        out.push(t);
    }
    out
}

fn rotation(t: &Matrix4<f64>) -> Matrix3<f64> {
    t.fixed_view::<3, 3>(0, 0).into_owned()
}

fn com_in_base(t: &Matrix4<f64>, com: [f64; 3]) -> Vector3<f64> {
    rotation(t) * Vector3::from(com) + t.fixed_view::<3, 1>(0, 3)
}

/// ½ Σ (m |v_c|² + ωᵀ R I Rᵀ ω) with v_c and ω = vee(Ṙ Rᵀ) by central differences along q̇.
fn kinetic_energy_by_differences(q: &[f64], dq: &[f64]) -> f64 {
    let eps = 1e-6;
    let shifted = |s: f64| -> Vec<f64> { q.iter().zip(dq).map(|(q, v)| q + s * v).collect() };
    let (plus, minus, mid) = (poses(&shifted(eps)), poses(&shifted(-eps)), poses(q));
    let mut t = 0.0;
    for (i, &(.., mass, com, inertia)) in JOINTS.iter().enumerate() {
        let v = (com_in_base(&plus[i], com) - com_in_base(&minus[i], com)) / (2.0 * eps);
        let r = rotation(&mid[i]);
        let w = (rotation(&plus[i]) - rotation(&minus[i])) / (2.0 * eps) * r.transpose();
        let omega = Vector3::new(
            w[(2, 1)] - w[(1, 2)],
            w[(0, 2)] - w[(2, 0)],
            w[(1, 0)] - w[(0, 1)],
        ) / 2.0;
        let [xx, yy, zz, xy, xz, yz] = inertia;
        let i_link = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        t += 0.5 * mass * v.norm_squared()
            + 0.5 * (omega.transpose() * r * i_link * r.transpose() * omega)[0];
    }
    t
}

const CONFIGURATIONS: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [0.8, 0.15, -1.3], [-2.1, -0.05, 2.6]];

#[test]
fn mass_matrix_equals_the_columns_of_inverse_dynamics() {
    let robot = Robot::new(description()).unwrap();
    let mut ws = Workspace::new(&robot);
    for q in CONFIGURATIONS {
        let d = crba(&robot, &mut ws, &q).clone();
        let bias = rnea(&robot, &mut ws, &q, &[0.0; 3], &[0.0; 3]).clone();
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            let col = rnea(&robot, &mut ws, &q, &[0.0; 3], &e) - &bias;
            for i in 0..3 {
                assert!(
                    (d[(i, j)] - col[i]).abs() < 1e-12,
                    "q = {q:?}: D[{i}][{j}] = {} but inverse dynamics gives {}",
                    d[(i, j)],
                    col[i]
                );
            }
        }
    }
}

#[test]
fn kinetic_energy_of_the_mass_matrix_equals_the_link_velocities() {
    let robot = Robot::new(description()).unwrap();
    let mut ws = Workspace::new(&robot);
    let dq = [0.7, -0.4, 1.1];
    for q in CONFIGURATIONS {
        let d = crba(&robot, &mut ws, &q).clone();
        let mut t = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                t += 0.5 * dq[i] * d[(i, j)] * dq[j];
            }
        }
        let reference = kinetic_energy_by_differences(&q, &dq);
        assert!(
            (t - reference).abs() < 1e-8 * reference.max(1.0),
            "q = {q:?}: ½ q̇ᵀ D q̇ = {t}, from the link velocities {reference}"
        );
    }
}

/// ∂τ/∂q and ∂τ/∂q' against 5-point central differences of `rnea` (h = 5e-4, truncation O(h⁴)),
/// relative to the pair's largest entry, at moving states of the general chain.
#[test]
fn rnea_derivatives_match_differences_of_inverse_dynamics() {
    let robot = Robot::new(description()).unwrap();
    let mut ws = Workspace::new(&robot);
    let mut derivatives = flexible_robot::RneaDerivatives::new(&robot);
    let (dq, ddq) = ([0.7, -0.4, 1.1], [-1.3, 0.8, 2.1]);
    let h = 5e-4;
    for q in CONFIGURATIONS {
        let (jq, jv) = rnea_derivatives(&robot, &mut derivatives, &q, &dq, &ddq).unwrap();
        let scale = jq.amax().max(jv.amax());
        for j in 0..3 {
            for velocity in [false, true] {
                let mut at = |s: f64| {
                    let (mut qs, mut dqs) = (q, dq);
                    if velocity {
                        dqs[j] += s;
                    } else {
                        qs[j] += s;
                    }
                    rnea(&robot, &mut ws, &qs, &dqs, &ddq).clone()
                };
                let column = ((at(h) - at(-h)) * 8.0 - (at(2.0 * h) - at(-2.0 * h))) / (12.0 * h);
                let analytic = if velocity { jv.column(j) } else { jq.column(j) };
                let worst = (analytic - &column).amax();
                assert!(
                    worst < 1e-10 * scale,
                    "q = {q:?}, column {j} (velocity: {velocity}): {analytic} vs {column}"
                );
            }
        }
    }
}
