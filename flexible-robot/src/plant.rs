//! The 5n-state flexible-joint plant of eqs. (1)–(6) (docs/MODEL.md §1).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::dynamics::{self, RneaDerivatives, Workspace};
use crate::exponential::ExponentialRk4;
use crate::integrator::{self, IntegrationMethod, IntegratorBuffers, IntegratorSettings};
use crate::{Error, Robot};

/// The five blocks of the state vector x of eq. (6), each n long, in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateBlock {
    /// x1 = q: joint positions (rad or m).
    Q = 0,
    /// x2 = q': joint velocities.
    Dq = 1,
    /// x3 = θm: rotor angles (rad).
    ThetaM = 2,
    /// x4 = θm': rotor velocities (rad/s).
    DthetaM = 3,
    /// x5 = Ia: armature currents (A).
    Ia = 4,
}

impl StateBlock {
    /// All blocks in state order.
    pub const ALL: [StateBlock; 5] = [
        StateBlock::Q,
        StateBlock::Dq,
        StateBlock::ThetaM,
        StateBlock::DthetaM,
        StateBlock::Ia,
    ];

    /// The block's name in this crate, that of its accessor on [`FlexibleJointPlant`]: `q`, `dq`,
    /// `theta_m`, `dtheta_m`, `i_a` (used in error messages).
    pub fn name(self) -> &'static str {
        match self {
            StateBlock::Q => "q",
            StateBlock::Dq => "dq",
            StateBlock::ThetaM => "theta_m",
            StateBlock::DthetaM => "dtheta_m",
            StateBlock::Ia => "i_a",
        }
    }

    /// Offset of the block in x for an n-joint robot.
    pub fn offset(self, n: usize) -> usize {
        self as usize * n
    }
}

/// Everything that determines the plant's future: time and the state x of eq. (6),
/// `x = [q, q', θm, θm', Ia]` (5n). The integrators are one-step methods, so there is no
/// other memory. Serialise it to save the plant, [`FlexibleJointPlant::restore`] it to go back:
/// replaying from a restored state is bit-identical.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantState {
    /// Simulation time (s).
    pub time: f64,
    /// x of eq. (6), blocks of [`StateBlock`].
    pub x: DVector<f64>,
}

/// Energy stored in the plant (J), by where it is stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyBreakdown {
    /// ½ q'ᵀ D(q) q'.
    pub link_kinetic: f64,
    /// ½ Σ J θm'².
    pub rotor_kinetic: f64,
    /// ½ Σ K (r θm − q)².
    pub spring: f64,
    /// −Σ m_i gᵀ p_ci(q) (zero at the base origin).
    pub gravitational: f64,
    /// ½ Σ L Ia², the armature inductances' magnetic energy.
    pub magnetic: f64,
}

impl EnergyBreakdown {
    /// Mechanical energy: link and rotor kinetic, spring and gravitational potential.
    pub fn mechanical(&self) -> f64 {
        self.link_kinetic + self.rotor_kinetic + self.spring + self.gravitational
    }

    /// Mechanical plus magnetic energy. Its rate is
    /// `Σ (v − φ) Ia − B θm'² − R Ia² + (Km − Kb) Ia θm'`, so with v = φ = 0 and Km = Kb it
    /// never increases.
    pub fn total(&self) -> f64 {
        self.mechanical() + self.magnetic
    }
}

/// The linearisation ẋ ≈ A (x − x0) + B (v − v0) + f(x0, v0) (analytic, see
/// [`FlexibleJointPlant::linearize`]).
#[derive(Debug, Clone)]
pub struct Linearization {
    /// A = ∂f/∂x (5n × 5n).
    pub a: DMatrix<f64>,
    /// B = ∂f/∂v (5n × n); ∂f/∂φ = −B (eq. (5)).
    pub b: DMatrix<f64>,
}

/// The flexible-joint plant: robot constants, state, integrator settings and all scratch
/// buffers (allocated once in [`new`](Self::new)).
///
/// Inputs v (motor voltages) and φ (voltage disturbances) are held constant over each
/// [`advance`](Self::advance) (zero-order hold, docs/MODEL.md §1).
#[derive(Debug, Clone)]
pub struct FlexibleJointPlant {
    robot: Robot,
    settings: IntegratorSettings,
    state: PlantState,
    ws: Workspace,
    buffers: IntegratorBuffers,
    exponential: ExponentialRk4,
    /// D⁻¹ and D at the current state (n × n; the ETDRK4 link blocks), valid with `ddq`
    /// (D⁻¹ only when also `inverse_valid`: the midpoint treatment does not need it).
    inverse_mass: Vec<f64>,
    inverse_valid: bool,
    mass: Vec<f64>,
    /// Scratch of the midpoint treatment: the predicted midpoint q.
    midpoint_q: Vec<f64>,
    /// τs = K (r θm − q), scratch of the right-hand side.
    spring: DVector<f64>,
    /// Copy of x at the start of an advance, to undo a failed one.
    backup: DVector<f64>,
    /// q'' at the current state, valid when `ddq_valid`. One evaluation of the dynamics at
    /// the current state gives the `ddq` output, D0⁻¹ of the next step and its first ETDRK4
    /// stage; every value is a function of x alone, so using it or recomputing it gives the
    /// same bits.
    ddq: DVector<f64>,
    ddq_valid: bool,
}

/// Why a right-hand-side evaluation failed.
#[derive(Debug, Clone, Copy)]
enum RhsFailure {
    /// D(q) not positive definite: the 0-based Cholesky pivot.
    Singular(usize),
    /// The (stage) state holds a NaN or infinity at this index of x.
    NonFinite(usize, f64),
}

/// q'' of eq. (1) at x: D⁻¹ (τs − C q' − g) with τs = K (r θm − q), into `ws.ddq`.
fn link_acceleration(
    robot: &Robot,
    ws: &mut Workspace,
    spring: &mut DVector<f64>,
    x: &[f64],
    reuse_factor: bool,
) -> Result<(), RhsFailure> {
    let n = robot.joint_count();
    let m = &robot.motors;
    let (q, rest) = x.split_at(n);
    let (dq, rest) = rest.split_at(n);
    let theta_m = &rest[..n];
    // Spring torque of eq. (1): τs = K (r θm − q).
    for i in 0..n {
        spring[i] = m.joint_stiffness[i] * (m.gear_ratio[i] * theta_m[i] - q[i]);
    }
    dynamics::update_kinematics(robot, ws, q);
    if reuse_factor {
        dynamics::forward_dynamics_with_factor(robot, ws, dq, spring.as_slice());
        return Ok(());
    }
    dynamics::forward_dynamics_from_kinematics(robot, ws, dq, spring.as_slice()).map_err(|pivot| {
        // A NaN anywhere ends up as a failed pivot: say which state it came from. A state so
        // large that D(q) overflows (a finite but absurd stage state) is reported as the
        // largest state entry.
        match x.iter().position(|v| !v.is_finite()) {
            Some(index) => RhsFailure::NonFinite(index, x[index]),
            None if ws.mass_matrix.iter().any(|d| !d.is_finite()) => {
                let index = (0..x.len())
                    .max_by(|&a, &b| x[a].abs().total_cmp(&x[b].abs()))
                    .unwrap_or(0);
                RhsFailure::NonFinite(index, x[index])
            }
            None => RhsFailure::Singular(pivot),
        }
    })
}

