//! The whole analysis of docs/MODEL.md §6: paper gains, windows, uniform scale, stable design.

use controllers::dafc::{DafcParams, Symmetric2, linearised_gains};
use flexible_robot::{Robot, RobotDescription};

use crate::closed_loop::{DafcGains, SampledLoop};
use crate::criterion::{Criterion, Resonance, SplitSpectrum};
use crate::eigen::Eigensystem;
use crate::mode::Mode;
use crate::report::{
    DesignReport, GainsReport, JointWindow, K1Point, LinearisedGainsReport, LoopReport, Margin,
    OpenLoopReport, OperatingPointReport, Report, ResonanceReport, ResonanceWindow, StepEdge,
    StepPoint, UniformWindow,
};
use crate::windows::{ScanSettings, StableInterval, stable_intervals};
use crate::{Error, OperatingPoint};

/// What the report states about where its numbers come from.
pub const MODEL_STATEMENT: &str =
    "linearised from the Rust plant model (flexible-robot), the same code the Plant FMU runs";

/// The rule the stable design follows (see [`StabilityAnalysis::design`]).
pub const DESIGN_RULE: &str = "each alpha_j at the geometric centre sqrt(lower*upper) of its own window, \
the window computed with the other joints at their design values (Gauss-Seidel sweeps to a fixed point, \
started from the geometric centre of the uniform-scale window): equal multiplicative gain margin \
below and above every joint's alpha. Windows by the strict criterion when any uniform scale is strictly \
stable, otherwise by the resolved-band criterion";

/// Inputs of the analysis (the CLI's options).
#[derive(Debug, Clone)]
pub struct AnalysisConfig {
    /// The robot (default: the paper's SCARA).
    pub robot: RobotDescription,
    /// Trajectory start q0 (docs/MODEL.md §3: 0), where the plant is linearised in equilibrium.
    pub q0: Vec<f64>,
    /// Communication step h (s), docs/MODEL.md §2: 1 ms.
    pub step: f64,
    /// kp of (28).
    pub kp: f64,
    /// k_d of (28).
    pub kd: f64,
    /// k_1 of (14)–(15).
    pub k1: f64,
    /// Q of (28).
    pub q: Symmetric2,
    /// The nominal adaptation gains α (default: the paper's, docs/MODEL.md §2).
    pub alpha: Vec<f64>,
    /// How each gain axis is scanned.
    pub scan: ScanSettings,
    /// T (s) of the resolved-band criterion: the scenario's duration (docs/MODEL.md §3: t_f = 15 s).
    pub horizon: f64,
    /// A of the resolved-band criterion: the largest growth of an unresolved resonance
    /// accepted over T.
    pub max_amplification: f64,
    /// Communication steps at which the strict uniform-scale window is also reported
    /// (sensitivity of the result to h); empty: none.
    pub step_sensitivity: Vec<f64>,
    /// Values of k1 at which the window of the resonance's joint is also reported; empty:
    /// none.
    pub k1_sensitivity: Vec<f64>,
}

impl AnalysisConfig {
    /// docs/MODEL.md §2 defaults on the paper's SCARA: kp = kd = 1, k1 = 0.4, Q = I,
    /// α = (200, 600, 500, 400), h = 1 ms, q0 = 0; T = 15 s, A = 2; the step sensitivity at
    /// h = 0.1, 0.15, …, 2 ms.
    pub fn paper() -> Self {
        let dafc = DafcParams::default();
        Self {
            robot: RobotDescription::scara(),
            q0: vec![0.0; 4],
            step: 1e-3,
            kp: dafc.kp,
            kd: dafc.kd,
            k1: dafc.k1,
            q: dafc.q,
            alpha: dafc.joints.iter().map(|j| j.alpha).collect(),
            scan: ScanSettings::default(),
            horizon: 15.0,
            max_amplification: 2.0,
            step_sensitivity: (2..=40).map(|k| k as f64 * 5e-5).collect(),
            k1_sensitivity: vec![0.025, 0.05, 0.1, 0.2, 0.4],
        }
    }
}

/// The stable design and how it was found.
#[derive(Debug, Clone)]
pub struct Design {
    /// The design α.
    pub alpha: Vec<f64>,
    /// Gauss–Seidel sweeps used.
    pub sweeps: usize,
    /// Per joint: the window of α_j with the others at the design (by `criterion`).
    pub windows: Vec<JointWindow>,
    /// The criterion the windows used.
    pub criterion: Criterion,
}

