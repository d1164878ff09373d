//! Small robots built in code for the tests.

use crate::Robot;
use crate::description::*;

/// Every shipped robot ([`RobotDescription::SHIPPED`]), built.
pub(crate) fn shipped_robots() -> Vec<Robot> {
    RobotDescription::SHIPPED
        .iter()
        .map(|name| Robot::new(RobotDescription::shipped(name).unwrap()).unwrap())
        .collect()
}

/// Deterministic pseudo-random numbers in [−scale, scale) (a 64-bit LCG; no dev-dependency).
pub(crate) fn sample(seed: &mut u64, len: usize, scale: f64) -> Vec<f64> {
    (0..len)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            scale * (((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0)
        })
        .collect()
}

/// docs/MODEL.md §1 motor (Table 3) with stiffness K.
pub(crate) fn spec_motor(k: f64) -> MotorDescription {
    MotorDescription {
        rotor_inertia: 0.0002,
        rotor_damping: 0.001,
        gear_ratio: 0.01,
        joint_stiffness: k,
        armature_resistance: 1.6,
        armature_inductance: 0.001,
        back_emf_constant: 0.26,
        torque_constant: 0.26,
        v_max: 42.0,
    }
}

/// A planar revolute link of length `l` along x_i with its centre of mass `lc` from the
/// joint and inertia `izz` about the centre of mass (axis z).
pub(crate) fn planar_link(l: f64, lc: f64, mass: f64, izz: f64) -> JointDescription {
    JointDescription {
        kind: JointKind::Revolute,
        theta: 0.0,
        d: 0.0,
        a: l,
        alpha: 0.0,
        link: LinkDescription {
            mass,
            // Frame i sits at the far end of the link: the centre is lc − l along x_i.
            com: [lc - l, 0.0, 0.0],
            inertia: InertiaDescription {
                xx: 0.0,
                yy: izz,
                zz: izz,
                xy: 0.0,
                xz: 0.0,
                yz: 0.0,
            },
        },
        motor: spec_motor(750.0),
    }
}

/// A vertical-plane arm of planar links: joint axes along z0, gravity along −y0.
pub(crate) fn planar_arm(links: Vec<JointDescription>, g: f64) -> RobotDescription {
    RobotDescription {
        name: "planar arm".to_owned(),
        gravity: [0.0, -g, 0.0],
        joints: links,
        max_internal_step: None,
    }
}

/// Asserts |a_i − b_i| ≤ abs + rel · max(|a_i|, |b_i|) elementwise.
#[track_caller]
pub(crate) fn assert_close(a: &[f64], b: &[f64], abs: f64, rel: f64) {
    assert_eq!(a.len(), b.len(), "lengths differ");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = abs + rel * x.abs().max(y.abs());
        assert!(
            (x - y).abs() <= tol,
            "element {i}: {x} vs {y} (|Δ| = {:e} > {tol:e})",
            (x - y).abs()
        );
    }
}