/// q'', D and, if asked, D⁻¹ at the plant's state x (one kinematics, RNEA, CRBA and
/// Cholesky).
fn evaluate_at_state(
    robot: &Robot,
    ws: &mut Workspace,
    spring: &mut DVector<f64>,
    x: &DVector<f64>,
    ddq: &mut DVector<f64>,
    inverse_mass: Option<&mut [f64]>,
    mass: &mut [f64],
) -> Result<(), RhsFailure> {
    link_acceleration(robot, ws, spring, x.as_slice(), false)?;
    ddq.copy_from(&ws.ddq);
    if let Some(inverse) = inverse_mass {
        dynamics::inverse_mass_matrix_from_factor(ws, inverse);
    }
    mass.copy_from_slice(ws.mass_matrix.as_slice());
    Ok(())
}

/// Right-hand side of eq. (5)/(6): dx = f(x) + b (v − φ). Err(pivot) if D(q) is singular.
fn plant_rhs(
    robot: &Robot,
    ws: &mut Workspace,
    spring: &mut DVector<f64>,
    x: &[f64],
    v: &[f64],
    phi: &[f64],
    dx: &mut [f64],
) -> Result<(), RhsFailure> {
    let n = robot.joint_count();
    link_acceleration(robot, ws, spring, x, false)?;
    let m = &robot.motors;
    let (_, rest) = x.split_at(n);
    let (dq, rest) = rest.split_at(n);
    let (_, rest) = rest.split_at(n);
    let (dtheta_m, i_a) = rest.split_at(n);
    let (dx_q, rest) = dx.split_at_mut(n);
    let (dx_dq, rest) = rest.split_at_mut(n);
    let (dx_theta, rest) = rest.split_at_mut(n);
    let (dx_dtheta, dx_ia) = rest.split_at_mut(n);
    dx_q.copy_from_slice(dq);
    // Eq. (1): q'' = D⁻¹ (τs − C q' − g).
    dx_dq.copy_from_slice(ws.ddq.as_slice());
    dx_theta.copy_from_slice(dtheta_m);
    for i in 0..n {
        // Eqs. (2)+(4): J θm'' + B θm' + r K (r θm − q) = Km Ia.
        dx_dtheta[i] = (m.torque_constant[i] * i_a[i]
            - m.rotor_damping[i] * dtheta_m[i]
            - m.gear_ratio[i] * spring[i])
            / m.rotor_inertia[i];
        // Eq. (3): L Ia' + R Ia + Kb θm' + φ = v.
        dx_ia[i] = (v[i]
            - phi[i]
            - m.armature_resistance[i] * i_a[i]
            - m.back_emf_constant[i] * dtheta_m[i])
            / m.armature_inductance[i];
    }
    Ok(())
}

