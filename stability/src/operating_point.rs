//! The plant linearised about the start of the trajectory (docs/MODEL.md §1 equilibrium start, §6).

use flexible_robot::{FlexibleJointPlant, IntegratorSettings, Robot};
use nalgebra::DMatrix;

use crate::Error;

/// The plant of eqs. (1)–(6) at rest in static equilibrium at q0 under its holding voltage, and
/// its linearisation there: δx' = A δx + B δv.
///
/// Linearised from the Rust plant model ([`flexible_robot::FlexibleJointPlant`], the same code
/// the Plant FMU runs) by its analytic [`FlexibleJointPlant::linearize`] (RNEA derivatives).
#[derive(Debug, Clone)]
pub struct OperatingPoint {
    /// Joint positions q0 of the equilibrium (the trajectory's start, docs/MODEL.md §3: q_start = 0).
    pub q0: Vec<f64>,
    /// x0 = (q0, 0, (q0 + g(q0)/K)/r, 0, r g(q0)/Km) of docs/MODEL.md §1.
    pub x0: Vec<f64>,
    /// The holding voltage v0 = R r g(q0)/Km; near zero error the DAFC supplies it as ŷ5* (the
    /// Z–Z rule's centre), so δv = δŷ5.
    pub v0: Vec<f64>,
    /// max |f(x0, v0)|: how well x0 is an equilibrium (≈ 0 up to rounding).
    pub residual: f64,
    /// A = ∂f/∂x at (x0, v0), 5n × 5n, state order of [`flexible_robot::StateBlock`].
    pub a: DMatrix<f64>,
    /// B = ∂f/∂v, 5n × n.
    pub b: DMatrix<f64>,
}

impl OperatingPoint {
    /// The equilibrium at `q0` (docs/MODEL.md §1) and the plant's linearisation there.
    pub fn equilibrium(robot: Robot, q0: &[f64]) -> Result<Self, Error> {
        let n = robot.joint_count();
        if q0.len() != n {
            return Err(Error::StartCount {
                expected: n,
                got: q0.len(),
            });
        }
        let mut plant = FlexibleJointPlant::new(robot, IntegratorSettings::default())?;
        plant.set_initial_state_at_equilibrium(q0)?;
        let x0 = plant.state().x.as_slice().to_vec();
        let v0 = plant.holding_voltage(q0)?.as_slice().to_vec();
        let phi0 = vec![0.0; n];
        let mut f = vec![0.0; 5 * n];
        plant.derivatives(&x0, &v0, &phi0, &mut f)?;
        let residual = f.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        let lin = plant.linearize(&x0, &v0, &phi0)?;
        for (what, m) in [("A", &lin.a), ("B", &lin.b)] {
            if let Some((k, &value)) = m.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(Error::NonFiniteLinearisation {
                    what,
                    row: k % m.nrows(),
                    col: k / m.nrows(),
                    value,
                });
            }
        }
        Ok(Self {
            q0: q0.to_vec(),
            x0,
            v0,
            residual,
            a: lin.a,
            b: lin.b,
        })
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.q0.len()
    }
}
