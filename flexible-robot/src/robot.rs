//! `Robot`: the validated constants of a flexible-joint serial robot (Pinocchio's "model").

use nalgebra::{DVector, Vector3};

use crate::description::{JointKind, RobotDescription};
use crate::dynamics::Symmetric3;
use crate::{Error, Workspace};

/// Kinematic and inertial constants of joint/link i, precomputed from the DH row.
#[derive(Debug, Clone)]
pub(crate) struct Link {
    pub(crate) kind: JointKind,
    /// θ_i offset (revolute) or constant (prismatic), rad.
    pub(crate) theta: f64,
    /// d_i offset (prismatic) or constant (revolute), m.
    pub(crate) d: f64,
    /// a_i, m.
    pub(crate) a: f64,
    pub(crate) sin_alpha: f64,
    pub(crate) cos_alpha: f64,
    /// sin θ, cos θ of the constant θ of a prismatic joint.
    pub(crate) sin_theta: f64,
    pub(crate) cos_theta: f64,
    /// Joint axis z_{i−1} in frame i: Rx(−α) e_z = (0, sin α, cos α).
    pub(crate) axis: Vector3<f64>,
    /// α_i = 0 exactly (sin α = 0, cos α = 1): R_i = Rz(θ_i), so the Rx(α) half of every
    /// rotation by R_i, which would multiply by 1 and 0, is skipped (the same numbers).
    pub(crate) plain: bool,
    /// For a revolute joint, the constants p*_i = (a_i, d_i sin α_i, d_i cos α_i) (O_{i−1} →
    /// O_i in frame i) and z × p*_i (the linear part of its motion subspace).
    pub(crate) pstar: Vector3<f64>,
    pub(crate) s_v: Vector3<f64>,
    /// m_i, kg.
    pub(crate) mass: f64,
    /// r_ci, centre of mass in frame i.
    pub(crate) com: Vector3<f64>,
    /// First moment h_i = m_i r_ci.
    pub(crate) first_moment: Vector3<f64>,
    /// Inertia tensor about the origin O_i of frame i: I_c − m [r_c]×².
    pub(crate) inertia_origin: Symmetric3,
}

/// Diagonal motor/transmission matrices of eqs. (1)–(4), one entry per joint.
#[derive(Debug, Clone)]
pub struct MotorParameters {
    /// J: rotor inertia (kg m²).
    pub rotor_inertia: DVector<f64>,
    /// B: rotor damping (N m s/rad).
    pub rotor_damping: DVector<f64>,
    /// r: gear reduction.
    pub gear_ratio: DVector<f64>,
    /// K: joint stiffness (N m/rad or N/m).
    pub joint_stiffness: DVector<f64>,
    /// R: armature resistance (Ω).
    pub armature_resistance: DVector<f64>,
    /// L: armature inductance (H).
    pub armature_inductance: DVector<f64>,
    /// Kb: back-emf constant (V s/rad).
    pub back_emf_constant: DVector<f64>,
    /// Km: torque constant (N m/A).
    pub torque_constant: DVector<f64>,
    /// v_max: voltage limit (V), informational.
    pub v_max: DVector<f64>,
}

/// A validated robot: DH chain, link inertias, motors and gravity (the constants only; all
/// buffers live in a [`Workspace`]).
#[derive(Debug, Clone)]
pub struct Robot {
    pub(crate) description: RobotDescription,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) links: Vec<Link>,
    pub(crate) motors: MotorParameters,
}

impl Robot {
    /// Validates the description and precomputes the constants.
    pub fn new(description: RobotDescription) -> Result<Self, Error> {
        description.validate()?;
        let links = description
            .joints
            .iter()
            .map(|j| {
                let com = Vector3::from(j.link.com);
                let inertia_com = j.link.inertia.matrix();
                let skew = com.cross_matrix();
                let (sin_alpha, cos_alpha) = (libm::sin(j.alpha), libm::cos(j.alpha));
                let axis = Vector3::new(0.0, sin_alpha, cos_alpha);
                let pstar = Vector3::new(j.a, j.d * sin_alpha, j.d * cos_alpha);
                Link {
                    kind: j.kind,
                    theta: j.theta,
                    d: j.d,
                    a: j.a,
                    sin_alpha,
                    cos_alpha,
                    sin_theta: libm::sin(j.theta),
                    cos_theta: libm::cos(j.theta),
                    axis,
                    plain: sin_alpha == 0.0 && cos_alpha == 1.0,
                    pstar,
                    s_v: axis.cross(&pstar),
                    mass: j.link.mass,
                    com,
                    first_moment: com * j.link.mass,
                    inertia_origin: Symmetric3::from_matrix(
                        &(inertia_com - skew * skew * j.link.mass),
                    ),
                }
            })
            .collect();
        let per_joint = |f: &dyn Fn(&crate::description::MotorDescription) -> f64| {
            DVector::from_iterator(
                description.joints.len(),
                description.joints.iter().map(|j| f(&j.motor)),
            )
        };
        let motors = MotorParameters {
            rotor_inertia: per_joint(&|m| m.rotor_inertia),
            rotor_damping: per_joint(&|m| m.rotor_damping),
            gear_ratio: per_joint(&|m| m.gear_ratio),
            joint_stiffness: per_joint(&|m| m.joint_stiffness),
            armature_resistance: per_joint(&|m| m.armature_resistance),
            armature_inductance: per_joint(&|m| m.armature_inductance),
            back_emf_constant: per_joint(&|m| m.back_emf_constant),
            torque_constant: per_joint(&|m| m.torque_constant),
            v_max: per_joint(&|m| m.v_max),
        };
        Ok(Self {
            gravity: Vector3::from(description.gravity),
            description,
            links,
            motors,
        })
    }

    /// The paper's SCARA (docs/MODEL.md §1), the default robot.
    pub fn scara() -> Self {
        Self::new(RobotDescription::scara()).expect("shipped SCARA is valid")
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.links.len()
    }

    /// The description this robot was built from.
    pub fn description(&self) -> &RobotDescription {
        &self.description
    }

    /// Gravity in frame 0 (m/s²).
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// The diagonal motor matrices J, B, r, K, R, L, Kb, Km (and v_max).
    pub fn motors(&self) -> &MotorParameters {
        &self.motors
    }

    /// A workspace sized for this robot (allocates; do it once).
    pub fn workspace(&self) -> Workspace {
        Workspace::new(self)
    }
}