impl FlexibleJointPlant {
    /// A plant at t = 0 in the default initial state (everything zero, docs/MODEL.md §1).
    pub fn new(robot: Robot, settings: IntegratorSettings) -> Result<Self, Error> {
        settings.validate()?;
        let n = robot.joint_count();
        let ws = Workspace::new(&robot);
        Ok(Self {
            settings,
            state: PlantState {
                time: 0.0,
                x: DVector::zeros(5 * n),
            },
            ws,
            buffers: IntegratorBuffers::new(5 * n),
            exponential: ExponentialRk4::new(&robot),
            inverse_mass: vec![0.0; n * n],
            inverse_valid: false,
            mass: vec![0.0; n * n],
            midpoint_q: vec![0.0; n],
            spring: DVector::zeros(n),
            backup: DVector::zeros(5 * n),
            ddq: DVector::zeros(n),
            ddq_valid: false,
            robot,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.robot.joint_count()
    }

    /// The integrator settings.
    pub fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    /// Changes the integrator settings (takes effect at the next [`advance`](Self::advance)).
    pub fn set_settings(&mut self, settings: IntegratorSettings) -> Result<(), Error> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The complete state (time and x); clone or serialise it to save the plant.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Restores a state saved with [`state`](Self::state). Replaying from it is bit-identical.
    pub fn restore(&mut self, state: &PlantState) -> Result<(), Error> {
        check_len("state.x", 5 * self.joint_count(), state.x.len())?;
        self.state.time = state.time;
        self.state.x.copy_from(&state.x);
        self.ddq_valid = false;
        Ok(())
    }

    /// Diagnostics: how many times the exponential integrator recomputed a joint's
    /// coefficients (they are cached while the rounded link inertia and the step stay).
    pub fn coefficient_recomputations(&self) -> u64 {
        self.exponential.recomputations()
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// Sets the simulation time (s) without touching x.
    pub fn set_time(&mut self, time: f64) {
        self.state.time = time;
    }

    /// Sets x block by block (each slice n long): q, q', θm, θm', Ia.
    pub fn set_state(
        &mut self,
        q: &[f64],
        dq: &[f64],
        theta_m: &[f64],
        dtheta_m: &[f64],
        i_a: &[f64],
    ) -> Result<(), Error> {
        let n = self.joint_count();
        for (block, values) in StateBlock::ALL.iter().zip([q, dq, theta_m, dtheta_m, i_a]) {
            check_len(block.name(), n, values.len())?;
            let o = block.offset(n);
            self.state.x.as_mut_slice()[o..o + n].copy_from_slice(values);
        }
        self.ddq_valid = false;
        Ok(())
    }

    /// Sets the whole x of eq. (6) (5n long).
    pub fn set_state_vector(&mut self, x: &[f64]) -> Result<(), Error> {
        check_len("x", 5 * self.joint_count(), x.len())?;
        self.state.x.as_mut_slice().copy_from_slice(x);
        self.ddq_valid = false;
        Ok(())
    }

    /// The default initial state of docs/MODEL.md §1: everything zero.
    pub fn set_initial_state_at_rest(&mut self) {
        self.state.x.fill(0.0);
        self.ddq_valid = false;
    }

    /// The static equilibrium at q0 (docs/MODEL.md §1): q = q0, θm = (q0 + g(q0)/K)/r,
    /// Ia = r g(q0)/Km, velocities zero. It stays at rest only under the
    /// [`holding_voltage`](Self::holding_voltage) (with φ = 0).
    pub fn set_initial_state_at_equilibrium(&mut self, q0: &[f64]) -> Result<(), Error> {
        let n = self.joint_count();
        check_len("q0", n, q0.len())?;
        self.require_torque_constant()?;
        let g = dynamics::gravity_vector(&self.robot, &mut self.ws, q0);
        let m = &self.robot.motors;
        let x = self.state.x.as_mut_slice();
        x.fill(0.0);
        for i in 0..n {
            x[i] = q0[i];
            x[2 * n + i] = (q0[i] + g[i] / m.joint_stiffness[i]) / m.gear_ratio[i];
            x[4 * n + i] = m.gear_ratio[i] * g[i] / m.torque_constant[i];
        }
        self.ddq_valid = false;
        Ok(())
    }

    /// The voltage that holds the static equilibrium at q0 (with φ = 0):
    /// v = R Ia(0) + Kb θm'(0) = R r g(q0)/Km (eq. (3) at rest). A motor with Km = 0 exerts no
    /// torque, so no voltage holds its joint: its entry is 0 (and
    /// [`set_initial_state_at_equilibrium`](Self::set_initial_state_at_equilibrium) refuses such
    /// a robot). The one computation of the holding voltage: the plant FMU's `v_hold[i]` and the
    /// default of its inputs `v[i]`, and the stability analysis' operating point use it.
    pub fn holding_voltage(&mut self, q0: &[f64]) -> Result<DVector<f64>, Error> {
        check_len("q0", self.joint_count(), q0.len())?;
        let g = dynamics::gravity_vector(&self.robot, &mut self.ws, q0);
        let m = &self.robot.motors;
        Ok(DVector::from_fn(g.len(), |i, _| {
            if m.torque_constant[i] > 0.0 {
                m.armature_resistance[i] * m.gear_ratio[i] * g[i] / m.torque_constant[i]
            } else {
                0.0
            }
        }))
    }

    fn require_torque_constant(&self) -> Result<(), Error> {
        match self
            .robot
            .motors
            .torque_constant
            .iter()
            .find(|&&km| km <= 0.0)
        {
            Some(&km) => Err(Error::InvalidSetting {
                setting: "Km",
                value: km,
                reason: "must be positive for a static equilibrium to exist under load",
            }),
            None => Ok(()),
        }
    }

    /// Right-hand side of eq. (5): dx = f(x) + b (v − φ), for any x (not the plant's own).
    pub fn derivatives(
        &mut self,
        x: &[f64],
        v: &[f64],
        phi: &[f64],
        dx: &mut [f64],
    ) -> Result<(), Error> {
        let n = self.joint_count();
        check_len("x", 5 * n, x.len())?;
        check_len("dx", 5 * n, dx.len())?;
        check_len("v", n, v.len())?;
        check_len("phi", n, phi.len())?;
        let time = self.state.time;
        plant_rhs(&self.robot, &mut self.ws, &mut self.spring, x, v, phi, dx)
            .map_err(|failure| rhs_error(failure, time, n))
    }

    /// Integrates over one communication step of length `h` (s) with v and φ held (ZOH), in
    /// [`IntegratorSettings::internal_steps`] equal internal steps.
    ///
    /// Errors if a state turns NaN/infinite (naming it, e.g. `dq[4]`) or D(q) is singular;
    /// the plant is then left exactly as it was before the call.
    pub fn advance(&mut self, h: f64, v: &[f64], phi: &[f64]) -> Result<(), Error> {
        let n = self.joint_count();
        check_len("v", n, v.len())?;
        check_len("phi", n, phi.len())?;
        for (name, values) in [("v", v), ("phi", phi)] {
            if let Some(i) = values.iter().position(|u| !u.is_finite()) {
                return Err(Error::NotFinite {
                    field: format!("{name}[{}]", i + 1),
                    value: values[i],
                });
            }
        }
        if !(h.is_finite() && h >= 0.0) {
            return Err(Error::InvalidSetting {
                setting: "communication step",
                value: h,
                reason: "must be finite and not negative",
            });
        }
        if h == 0.0 {
            return Ok(());
        }
        let steps = self.settings.internal_steps(h);
        let dt = h / steps as f64;
        let t0 = self.state.time;
        let Self {
            robot,
            ws,
            buffers,
            exponential,
            inverse_mass,
            inverse_valid,
            mass,
            midpoint_q,
            spring,
            state,
            settings,
            backup,
            ddq,
            ddq_valid,
            ..
        } = self;
        let exponential_method = settings.method == IntegrationMethod::ExponentialRk4;
        // Modes the internal step does not resolve get the midpoint treatment: the modes are
        // remade at every internal step, at its predicted midpoint (src/exponential.rs,
        // `Midpoint`); otherwise they are made once, from D0 = D(q_k), frozen over this step.
        let midpoint = exponential_method && exponential.needs_midpoint(dt);
        if exponential_method {
            // The evaluation at the current state (which also gives the first stage), with
            // D0⁻¹ only where the modes are made from it.
            if !*ddq_valid || !(midpoint || *inverse_valid) {
                let inverse = (!midpoint).then_some(&mut inverse_mass[..]);
                evaluate_at_state(robot, ws, spring, &state.x, ddq, inverse, mass)
                    .map_err(|failure| rhs_error(failure, t0, n))?;
                *ddq_valid = true;
                *inverse_valid = !midpoint;
            }
            if !midpoint {
                exponential.prepare(inverse_mass, h, dt);
            }
        }
        backup.copy_from(&state.x);
        let x = state.x.as_mut_slice();
        for k in 0..steps {
            let t_end = t0 + (k + 1) as f64 * dt;
            let stepped = match settings.method {
                IntegrationMethod::ExponentialRk4 if midpoint => (|| {
                    // q''_n and D_n: the state's (k = 0) or, later, from the factor of the
                    // previous step's stage c, at the same time (as for stage b).
                    if k == 0 {
                        exponential.start_mass_mut().copy_from_slice(mass);
                    } else {
                        link_acceleration(robot, ws, spring, x, true)?;
                        ddq.copy_from(&ws.ddq);
                        exponential.start_from_stage_c();
                    }
                    for i in 0..n {
                        midpoint_q[i] = x[i] + 0.5 * dt * x[n + i] + 0.125 * dt * dt * ddq[i];
                    }
                    dynamics::factor_mass_matrix(robot, ws, midpoint_q)
                        .map_err(RhsFailure::Singular)?;
                    dynamics::inverse_mass_matrix_from_factor(ws, exponential.mid_inverse_mut());
                    exponential.prepare_midpoint(ws.mass_matrix.as_slice(), h, dt);
                    exponential.step(x, v, phi, Some(ddq.as_slice()), |x, out, reuse, mass| {
                        link_acceleration(robot, ws, spring, x, reuse)?;
                        out.copy_from_slice(ws.ddq.as_slice());
                        if let Some(mass) = mass {
                            mass.copy_from_slice(ws.mass_matrix.as_slice());
                        }
                        Ok(())
                    })
                })(),
                IntegrationMethod::ExponentialRk4 => {
                    let first = (k == 0).then_some(ddq.as_slice());
                    exponential.step(x, v, phi, first, |x, ddq, reuse, _| {
                        link_acceleration(robot, ws, spring, x, reuse)?;
                        ddq.copy_from_slice(ws.ddq.as_slice());
                        Ok(())
                    })
                }
                method => integrator::step(method, buffers, x, dt, |x, dx| {
                    plant_rhs(robot, ws, spring, x, v, phi, dx)
                }),
            };
            let failure = match stepped {
                Err(failure) => Some(rhs_error(failure, t_end, n)),
                Ok(()) => x.iter().position(|value| !value.is_finite()).map(|index| {
                    Error::NonFiniteState {
                        state: state_name(index, n),
                        value: x[index],
                        time: t_end,
                    }
                }),
            };
            if let Some(error) = failure {
                x.copy_from_slice(backup.as_slice());
                // The midpoint treatment uses `ddq` as scratch after the first internal step.
                *ddq_valid = false;
                return Err(error);
            }
        }
        state.time = t0 + h;
        self.ddq_valid = false;
        Ok(())
    }

    fn block(&self, block: StateBlock) -> &[f64] {
        let n = self.joint_count();
        let o = block.offset(n);
        &self.state.x.as_slice()[o..o + n]
    }

    /// q: joint positions (rad or m), docs/MODEL.md §7 `q[i]`.
    pub fn q(&self) -> &[f64] {
        self.block(StateBlock::Q)
    }

    /// q': joint velocities, `dq[i]`.
    pub fn dq(&self) -> &[f64] {
        self.block(StateBlock::Dq)
    }

    /// θm: rotor angles (rad), `theta_m[i]`.
    pub fn theta_m(&self) -> &[f64] {
        self.block(StateBlock::ThetaM)
    }

    /// θm': rotor velocities (rad/s), `dtheta_m[i]`.
    pub fn dtheta_m(&self) -> &[f64] {
        self.block(StateBlock::DthetaM)
    }

    /// Ia: armature currents (A), `i_a[i]`.
    pub fn armature_current(&self) -> &[f64] {
        self.block(StateBlock::Ia)
    }

    /// Spring torque of joint i (0-based): τs_i = K_i (r_i θm_i − q_i) (N m or N), `tau_s[i]`.
    pub fn spring_torque(&self, joint: usize) -> f64 {
        let m = &self.robot.motors;
        m.joint_stiffness[joint] * (m.gear_ratio[joint] * self.theta_m()[joint] - self.q()[joint])
    }

    /// q'' at the current state from eq. (1): D⁻¹ (τs − C q' − g), `ddq[i]`. It does not
    /// depend on the inputs. Computed on first use after a state change, then cached.
    pub fn ddq(&mut self) -> Result<&[f64], Error> {
        if !self.ddq_valid {
            // D0⁻¹ for the next step unless a full internal step gets the midpoint treatment
            // (`advance` computes it if a shorter step needs it after all).
            let midpoint = self.settings.method == IntegrationMethod::ExponentialRk4
                && self
                    .exponential
                    .needs_midpoint(self.settings.max_internal_step);
            let inverse = (!midpoint).then_some(&mut self.inverse_mass[..]);
            evaluate_at_state(
                &self.robot,
                &mut self.ws,
                &mut self.spring,
                &self.state.x,
                &mut self.ddq,
                inverse,
                &mut self.mass,
            )
            .map_err(|failure| rhs_error(failure, self.state.time, self.joint_count()))?;
            self.ddq_valid = true;
            self.inverse_valid = !midpoint;
        }
        Ok(self.ddq.as_slice())
    }

    /// Energy stored in the plant at the current state.
    pub fn energy(&mut self) -> EnergyBreakdown {
        let n = self.joint_count();
        let x = self.state.x.as_slice();
        let (q, dq) = (&x[..n], &x[n..2 * n]);
        let link_kinetic = dynamics::kinetic_energy(&self.robot, &mut self.ws, q, dq);
        let gravitational = dynamics::potential_energy(&self.robot, &mut self.ws, q);
        let m = &self.robot.motors;
        let (mut rotor_kinetic, mut spring, mut magnetic) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (theta, dtheta, ia) = (x[2 * n + i], x[3 * n + i], x[4 * n + i]);
            rotor_kinetic += 0.5 * m.rotor_inertia[i] * dtheta * dtheta;
            let deflection = m.gear_ratio[i] * theta - q[i];
            spring += 0.5 * m.joint_stiffness[i] * deflection * deflection;
            magnetic += 0.5 * m.armature_inductance[i] * ia * ia;
        }
        EnergyBreakdown {
            link_kinetic,
            rotor_kinetic,
            spring,
            gravitational,
            magnetic,
        }
    }

    /// Total (mechanical + magnetic) energy at the current state, see [`EnergyBreakdown::total`].
    pub fn total_energy(&mut self) -> f64 {
        self.energy().total()
    }

    /// Linearisation of eq. (5) at (x0, v0, φ0): A = ∂f/∂x, B = ∂f/∂v, analytically.
    ///
    /// The link rows come from q'' = D⁻¹ (τs − C q' − g), i.e. RNEA(q, q', q'') = τs with
    /// τs = K (r θm − q): differentiating at the actual q'' (q'' held, D ∂q'' its change),
    /// * ∂q''/∂q = D⁻¹ (∂τs/∂q − ∂RNEA/∂q) = −D⁻¹ (K + ∂RNEA/∂q),
    /// * ∂q''/∂q' = −D⁻¹ ∂RNEA/∂q', ∂q''/∂θm = D⁻¹ K r,
    ///
    /// with ∂RNEA/∂q, ∂RNEA/∂q' from [`RneaDerivatives`](crate::RneaDerivatives) (analytic) and
    /// D⁻¹ from the Cholesky factor of D(q0). The rows of q, θm (identities), of θm'' (eqs. (2)+(4):
    /// J θm'' = Km Ia − B θm' − r K (r θm − q)) and of Ia' (eq. (3): L Ia' = v − φ − R Ia − Kb θm')
    /// are linear, their entries exact; B is L⁻¹ in the Ia rows. φ0 enters f only additively
    /// (∂f/∂φ = −B), so A does not depend on it. Allocates (not for the hot path).
    ///
    /// Errors as [`derivatives`](Self::derivatives) where it would (non-finite x0, D(q0) singular).
    pub fn linearize(
        &mut self,
        x0: &[f64],
        v0: &[f64],
        phi0: &[f64],
    ) -> Result<Linearization, Error> {
        let n = self.joint_count();
        check_len("x", 5 * n, x0.len())?;
        check_len("v", n, v0.len())?;
        check_len("phi", n, phi0.len())?;
        let time = self.state.time;
        // q'' at x0 and the Cholesky factor of D(q0).
        link_acceleration(&self.robot, &mut self.ws, &mut self.spring, x0, false)
            .map_err(|failure| rhs_error(failure, time, n))?;
        let ddq = self.ws.ddq.clone();
        let mut inverse_mass = vec![0.0; n * n];
        dynamics::inverse_mass_matrix_from_factor(&self.ws, &mut inverse_mass);
        let d_inv = DMatrix::from_column_slice(n, n, &inverse_mass);
        let (q, dq) = (&x0[..n], &x0[n..2 * n]);
        let mut derivatives = RneaDerivatives::new(&self.robot);
        derivatives.set_point(&self.robot, q, dq, Some(ddq.as_slice()), true)?;
        let (dtau_dq, dtau_dv) = derivatives.jacobians(&self.robot)?;
        let m = &self.robot.motors;
        let k = DMatrix::from_diagonal(&m.joint_stiffness);
        let kr = DMatrix::from_diagonal(&m.joint_stiffness.component_mul(&m.gear_ratio));
        let mut a = DMatrix::zeros(5 * n, 5 * n);
        let (q_, dq_, th, dth, ia) = (0, n, 2 * n, 3 * n, 4 * n);
        let identity = DMatrix::<f64>::identity(n, n);
        a.view_mut((q_, dq_), (n, n)).copy_from(&identity);
        a.view_mut((th, dth), (n, n)).copy_from(&identity);
        a.view_mut((dq_, q_), (n, n))
            .copy_from(&(-(&d_inv * (k + dtau_dq))));
        a.view_mut((dq_, dq_), (n, n))
            .copy_from(&(-(&d_inv * dtau_dv)));
        a.view_mut((dq_, th), (n, n)).copy_from(&(&d_inv * kr));
        let mut b = DMatrix::zeros(5 * n, n);
        for i in 0..n {
            let (j, l) = (m.rotor_inertia[i], m.armature_inductance[i]);
            let (r, k) = (m.gear_ratio[i], m.joint_stiffness[i]);
            // J θm'' = Km Ia − B θm' − r K (r θm − q).
            a[(dth + i, q_ + i)] = r * k / j;
            a[(dth + i, th + i)] = -(r * r * k) / j;
            a[(dth + i, dth + i)] = -m.rotor_damping[i] / j;
            a[(dth + i, ia + i)] = m.torque_constant[i] / j;
            // L Ia' = v − φ − R Ia − Kb θm'.
            a[(ia + i, dth + i)] = -m.back_emf_constant[i] / l;
            a[(ia + i, ia + i)] = -m.armature_resistance[i] / l;
            b[(ia + i, i)] = 1.0 / l;
        }
        Ok(Linearization { a, b })
    }
}

/// Name of state index `index` with its 1-based joint, e.g. `dtheta_m[2]`.
fn state_name(index: usize, n: usize) -> String {
    format!("{}[{}]", StateBlock::ALL[index / n].name(), index % n + 1)
}

fn rhs_error(failure: RhsFailure, time: f64, n: usize) -> Error {
    match failure {
        RhsFailure::Singular(pivot) => singular(time, pivot, n),
        RhsFailure::NonFinite(index, value) => Error::NonFiniteState {
            state: state_name(index, n),
            value,
            time,
        },
    }
}

fn singular(time: f64, pivot: usize, joints: usize) -> Error {
    Error::SingularInertiaMatrix {
        time,
        pivot: pivot + 1,
        joints,
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), Error> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::Dimension {
            what,
            expected,
            got,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotDescription;
    use crate::test_robots::assert_close;

    const H: f64 = 1e-3;
    /// The constant-voltage scenario of INTEGRATOR.md.
    const V: [f64; 4] = [2.0, 2.0, -1.0, 0.1];

    fn scara_plant() -> FlexibleJointPlant {
        FlexibleJointPlant::new(Robot::scara(), IntegratorSettings::default()).unwrap()
    }

    /// A non-trivial state: links moving, springs deflected, currents flowing.
    fn busy_state(plant: &mut FlexibleJointPlant) {
        let q = [0.3, -0.5, 0.1, 0.7];
        let dq = [0.5, -0.3, 0.2, 1.0];
        let r = 0.01;
        let theta_m: Vec<f64> = q
            .iter()
            .zip([0.02, -0.01, 0.03, 0.001])
            .map(|(q, d)| (q + d) / r)
            .collect();
        let dtheta_m: Vec<f64> = dq.iter().map(|v| v / r + 3.0).collect();
        plant
            .set_state(&q, &dq, &theta_m, &dtheta_m, &[0.4, -0.2, 0.6, 0.05])
            .unwrap();
    }

    #[test]
    fn derivatives_follow_eqs_2_to_4() {
        let mut plant = scara_plant();
        busy_state(&mut plant);
        let x = plant.state().x.as_slice().to_vec();
        let (v, phi) = ([1.0, -2.0, 0.5, 3.0], [0.1, 0.0, -0.2, 0.0]);
        let mut dx = vec![0.0; 20];
        plant.derivatives(&x, &v, &phi, &mut dx).unwrap();
        for i in 0..4 {
            let tau_s = 750.0 * (0.01 * x[8 + i] - x[i]);
            assert_eq!(dx[i], x[4 + i]);
            assert_eq!(dx[8 + i], x[12 + i]);
            let dd_theta = (0.26 * x[16 + i] - 0.001 * x[12 + i] - 0.01 * tau_s) / 0.0002;
            assert!((dx[12 + i] - dd_theta).abs() < 1e-9 * dd_theta.abs().max(1.0));
            let di = (v[i] - phi[i] - 1.6 * x[16 + i] - 0.26 * x[12 + i]) / 0.001;
            assert!((dx[16 + i] - di).abs() < 1e-9 * di.abs().max(1.0));
        }
        // q'' block: D q'' + C q' + g = τs.
        let ddq = plant.ddq().unwrap().to_vec();
        assert_close(&dx[4..8], &ddq, 0.0, 0.0);
    }

    /// With B = Kb = Km = 0 and no gravity nothing dissipates: the mechanical energy (link and
    /// rotor kinetic + spring) stays constant; the armature is decoupled.
    #[test]
    fn energy_is_conserved_without_damping_and_gravity() {
        let mut d = RobotDescription::scara();
        d.gravity = [0.0; 3];
        for j in &mut d.joints {
            j.motor.rotor_damping = 0.0;
            j.motor.back_emf_constant = 0.0;
            j.motor.torque_constant = 0.0;
        }
        let mut plant =
            FlexibleJointPlant::new(Robot::new(d).unwrap(), IntegratorSettings::default()).unwrap();
        busy_state(&mut plant);
        let e0 = plant.energy().mechanical();
        let mut worst: f64 = 0.0;
        for _ in 0..10_000 {
            plant.advance(H, &[0.0; 4], &[0.0; 4]).unwrap();
            worst = worst.max((plant.energy().mechanical() - e0).abs() / e0);
        }
        // Measured drift at the default step: 2.0e-10 (the previous version, with a coarser
        // grid for the fast mode's rate: 4.3e-7; RK4 at 25 µs: 7.3e-7), see INTEGRATOR.md. A modelling error (a coupling with a wrong sign
        // or factor) shows up as O(1).
        assert!(worst < 1e-6, "relative energy drift {worst:e} over 10 s");
    }

    /// With damping and back-emf on and v = 0 (motors short-circuited), the total energy
    /// (incl. ½ L Ia²) never increases from one communication step to the next, within
    /// 1e-12 of the initial energy per step for integrator error.
    #[test]
    fn energy_never_increases_with_v_zero() {
        let mut plant = scara_plant();
        busy_state(&mut plant);
        let e0 = plant.total_energy();
        let tolerance = 1e-12 * e0.abs();
        let mut previous = e0;
        for step in 0..3_000 {
            plant.advance(H, &[0.0; 4], &[0.0; 4]).unwrap();
            let e = plant.total_energy();
            assert!(
                e <= previous + tolerance,
                "step {step}: energy rose from {previous} to {e}"
            );
            previous = e;
        }
        assert!(
            previous < e0 - 1.0,
            "energy must actually be dissipated ({e0} → {previous})"
        );
    }

    /// docs/MODEL.md §1: ±4176j, ≈ −1350, flexible modes near 6.5, 16.6, 36.7 rad/s, at the rest
    /// equilibrium at q = 0 (gravity on joint 3 is constant, so this is where to linearise).
    #[test]
    fn scara_linearisation_has_the_spec_eigenvalues() {
        let mut plant = scara_plant();
        plant.set_initial_state_at_equilibrium(&[0.0; 4]).unwrap();
        let x0 = plant.state().x.as_slice().to_vec();
        let v0 = plant.holding_voltage(&[0.0; 4]).unwrap();
        let lin = plant.linearize(&x0, v0.as_slice(), &[0.0; 4]).unwrap();
        let eigenvalues = lin.a.complex_eigenvalues();
        let find = |pred: &dyn Fn(f64, f64) -> bool| {
            eigenvalues.iter().filter(|e| pred(e.re, e.im)).count()
        };
        // Within ±0.5 % of the value in docs/MODEL.md, i.e. agreeing to its 3 significant figures.
        let near = |value: f64, target: f64| (value - target).abs() < 0.005 * target;
        assert_eq!(
            find(&|re, im| near(im.abs(), 4176.0) && re.abs() < 1.0),
            2,
            "{eigenvalues}"
        );
        assert!(
            find(&|re, im| near(-re, 1350.0) && im == 0.0) >= 1,
            "{eigenvalues}"
        );
        for target in [6.5, 16.6, 36.7] {
            assert_eq!(
                find(&|re, im| near(im.abs(), target) && re < 0.0),
                2,
                "{target}: {eigenvalues}"
            );
        }
        // Nothing unstable.
        assert!(eigenvalues.iter().all(|e| e.re < 1e-6), "{eigenvalues}");
        // B = ∂f/∂v is L⁻¹ in the Ia rows (eq. (6)).
        for i in 0..4 {
            assert!((lin.b[(16 + i, i)] - 1000.0).abs() < 1e-6);
        }
        assert!((lin.b.abs().sum() - 4000.0).abs() < 1e-6);
    }

    /// The former `linearize`: central differences of `derivatives`, step 6e-6 · max(1, |·|).
    fn linearize_by_central_differences(
        plant: &mut FlexibleJointPlant,
        x0: &[f64],
        v0: &[f64],
        phi0: &[f64],
    ) -> Linearization {
        let n = plant.joint_count();
        const REL_STEP: f64 = 6e-6;
        let mut a = DMatrix::zeros(5 * n, 5 * n);
        let mut b = DMatrix::zeros(5 * n, n);
        let (mut x, mut v) = (x0.to_vec(), v0.to_vec());
        let (mut plus, mut minus) = (vec![0.0; 5 * n], vec![0.0; 5 * n]);
        for j in 0..5 * n {
            let delta = REL_STEP * x0[j].abs().max(1.0);
            x[j] = x0[j] + delta;
            plant.derivatives(&x, v0, phi0, &mut plus).unwrap();
            x[j] = x0[j] - delta;
            plant.derivatives(&x, v0, phi0, &mut minus).unwrap();
            x[j] = x0[j];
            for i in 0..5 * n {
                a[(i, j)] = (plus[i] - minus[i]) / (2.0 * delta);
            }
        }
        for j in 0..n {
            let delta = REL_STEP * v0[j].abs().max(1.0);
            v[j] = v0[j] + delta;
            plant.derivatives(x0, &v, phi0, &mut plus).unwrap();
            v[j] = v0[j] - delta;
            plant.derivatives(x0, &v, phi0, &mut minus).unwrap();
            v[j] = v0[j];
            for i in 0..5 * n {
                b[(i, j)] = (plus[i] - minus[i]) / (2.0 * delta);
            }
        }
        Linearization { a, b }
    }

    /// The analytic A and B against the former central-difference ones on the shipped robots,
    /// at the equilibrium at q0 (what the stability analysis linearises) and at a moving state
    /// (q' ≠ 0, springs deflected, currents flowing). Measures: max |ΔA| / max |A| over all of A,
    /// and over the link rows (q'') alone relative to their own largest entry.
    #[test]
    fn analytic_linearisation_matches_central_differences() {
        for d in RobotDescription::SHIPPED.map(|name| RobotDescription::shipped(name).unwrap()) {
            let n = d.joint_count();
            let name = d.name.clone();
            let mut plant =
                FlexibleJointPlant::new(Robot::new(d).unwrap(), IntegratorSettings::default())
                    .unwrap();
            let q0: Vec<f64> = (0..n).map(|i| 0.3 - 0.1 * i as f64).collect();
            plant.set_initial_state_at_equilibrium(&q0).unwrap();
            let v0 = plant.holding_voltage(&q0).unwrap().as_slice().to_vec();
            let equilibrium = plant.state().x.as_slice().to_vec();
            let mut moving = equilibrium.clone();
            for i in 0..n {
                moving[n + i] = 0.5 - 0.15 * i as f64; // q'
                moving[2 * n + i] *= 1.0 + 1e-3; // θm: springs deflected
                moving[3 * n + i] = 20.0 * (1.0 - 0.3 * i as f64); // θm'
                moving[4 * n + i] += 0.2; // Ia
            }
            let phi = vec![0.0; n];
            for (what, x0) in [("equilibrium", &equilibrium), ("moving", &moving)] {
                let exact = plant.linearize(x0, &v0, &phi).unwrap();
                let numeric = linearize_by_central_differences(&mut plant, x0, &v0, &phi);
                let whole = (&exact.a - &numeric.a).amax() / exact.a.amax();
                // The link rows' blocks ∂q''/∂q, ∂q''/∂q', ∂q''/∂θm, each against its own
                // largest entry (∂q''/∂q' is 0 at rest: its absolute difference instead).
                let block =
                    |m: &DMatrix<f64>, col: usize| m.view((n, col * n), (n, n)).into_owned();
                let diff = |col: usize| (block(&exact.a, col) - block(&numeric.a, col)).amax();
                let scale = |col: usize| block(&exact.a, col).amax();
                let (dq_rel, dv, th_rel) = (diff(0) / scale(0), diff(1), diff(2) / scale(2));
                let dv_rel = if scale(1) > 0.0 {
                    dv / scale(1)
                } else {
                    f64::NAN
                };
                let b = (&exact.b - &numeric.b).amax() / exact.b.amax();
                eprintln!(
                    "{name} ({what}): max|ΔA|/max|A| = {whole:.2e}; link rows: ∂q''/∂q {dq_rel:.2e}, \
                     ∂q''/∂q' {dv_rel:.2e} (|Δ| = {dv:.2e}, max {:.2e}), ∂q''/∂θm {th_rel:.2e}; \
                     max|ΔB|/max|B| = {b:.2e}",
                    scale(1)
                );
                let link_rows = dq_rel
                    .max(th_rel)
                    .max(if dv_rel.is_nan() { dv } else { dv_rel });
                assert!(
                    whole < 1e-7 && link_rows < 1e-6 && b < 1e-9,
                    "{name} {what}"
                );
            }
        }
    }

    #[test]
    fn equilibrium_with_holding_voltage_stays_at_rest() {
        let mut plant = scara_plant();
        let q0 = [0.3, -0.4, 0.05, 0.2];
        plant.set_initial_state_at_equilibrium(&q0).unwrap();
        let v = plant.holding_voltage(&q0).unwrap();
        // docs/MODEL.md §1: motor 3 pushes upwards, its current is negative.
        assert!(plant.armature_current()[2] < -1.0 && v[2] < 0.0);
        let x0 = plant.state().x.clone();
        assert!(plant.ddq().unwrap().iter().all(|a| a.abs() < 1e-9));
        for _ in 0..1000 {
            plant.advance(H, v.as_slice(), &[0.0; 4]).unwrap();
        }
        assert!((plant.time() - 1.0).abs() < 1e-12);
        let x = plant.state().x.clone();
        let worst = (&x - &x0).amax();
        assert!(
            worst < 1e-10,
            "state moved by {worst:e}: {}",
            (&x - &x0).transpose()
        );
        // q'' = D⁻¹ K (r θm − q) − ...: the joint-4 mode's μ = 1.7e7 s⁻² turns a deflection
        // of 3e-15 rad (about 100 ulp of q) into 5e-8 rad/s², so this bound is the state's
        // rounding seen through the stiffest spring (measured 3.7e-8).
        assert!(
            plant.ddq().unwrap().iter().all(|a| a.abs() < 1e-7),
            "{:?}",
            plant.ddq()
        );
        for i in 0..4 {
            let g = plant.spring_torque(i);
            let expected = if i == 2 { -(2.35 + 0.38) * 9.81 } else { 0.0 };
            assert!((g - expected).abs() < 1e-9, "tau_s[{i}] = {g}");
        }
    }

    /// Every shipped robot's internal step (its description's `max_internal_step`, else the
    /// default) is converged: halving it changes no output (q, q', θm, θm', Ia) of its 15 s
    /// scenario (`accuracy`: the SCARA's voltage step from rest, the others about a static
    /// equilibrium) by more than 2e-8 relative to the output's largest magnitude over the run
    /// (1/5 of INTEGRATOR.md's 1e-7 budget). Measured: SCARA 7.8e-9 at 0.5 ms, Puma 560
    /// 9.8e-9 and chain 2.6e-9 at 0.1 ms, UR5 1.35e-8 at 1/30 ms. Slow in debug builds: run
    /// with `cargo test -p flexible-robot --release` there.
    #[test]
    #[cfg_attr(
        debug_assertions,
        ignore = "minutes in debug; cargo test --release runs it (test.sh does)"
    )]
    fn every_shipped_robot_step_is_converged() {
        use crate::accuracy;
        for robot in RobotDescription::SHIPPED.map(|name| RobotDescription::shipped(name).unwrap())
        {
            let name = robot.name.clone();
            let n = robot.joint_count();
            let settings = IntegratorSettings {
                max_internal_step: robot
                    .max_internal_step
                    .unwrap_or(IntegratorSettings::default().max_internal_step),
                ..IntegratorSettings::default()
            };
            let halved = IntegratorSettings {
                max_internal_step: settings.max_internal_step / 2.0,
                ..settings
            };
            let a = accuracy::run(robot.clone(), settings, accuracy::STEPS).unwrap();
            let b = accuracy::run(robot, halved, accuracy::STEPS).unwrap();
            let (change, c) = accuracy::relative_error(&a, &b, 5 * n);
            assert!(
                change <= accuracy::HALVING_BUDGET,
                "{name} at {:e} s: halving the internal step changes {} by {change:e} \
                 (relative), more than {:e}",
                settings.max_internal_step,
                accuracy::output_name(c, n),
                accuracy::HALVING_BUDGET
            );
        }
    }

    /// The identity the midpoint treatment's damping rests on (src/exponential.rs, `Midpoint`):
    /// φᵀ ∂(C q')/∂q' φ = φᵀ D' φ with D' = Σ_j ∂D/∂q_j q'_j, the left side from RNEA (C q'
    /// is quadratic in q', so the central difference in q' is exact), the right from CRBA by
    /// central differences along q'; every shipped robot, random states and directions.
    #[test]
    fn coriolis_linearisation_is_the_rate_of_the_inertia() {
        let mut seed = 11;
        for robot in crate::test_robots::shipped_robots() {
            let n = robot.joint_count();
            let mut ws = robot.workspace();
            for _ in 0..10 {
                let q = crate::test_robots::sample(&mut seed, n, 1.5);
                let dq = crate::test_robots::sample(&mut seed, n, 2.0);
                let phi = crate::test_robots::sample(&mut seed, n, 1.0);
                let along =
                    |sign: f64| -> Vec<f64> { (0..n).map(|i| dq[i] + sign * phi[i]).collect() };
                let plus = dynamics::coriolis_vector(&robot, &mut ws, &q, &along(1.0)).clone();
                let minus = dynamics::coriolis_vector(&robot, &mut ws, &q, &along(-1.0)).clone();
                let coriolis: f64 = (0..n).map(|i| phi[i] * (plus[i] - minus[i]) / 2.0).sum();
                let e = 1e-5;
                let at =
                    |sign: f64| -> Vec<f64> { (0..n).map(|i| q[i] + sign * e * dq[i]).collect() };
                let d_plus = dynamics::crba(&robot, &mut ws, &at(1.0)).clone();
                let d_minus = dynamics::crba(&robot, &mut ws, &at(-1.0)).clone();
                let rate = (d_plus - d_minus) / (2.0 * e);
                let inertia: f64 = (0..n)
                    .flat_map(|i| (0..n).map(move |j| (i, j)))
                    .map(|(i, j)| phi[i] * rate[(i, j)] * phi[j])
                    .sum();
                let scale = coriolis.abs().max(1e-3);
                assert!(
                    (coriolis - inertia).abs() <= 1e-6 * scale,
                    "{n} joints: {coriolis:e} vs {inertia:e}"
                );
            }
        }
    }

    /// The damping the midpoint treatment gives the SCARA's treated mode at 1 ms is the
    /// linearised Coriolis force along the mode, c = μ φᵀ ∂(C q')/∂q' φ at the step's predicted
    /// midpoint (computed here from RNEA), to within the damping grid (c dt a multiple of
    /// 2^-32) and the first-order estimate of D' (0.25 ms off the midpoint): at 30 steps over
    /// the first 6 s of the accuracy scenario.
    #[test]
    fn treated_modes_damping_is_the_linearised_coriolis_force() {
        let mut plant = scara_plant();
        assert_eq!(plant.settings().max_internal_step, H);
        let grid = 2f64.powi(-32) / H;
        let robot = plant.robot().clone();
        let mut ws = robot.workspace();
        let n = 4;
        let mut largest: f64 = 0.0;
        for sample in 0..30 {
            for _ in 0..199 {
                plant.advance(H, &V, &[0.0; 4]).unwrap();
            }
            let x = plant.state().x.clone();
            let ddq = plant.ddq().unwrap().to_vec();
            plant.advance(H, &V, &[0.0; 4]).unwrap();
            let treated = plant.exponential.treated_modes();
            assert_eq!(treated.len(), 1, "the 4176 rad/s mode alone");
            let (_, mu, c, shape) = &treated[0];
            assert!(mu.sqrt() * H > 4.0, "{}", mu.sqrt());
            let q_mid: Vec<f64> = (0..n)
                .map(|i| x[i] + 0.5 * H * x[n + i] + 0.125 * H * H * ddq[i])
                .collect();
            let along =
                |sign: f64| -> Vec<f64> { (0..n).map(|i| x[n + i] + sign * shape[i]).collect() };
            let plus = dynamics::coriolis_vector(&robot, &mut ws, &q_mid, &along(1.0)).clone();
            let minus = dynamics::coriolis_vector(&robot, &mut ws, &q_mid, &along(-1.0)).clone();
            let reference = mu
                * (0..n)
                    .map(|i| shape[i] * (plus[i] - minus[i]) / 2.0)
                    .sum::<f64>();
            assert!(
                (c - reference).abs() <= 0.5 * grid + 0.05 * reference.abs(),
                "sample {sample}: {c:e} vs {reference:e}"
            );
            largest = largest.max(reference.abs());
        }
        // Not a test of zeros: the damping reaches 1.1e-6 s⁻¹, about 5 grid cells, where a
        // wrong sign or a factor of 2 is outside the tolerance.
        assert!(
            largest > 4.0 * grid,
            "{largest:e} against a grid of {grid:e}"
        );
    }

    #[test]
    fn restore_and_replay_is_bit_identical() {
        // ETDRK4 at its default step (the midpoint treatment, one internal step), at 0.5 ms
        // (the midpoint treatment, two: the second starts from stage c's inertia) and at
        // 0.1 ms (without it); RK4 at 0.5 ms (at the 1 ms default it is unstable here).
        for (method, step) in [
            (
                IntegrationMethod::ExponentialRk4,
                IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP,
            ),
            (IntegrationMethod::ExponentialRk4, 5e-4),
            (IntegrationMethod::ExponentialRk4, 1e-4),
            (IntegrationMethod::Rk4, 5e-4),
        ] {
            let settings = IntegratorSettings {
                method,
                max_internal_step: step,
            };
            let mut plant = FlexibleJointPlant::new(Robot::scara(), settings).unwrap();
            for _ in 0..50 {
                plant.advance(H, &V, &[0.0; 4]).unwrap();
            }
            let saved = plant.state().clone();
            let bytes = postcard::to_allocvec(&saved).unwrap();
            let mut twin = plant.clone();
            let run = |p: &mut FlexibleJointPlant| {
                for k in 0..100 {
                    let v = [2.0, -1.0 + 0.01 * k as f64, -1.5, 0.3];
                    p.advance(H, &v, &[0.0, 0.1, 0.0, 0.0]).unwrap();
                }
                p.state().clone()
            };
            let first = run(&mut plant);
            // Restore into the same plant (its caches now hold later values) ...
            plant
                .restore(&postcard::from_bytes(&bytes).unwrap())
                .unwrap();
            let replay = run(&mut plant);
            // ... into a clone taken at the save point, and into a fresh plant.
            let cloned = run(&mut twin);
            let mut fresh = FlexibleJointPlant::new(Robot::scara(), settings).unwrap();
            fresh.restore(&saved).unwrap();
            let from_fresh = run(&mut fresh);
            for other in [&replay, &cloned, &from_fresh] {
                assert_eq!(first.time.to_bits(), other.time.to_bits());
                for (a, b) in first.x.iter().zip(other.x.iter()) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{method:?}");
                }
            }
        }
    }