/// The linearised loop of a configuration and the analyses on it.
#[derive(Debug, Clone)]
pub struct StabilityAnalysis {
    config: AnalysisConfig,
    operating_point: OperatingPoint,
    closed_loop: SampledLoop,
    open_loop_modes: Vec<Mode>,
    resonances: Vec<Resonance>,
}

impl StabilityAnalysis {
    /// Validates the configuration, linearises the plant at the equilibrium start and
    /// discretises it.
    pub fn new(config: AnalysisConfig) -> Result<Self, Error> {
        if !(config.step.is_finite() && config.step > 0.0) {
            return Err(Error::Step { h: config.step });
        }
        if !(config.horizon.is_finite() && config.horizon > 0.0) {
            return Err(Error::Setting {
                setting: "horizon",
                value: config.horizon,
                reason: "must be positive and finite",
            });
        }
        if !(config.max_amplification.is_finite() && config.max_amplification > 1.0) {
            return Err(Error::Setting {
                setting: "max-amplification",
                value: config.max_amplification,
                reason: "must be finite and above 1",
            });
        }
        if let Some(&k1) = config
            .k1_sensitivity
            .iter()
            .find(|k| !(k.is_finite() && **k > 0.0))
        {
            return Err(Error::Setting {
                setting: "k1-sensitivity",
                value: k1,
                reason: "must be positive and finite",
            });
        }
        if let Some(&h) = config
            .step_sensitivity
            .iter()
            .find(|h| !(h.is_finite() && **h > 0.0))
        {
            return Err(Error::Step { h });
        }
        let robot = Robot::new(config.robot.clone())?;
        let n = robot.joint_count();
        if config.alpha.len() != n {
            return Err(Error::AlphaCount {
                expected: n,
                got: config.alpha.len(),
            });
        }
        let gains = DafcGains::new(config.kp, config.kd, config.k1, config.q, &config.alpha)?;
        let operating_point = OperatingPoint::equilibrium(robot, &config.q0)?;
        let closed_loop = SampledLoop::new(&operating_point, config.step, gains)?;
        let plant_names: Vec<String> = SampledLoop::state_names(n)[..5 * n].to_vec();
        let open = Eigensystem::new(&operating_point.a, "linearised plant A", true)?;
        let open_loop_modes = Mode::continuous(&open, &plant_names, n);
        let resonances = Resonance::find(&open_loop_modes, config.step);
        Ok(Self {
            config,
            operating_point,
            closed_loop,
            open_loop_modes,
            resonances,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AnalysisConfig {
        &self.config
    }

    /// The linearised sampled-data loop.
    pub fn closed_loop(&self) -> &SampledLoop {
        &self.closed_loop
    }

    /// The operating point.
    pub fn operating_point(&self) -> &OperatingPoint {
        &self.operating_point
    }

    /// The plant's unresolved resonances at this step (see [`Resonance`]).
    pub fn resonances(&self) -> &[Resonance] {
        &self.resonances
    }

    /// The resolved-band criterion of this configuration.
    pub fn resolved_band(&self) -> Criterion {
        Criterion::ResolvedBand {
            resonances: self.resonances.clone(),
            horizon: self.config.horizon,
            max_amplification: self.config.max_amplification,
        }
    }

    /// Spectral radius, stability and modes of the loop with gains `alpha`.
    pub fn loop_report(&self, alpha: &[f64]) -> Result<LoopReport, Error> {
        let n = self.closed_loop.joint_count();
        let h = self.config.step;
        let es = Eigensystem::new(&self.closed_loop.matrix(alpha), "closed-loop matrix", true)?;
        let names = SampledLoop::state_names(n);
        let modes = Mode::discrete(&es, h, &names, n);
        let spectral_radius = modes.first().and_then(|m| m.modulus).unwrap_or(0.0);
        let split = SplitSpectrum::new(&self.closed_loop, alpha, &self.resonances)?;
        let resonances = self
            .resonances
            .iter()
            .zip(&split.resonance_moduli)
            .map(|(r, &modulus)| {
                let growth_rate = modulus.ln() / h;
                ResonanceReport {
                    joint: r.joint,
                    natural_frequency: r.natural_frequency,
                    modulus,
                    growth_rate,
                    amplification_over_horizon: (growth_rate * self.config.horizon).exp(),
                }
            })
            .collect();
        Ok(LoopReport {
            alpha: alpha.to_vec(),
            spectral_radius,
            stable: spectral_radius < 1.0,
            resolved_spectral_radius: split.resolved_spectral_radius,
            resonances,
            modes,
        })
    }

    /// The window of joint `joint`'s α (0-based) with the other joints at `alpha`.
    pub fn joint_window(
        &self,
        alpha: &[f64],
        joint: usize,
        criterion: &Criterion,
    ) -> Result<JointWindow, Error> {
        let mut trial = alpha.to_vec();
        let intervals = stable_intervals(
            |a| {
                trial[joint] = a;
                self.closed_loop.criterion_value(&trial, criterion)
            },
            &self.config.scan,
        )?;
        let nominal = alpha[joint];
        Ok(JointWindow {
            joint: joint + 1,
            alpha_nominal: nominal,
            scale_intervals: intervals
                .iter()
                .map(|iv| {
                    [
                        iv.lower.map(|b| b.value / nominal),
                        iv.upper.map(|b| b.value / nominal),
                    ]
                })
                .collect(),
            stable_at_nominal: intervals
                .iter()
                .any(|iv| iv.contains(alpha[joint], &self.config.scan)),
            intervals,
        })
    }

    /// The windows of every joint, the others at `alpha`.
    pub fn joint_windows(
        &self,
        alpha: &[f64],
        criterion: &Criterion,
    ) -> Result<Vec<JointWindow>, Error> {
        (0..alpha.len())
            .map(|j| self.joint_window(alpha, j, criterion))
            .collect()
    }

    /// The window of a common scale s of `alpha` (all joints scaled together). The scan of s
    /// covers the α range of the scan: s from min/min(α) to max/max(α).
    pub fn uniform_window(
        &self,
        alpha: &[f64],
        criterion: &Criterion,
    ) -> Result<UniformWindow, Error> {
        uniform_window(&self.closed_loop, alpha, criterion, &self.config.scan)
    }

    /// The stable design ([`DESIGN_RULE`]).
    ///
    /// Why the geometric centre: near zero error the DAFC is a linear controller whose gain is
    /// α·P (docs/MODEL.md §6), but its effective gain moves away from there (ψ5 < 1 when other rules
    /// fire, saturation) and the plant's parameters are uncertain; a window has an unstable
    /// edge on each side (too little gain: the triple integrator of plant + ŷ5 + ∫e is not
    /// stabilised; too much: the flexible modes and the sampling), so the design that tolerates
    /// the largest common factor of gain error in either direction sits at the log-centre, with
    /// margin √(upper/lower) both ways. Minimising the spectral radius instead would optimise
    /// the decay of one slow mode and usually lands near a window edge.
    ///
    /// The strict criterion is used when some uniform scale of `nominal` is strictly stable;
    /// otherwise, if the plant has unresolved resonances, the resolved-band criterion.
    pub fn design(&self, nominal: &[f64]) -> Result<Design, Error> {
        let n = nominal.len();
        let scan = &self.config.scan;
        let mut criterion = Criterion::Strict;
        let mut uniform = self.uniform_window(nominal, &criterion)?;
        if uniform.intervals.is_empty() && !self.resonances.is_empty() {
            criterion = self.resolved_band();
            uniform = self.uniform_window(nominal, &criterion)?;
        }
        let start =
            widest(&uniform.intervals, &uniform.scan).ok_or(Error::NoStableUniformScale {
                min: uniform.scan.min,
                max: uniform.scan.max,
            })?;
        let s = start.geometric_centre(&uniform.scan);
        let mut alpha: Vec<f64> = nominal.iter().map(|a| s * a).collect();
        const MAX_SWEEPS: usize = 30;
        let mut sweeps = 0;
        loop {
            sweeps += 1;
            let mut change: f64 = 0.0;
            for j in 0..n {
                let w = self.joint_window(&alpha, j, &criterion)?;
                // The current α_j passes (the loop does), so an interval holds it.
                let iv = w
                    .intervals
                    .iter()
                    .find(|iv| iv.contains(alpha[j], scan))
                    .or_else(|| widest(&w.intervals, scan))
                    .copied();
                if let Some(iv) = iv {
                    let centre = iv.geometric_centre(scan);
                    change = change.max((centre / alpha[j]).ln().abs());
                    alpha[j] = centre;
                }
            }
            if change < 1e-4 || sweeps == MAX_SWEEPS {
                // The windows of the final α (each with the others at their final values).
                let windows = self.joint_windows(&alpha, &criterion)?;
                return Ok(Design {
                    alpha,
                    sweeps,
                    windows,
                    criterion,
                });
            }
        }
    }

    /// Where the unresolved resonance `index` decays: the intervals of its own joint's α with
    /// the other joints at `alpha` on which the modulus of its continuation is below 1.
    pub fn resonance_window(&self, alpha: &[f64], index: usize) -> Result<ResonanceWindow, Error> {
        let r = self.resonances[index];
        let j = r.joint - 1;
        let mut trial = alpha.to_vec();
        let intervals = stable_intervals(
            |a| {
                trial[j] = a;
                let split =
                    SplitSpectrum::new(&self.closed_loop, &trial, std::slice::from_ref(&r))?;
                Ok(split.resonance_moduli[0])
            },
            &self.config.scan,
        )?;
        Ok(ResonanceWindow {
            joint: r.joint,
            natural_frequency: r.natural_frequency,
            intervals,
        })
    }

    /// What fails with joint `joint`'s α at `value` (others at `alpha`): `resolved modes` if a
    /// mode other than the unresolved resonances is unstable, else `resonance growth` if a
    /// resonance grows more than A over T, else `None`.
    fn limited_by(&self, alpha: &[f64], joint: usize, value: f64) -> Option<&'static str> {
        let mut t = alpha.to_vec();
        t[joint] = value;
        let split = SplitSpectrum::new(&self.closed_loop, &t, &self.resonances).ok()?;
        let allowed = self
            .config
            .max_amplification
            .powf(self.config.step / self.config.horizon);
        if split.resolved_spectral_radius >= 1.0 {
            Some("resolved modes")
        } else if split.resonance_moduli.iter().any(|&m| m >= allowed) {
            Some("resonance growth")
        } else if split.spectral_radius >= 1.0 {
            Some("resonance")
        } else {
            None
        }
    }

    /// The strict uniform-scale window of the nominal α at other communication steps.
    pub fn step_sensitivity(&self) -> Result<Vec<StepPoint>, Error> {
        self.config
            .step_sensitivity
            .iter()
            .map(|&h| {
                let cl = SampledLoop::new(&self.operating_point, h, *self.closed_loop.gains())?;
                let w = uniform_window(
                    &cl,
                    &self.config.alpha,
                    &Criterion::Strict,
                    &self.config.scan,
                )?;
                Ok(StepPoint {
                    step: h,
                    unresolved_resonances: Resonance::find(&self.open_loop_modes, h).len(),
                    intervals: w.intervals,
                })
            })
            .collect()
    }

    /// The edge of the strictly stable range in h: the step-sensitivity points give the
    /// bracket (the largest h with a strictly stable uniform scale and the next one without),
    /// bisection in h refines it to 1e-4 relative. None when no such bracket exists.
    pub fn strict_step_edge(&self, points: &[StepPoint]) -> Result<Option<StepEdge>, Error> {
        let mut sorted: Vec<&StepPoint> = points.iter().collect();
        sorted.sort_by(|a, b| a.step.total_cmp(&b.step));
        let Some(k) = sorted
            .windows(2)
            .position(|w| !w[0].intervals.is_empty() && w[1].intervals.is_empty())
        else {
            return Ok(None);
        };
        let (mut s, mut u) = (sorted[k].step, sorted[k + 1].step);
        let mut at_s = sorted[k].intervals.clone();
        // The relative bracket halves each time: 20 halvings of a 10 % bracket give 1e-7;
        // the loop is bounded by the count.
        for _ in 0..60 {
            if u / s <= 1.0 + 1e-4 {
                break;
            }
            let mid = (s * u).sqrt();
            let intervals = self.strict_uniform_intervals_at(mid)?;
            if intervals.is_empty() {
                u = mid;
            } else {
                s = mid;
                at_s = intervals;
            }
        }
        Ok(Some(StepEdge {
            step: (s * u).sqrt(),
            stable_step: s,
            unstable_step: u,
            intervals_at_stable_step: at_s,
        }))
    }

    fn strict_uniform_intervals_at(&self, h: f64) -> Result<Vec<StableInterval>, Error> {
        let cl = SampledLoop::new(&self.operating_point, h, *self.closed_loop.gains())?;
        Ok(uniform_window(
            &cl,
            &self.config.alpha,
            &Criterion::Strict,
            &self.config.scan,
        )?
        .intervals)
    }

    /// The windows of the resonance's joint (the first unresolved resonance, else the last
    /// joint) at each k1 of the configuration, the other joints at `alpha`.
    pub fn k1_sensitivity(&self, alpha: &[f64]) -> Result<Vec<K1Point>, Error> {
        let n = alpha.len();
        let joint = self.resonances.first().map_or(n, |r| r.joint) - 1;
        let g = *self.closed_loop.gains();
        self.config
            .k1_sensitivity
            .iter()
            .map(|&k1| {
                let gains = DafcGains::new(g.kp, g.kd, k1, g.q, alpha)?;
                let cl = SampledLoop::new(&self.operating_point, self.config.step, gains)?;
                let scan_with = |value: &mut dyn FnMut(&[f64]) -> Result<f64, Error>| {
                    let mut trial = alpha.to_vec();
                    stable_intervals(
                        |a| {
                            trial[joint] = a;
                            value(&trial)
                        },
                        &self.config.scan,
                    )
                };
                let strict_intervals =
                    scan_with(&mut |t| cl.criterion_value(t, &Criterion::Strict))?;
                let (resolved_intervals, resonance_intervals) = if self.resonances.is_empty() {
                    (Vec::new(), Vec::new())
                } else {
                    let own = self
                        .resonances
                        .iter()
                        .find(|r| r.joint == joint + 1)
                        .copied();
                    let resolved = scan_with(&mut |t| {
                        Ok(SplitSpectrum::new(&cl, t, &self.resonances)?.resolved_spectral_radius)
                    })?;
                    let resonance = match own {
                        Some(r) => scan_with(&mut |t| {
                            Ok(SplitSpectrum::new(&cl, t, std::slice::from_ref(&r))?
                                .resonance_moduli[0])
                        })?,
                        None => Vec::new(),
                    };
                    (resolved, resonance)
                };
                Ok(K1Point {
                    k1,
                    joint: joint + 1,
                    alpha_others: alpha.to_vec(),
                    strict_intervals,
                    resolved_intervals,
                    resonance_intervals,
                })
            })
            .collect()
    }

    /// Everything: open loop, nominal (paper) gains, windows, uniform scale, design.
    pub fn run(&self) -> Result<Report, Error> {
        let c = &self.config;
        let n = self.closed_loop.joint_count();
        let gains = self.closed_loop.gains();
        let op = &self.operating_point;
        let strict = Criterion::Strict;

        let open_loop = OpenLoopReport {
            continuous_modes: self.open_loop_modes.clone(),
            zoh_spectral_radius: crate::eigen::spectral_radius(
                &self.closed_loop.plant().ad,
                "ZOH plant Ad",
            )?,
        };

        let nominal = self.loop_report(&c.alpha)?;
        let windows = self.joint_windows(&c.alpha, &strict)?;
        let uniform = self.uniform_window(&c.alpha, &strict)?;
        let uniform_resolved = if self.resonances.is_empty() {
            None
        } else {
            Some(self.uniform_window(&c.alpha, &self.resolved_band())?)
        };
        let (design, design_error) = match self.design(&c.alpha) {
            Ok(d) => {
                let margins = d
                    .windows
                    .iter()
                    .zip(&d.alpha)
                    .enumerate()
                    .map(|(j, (w, &a))| {
                        Margin::new(w, a, &c.scan, |b| self.limited_by(&d.alpha, j, b.unstable))
                    })
                    .collect();
                let closed_loop = self.loop_report(&d.alpha)?;
                let resonance_windows = (0..self.resonances.len())
                    .map(|k| self.resonance_window(&d.alpha, k))
                    .collect::<Result<Vec<_>, _>>()?;
                (
                    Some(DesignReport {
                        rule: DESIGN_RULE,
                        criterion: d.criterion.name(),
                        strictly_stable: closed_loop.stable,
                        scale_vs_nominal: d
                            .alpha
                            .iter()
                            .zip(&c.alpha)
                            .map(|(x, p)| x / p)
                            .collect(),
                        sweeps: d.sweeps,
                        uniform_scale: self.uniform_window(&d.alpha, &d.criterion)?,
                        closed_loop,
                        alpha: d.alpha,
                        windows_others_at_design: d.windows,
                        resonance_windows,
                        margins,
                    }),
                    None,
                )
            }
            Err(e @ Error::NoStableUniformScale { .. }) => (None, Some(e.to_string())),
            Err(e) => return Err(e),
        };

        let step_sensitivity = self.step_sensitivity()?;
        let strict_step_edge = self.strict_step_edge(&step_sensitivity)?;
        let others = design.as_ref().map_or(&c.alpha, |d| &d.alpha);
        let k1_sensitivity = self.k1_sensitivity(others)?;
        Ok(Report {
            schema: "stability-report/1",
            model: MODEL_STATEMENT,
            robot: c.robot.name.clone(),
            joints: n,
            step: c.step,
            horizon: c.horizon,
            max_amplification: c.max_amplification,
            operating_point: OperatingPointReport {
                q0: op.q0.clone(),
                x0: op.x0.clone(),
                holding_voltage: op.v0.clone(),
                equilibrium_residual: op.residual,
            },
            gains: GainsReport {
                kp: gains.kp,
                kd: gains.kd,
                k1: gains.k1,
                q: gains.q,
                p: gains.p,
                alpha_nominal: c.alpha.clone(),
                linearised: c
                    .alpha
                    .iter()
                    .enumerate()
                    .map(|(j, &a)| {
                        let g = linearised_gains(a, gains.k1, gains.p);
                        LinearisedGainsReport {
                            joint: j + 1,
                            proportional: g.proportional,
                            integral: g.integral,
                            double_integral: g.double_integral,
                        }
                    })
                    .collect(),
            },
            state_names: SampledLoop::state_names(n),
            notes: notes(),
            open_loop,
            unresolved_resonances: self.resonances.clone(),
            nominal,
            scan: c.scan,
            windows_others_at_nominal: windows,
            uniform_scale: uniform,
            uniform_scale_resolved_band: uniform_resolved,
            step_sensitivity,
            strict_step_edge,
            k1_sensitivity,
            design,
            design_error,
        })
    }
}

fn uniform_window(
    cl: &SampledLoop,
    alpha: &[f64],
    criterion: &Criterion,
    scan: &ScanSettings,
) -> Result<UniformWindow, Error> {
    let lo = alpha.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = alpha.iter().copied().fold(0.0, f64::max);
    let scan = ScanSettings {
        min: scan.min / lo,
        max: scan.max / hi,
        ..*scan
    };
    let mut scaled = alpha.to_vec();
    let intervals = stable_intervals(
        |s| {
            for (x, a) in scaled.iter_mut().zip(alpha) {
                *x = s * a;
            }
            cl.criterion_value(&scaled, criterion)
        },
        &scan,
    )?;
    Ok(UniformWindow {
        criterion: criterion.name(),
        alpha_reference: alpha.to_vec(),
        stable_at_unit_scale: intervals.iter().any(|iv| iv.contains(1.0, &scan)),
        intervals,
        scan,
    })
}

/// The interval with the largest log-width.
fn widest<'a>(intervals: &'a [StableInterval], scan: &ScanSettings) -> Option<&'a StableInterval> {
    intervals.iter().max_by(|a, b| {
        let wa = a.upper_or(scan) / a.lower_or(scan);
        let wb = b.upper_or(scan) / b.lower_or(scan);
        wa.total_cmp(&wb)
    })
}