    #[test]
    fn non_finite_state_is_reported_and_rolled_back() {
        let mut plant = scara_plant();
        plant.advance(H, &V, &[0.0; 4]).unwrap();
        let before = plant.state().clone();
        let err = plant
            .advance(H, &[0.0, 0.0, f64::NAN, 0.0], &[0.0; 4])
            .unwrap_err();
        assert_eq!(err.to_string(), "v[3] must be finite (got NaN)");
        assert_eq!(plant.state(), &before);
        // A state that overflows: an absurd rotor speed on joint 2.
        let mut x = before.x.as_slice().to_vec();
        x[3 * 4 + 1] = 1e300;
        plant.set_state_vector(&x).unwrap();
        let saved = plant.state().clone();
        let err = plant.advance(H, &V, &[0.0; 4]).unwrap_err();
        assert!(matches!(&err, Error::NonFiniteState { .. }), "{err}");
        assert!(err.to_string().contains("became non-finite"), "{err}");
        assert_eq!(
            plant.state(),
            &saved,
            "a failed advance leaves the state as it was"
        );
    }

    #[test]
    fn arguments_are_checked() {
        let mut plant = scara_plant();
        assert!(matches!(
            plant.advance(H, &[0.0; 3], &[0.0; 4]),
            Err(Error::Dimension {
                what: "v",
                expected: 4,
                got: 3
            })
        ));
        assert!(plant.advance(-1.0, &[0.0; 4], &[0.0; 4]).is_err());
        assert!(
            plant
                .set_settings(IntegratorSettings {
                    max_internal_step: 0.0,
                    ..IntegratorSettings::default()
                })
                .is_err()
        );
        assert_eq!(IntegratorSettings::default().internal_steps(1e-3), 1);
        assert_eq!(IntegratorSettings::default().internal_steps(1.2e-3), 2);
        assert_eq!(IntegratorSettings::default().internal_steps(2e-3), 2);
    }

    #[test]
    fn other_robots_run() {
        for d in [RobotDescription::puma560(), RobotDescription::chain12()] {
            let n = d.joint_count();
            let mut plant =
                FlexibleJointPlant::new(Robot::new(d).unwrap(), IntegratorSettings::default())
                    .unwrap();
            let q0 = vec![0.2; n];
            plant.set_initial_state_at_equilibrium(&q0).unwrap();
            let v = plant.holding_voltage(&q0).unwrap();
            for _ in 0..200 {
                plant.advance(H, v.as_slice(), &vec![0.0; n]).unwrap();
            }
            let moved = plant
                .q()
                .iter()
                .zip(&q0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                moved < 1e-8,
                "{}: equilibrium drifted by {moved:e}",
                plant.robot().description().name
            );
        }
    }
}