fn notes() -> Vec<String> {
    [
        MODEL_STATEMENT,
        "operating point: the start of the trajectory, q0 = q_start at rest in static equilibrium \
         (docs/MODEL.md §1) under its holding voltage, which the DAFC supplies as the Z-Z centre yhat5*",
        "sampled-data loop of docs/MODEL.md §2: plant discretised exactly with zero-order hold over h; \
         each DAFC by its forward-Euler update (states int_e and yhat5), v_k = yhat5_k with no \
         added delay (the master sets inputs, reads v, passes it to the plant, then steps)",
        "near zero error only the Z-Z rule fires: v = yhat5, yhat5' = alpha (P12 x1 + P22 x2); \
         the other eight yhat_l per joint are first-order integrators with no input and no \
         effect on v (eigenvalue 1, invisible), excluded from Phi",
        "alpha and Q are interchangeable: P is linear in Q (eq. 28) and P enters the DAFC only \
         through alpha*P2 in (31), so (alpha, c*Q) runs exactly like (c*alpha, Q); the uniform \
         scale window is therefore also the window of a Q scale c with alpha fixed. Q is one \
         parameter shared by all joints, so a per-joint window can only be realised through alpha[i]",
        "s = ln(lambda)/h is the principal branch: a mode above the Nyquist frequency pi/h \
         (the joint-4 link mode near 4176 rad/s at h = 1 ms) appears aliased",
        "unresolved resonance: an open-loop plant mode with zeta < 0.01 and wn*h > 1 (fewer than \
         2*pi samples per period); the resolved-band criterion requires every other mode to decay \
         and lets such a resonance grow at most by max_amplification over horizon seconds; it is \
         used for the design only when no uniform scale is strictly stable",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}
