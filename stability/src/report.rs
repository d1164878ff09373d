//! The analysis' results: JSON for the report generator, a table for people.

use std::io::{self, Write};

use controllers::dafc::Symmetric2;
use serde::Serialize;

use crate::criterion::Resonance;
use crate::mode::Mode;
use crate::windows::{Boundary, ScanSettings, StableInterval, round_sig};

/// Everything the analysis found (the `--json` file).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Schema name and version: `stability-report/1`.
    pub schema: &'static str,
    /// Where the linearisation comes from.
    pub model: &'static str,
    /// The robot description's name.
    pub robot: String,
    /// Number of joints n.
    pub joints: usize,
    /// Communication step h (s).
    pub step: f64,
    /// T (s) of the resolved-band criterion and of the resonances' amplification.
    pub horizon: f64,
    /// A of the resolved-band criterion.
    pub max_amplification: f64,
    /// The equilibrium the plant is linearised at.
    pub operating_point: OperatingPointReport,
    /// The DAFC gains used.
    pub gains: GainsReport,
    /// Names of the 7n states of Φ.
    pub state_names: Vec<String>,
    /// Method notes (model, exclusions, α/Q equivalence, aliasing).
    pub notes: Vec<String>,
    /// The plant alone.
    pub open_loop: OpenLoopReport,
    /// Open-loop modes the sampled controller cannot resolve (see `notes`).
    pub unresolved_resonances: Vec<Resonance>,
    /// The loop with the nominal α (default: the paper's).
    pub nominal: LoopReport,
    /// The α grid of the windows.
    pub scan: ScanSettings,
    /// Per joint: the window of α_j with the other joints at the nominal α (strict).
    pub windows_others_at_nominal: Vec<JointWindow>,
    /// The window of a common scale s of the nominal α (≡ a Q scale), strict.
    pub uniform_scale: UniformWindow,
    /// The same by the resolved-band criterion (only if there are unresolved resonances).
    pub uniform_scale_resolved_band: Option<UniformWindow>,
    /// The strict uniform window of the nominal α at other communication steps.
    pub step_sensitivity: Vec<StepPoint>,
    /// The upper edge of the strictly stable range in h that starts at the smallest h of the
    /// step sensitivity (the first h at which no uniform scale of the nominal α is strictly
    /// stable any more), by bisection in h between the step-sensitivity points that bracket it
    /// (None: no bracket among them). Added in stability-report/1 (optional field).
    pub strict_step_edge: Option<StepEdge>,
    /// How the window of the unresolved resonance's joint (joint 4 on the SCARA) depends on
    /// k1 at this h, the other joints at the design α (or the nominal α if there is no
    /// design). Added in stability-report/1 (optional field).
    pub k1_sensitivity: Vec<K1Point>,
    /// The stable design, if the uniform scale has a stable window.
    pub design: Option<DesignReport>,
    /// Why there is no design, if there is none.
    pub design_error: Option<String>,
}

/// The equilibrium start of docs/MODEL.md §1.
#[derive(Debug, Clone, Serialize)]
pub struct OperatingPointReport {
    /// q0.
    pub q0: Vec<f64>,
    /// x0 (5n).
    pub x0: Vec<f64>,
    /// The holding voltage v0 (V).
    pub holding_voltage: Vec<f64>,
    /// max |f(x0, v0)|.
    pub equilibrium_residual: f64,
}

/// The DAFC gains (docs/MODEL.md §2).
#[derive(Debug, Clone, Serialize)]
pub struct GainsReport {
    /// kp.
    pub kp: f64,
    /// k_d.
    pub kd: f64,
    /// k_1.
    pub k1: f64,
    /// Q (m11 = Q[1,1], m12 = Q[1,2], m22 = Q[2,2]).
    pub q: Symmetric2,
    /// P of eq. (28).
    pub p: Symmetric2,
    /// The nominal α (default: the paper's).
    pub alpha_nominal: Vec<f64>,
    /// Each joint's linearised controller at the nominal α:
    /// v = proportional·e + integral·∫e + double_integral·∫∫e.
    pub linearised: Vec<LinearisedGainsReport>,
}

/// v = α [P22 e + (P12 + k1 P22) ∫e + k1 P12 ∫∫e] (docs/MODEL.md §6).
#[derive(Debug, Clone, Serialize)]
pub struct LinearisedGainsReport {
    /// 1-based joint.
    pub joint: usize,
    /// α P22 (V/rad or V/m).
    pub proportional: f64,
    /// α (P12 + k1 P22).
    pub integral: f64,
    /// α k1 P12.
    pub double_integral: f64,
}

/// The plant alone.
#[derive(Debug, Clone, Serialize)]
pub struct OpenLoopReport {
    /// Eigenvalues of A (continuous time), Re s descending, one of each conjugate pair.
    pub continuous_modes: Vec<Mode>,
    /// Spectral radius of Ad (1: the position integrators).
    pub zoh_spectral_radius: f64,
}

/// A closed loop with given α.
#[derive(Debug, Clone, Serialize)]
pub struct LoopReport {
    /// The adaptation gains.
    pub alpha: Vec<f64>,
    /// max |λ(Φ)|.
    pub spectral_radius: f64,
    /// spectral_radius < 1.
    pub stable: bool,
    /// max |λ| over the modes that are not an unresolved resonance's continuation.
    pub resolved_spectral_radius: f64,
    /// The unresolved resonances in this loop.
    pub resonances: Vec<ResonanceReport>,
    /// All 7n modes (one of each conjugate pair), |λ| descending: the first ones dominate.
    pub modes: Vec<Mode>,
}

/// The stability window of one joint's α.
#[derive(Debug, Clone, Serialize)]
pub struct JointWindow {
    /// 1-based joint.
    pub joint: usize,
    /// The α the joint has in the loop the window was taken about.
    pub alpha_nominal: f64,
    /// Whether that α lies in a stable interval.
    pub stable_at_nominal: bool,
    /// Stable intervals of α_j (empty: no stable α with the others as they are).
    pub intervals: Vec<StableInterval>,
    /// The same intervals as factors of `alpha_nominal` ([lower, upper], `null`: no bound in
    /// the scan): the equivalent Q scale if Q could be set for this joint alone.
    pub scale_intervals: Vec<[Option<f64>; 2]>,
}

/// An unresolved resonance in a closed loop.
#[derive(Debug, Clone, Serialize)]
pub struct ResonanceReport {
    /// 1-based joint.
    pub joint: usize,
    /// Its open-loop ωn (rad/s).
    pub natural_frequency: f64,
    /// |λ| of its closed-loop continuation.
    pub modulus: f64,
    /// σ = ln|λ| / h (1/s): > 0 grows.
    pub growth_rate: f64,
    /// e^{σ T}: its growth over the horizon T.
    pub amplification_over_horizon: f64,
}

/// Where an unresolved resonance decays, as a window of its joint's α.
#[derive(Debug, Clone, Serialize)]
pub struct ResonanceWindow {
    /// 1-based joint of the resonance (whose α is scanned).
    pub joint: usize,
    /// Its open-loop ωn (rad/s).
    pub natural_frequency: f64,
    /// Intervals of α_joint on which the resonance's |λ| < 1.
    pub intervals: Vec<StableInterval>,
}

/// The strict uniform window at one communication step.
#[derive(Debug, Clone, Serialize)]
pub struct StepPoint {
    /// h (s).
    pub step: f64,
    /// How many unresolved resonances the plant has at this h.
    pub unresolved_resonances: usize,
    /// Stable intervals of the common scale s of the nominal α (empty: none).
    pub intervals: Vec<StableInterval>,
}

/// The edge of the strictly stable range in h: some uniform scale of the nominal α is
/// strictly stable at `stable_step`, none at `unstable_step`.
#[derive(Debug, Clone, Serialize)]
pub struct StepEdge {
    /// The edge, geometric mean of the bracket (s).
    pub step: f64,
    /// The bracket's end at which a strictly stable scale exists (s).
    pub stable_step: f64,
    /// The bracket's end at which none exists (s).
    pub unstable_step: f64,
    /// The strict uniform window at `stable_step`.
    pub intervals_at_stable_step: Vec<StableInterval>,
}

/// The windows of one joint's α at one k1.
#[derive(Debug, Clone, Serialize)]
pub struct K1Point {
    /// k1 of (14)–(15).
    pub k1: f64,
    /// 1-based joint whose α is scanned.
    pub joint: usize,
    /// The other joints' α (the scanned joint's entry is where the scan starts from).
    pub alpha_others: Vec<f64>,
    /// Intervals of α_joint on which the whole loop is strictly stable (empty: none).
    pub strict_intervals: Vec<StableInterval>,
    /// Intervals of α_joint on which every mode but the unresolved resonances decays (the
    /// joint's own loop: its lower bound).
    pub resolved_intervals: Vec<StableInterval>,
    /// Intervals of α_joint on which the resonance itself decays (its upper bound).
    pub resonance_intervals: Vec<StableInterval>,
}

/// The window of a common scale s: α = s · alpha_reference.
#[derive(Debug, Clone, Serialize)]
pub struct UniformWindow {
    /// The criterion of the window.
    pub criterion: String,
    /// The α scaled.
    pub alpha_reference: Vec<f64>,
    /// Whether s = 1 is stable.
    pub stable_at_unit_scale: bool,
    /// Stable intervals of s (equally: of the Q scale c with α = alpha_reference).
    pub intervals: Vec<StableInterval>,
    /// The s grid.
    pub scan: ScanSettings,
}

/// Multiplicative gain margins of a design α_j inside its window.
#[derive(Debug, Clone, Serialize)]
pub struct Margin {
    /// 1-based joint.
    pub joint: usize,
    /// α_j / lower bound (`null`: no lower bound in the scan).
    pub down: Option<f64>,
    /// upper bound / α_j (`null`: no upper bound in the scan).
    pub up: Option<f64>,
    /// 20 log10(down) (dB).
    pub down_db: Option<f64>,
    /// 20 log10(up) (dB).
    pub up_db: Option<f64>,
    /// What fails just below the lower bound: `resolved modes` (a mode goes unstable) or
    /// `resonance growth` (an unresolved resonance grows more than A over T).
    pub down_limited_by: Option<&'static str>,
    /// What fails just above the upper bound.
    pub up_limited_by: Option<&'static str>,
}

impl Margin {
    /// The margins of `alpha` in `w`; `limited_by(boundary)` names what fails just outside.
    pub(crate) fn new(
        w: &JointWindow,
        alpha: f64,
        scan: &ScanSettings,
        mut limited_by: impl FnMut(&Boundary) -> Option<&'static str>,
    ) -> Self {
        let iv = w.intervals.iter().find(|iv| iv.contains(alpha, scan));
        let lower = iv.and_then(|iv| iv.lower);
        let upper = iv.and_then(|iv| iv.upper);
        let down = lower.map(|b| alpha / b.value);
        let up = upper.map(|b| b.value / alpha);
        Self {
            joint: w.joint,
            down,
            up,
            down_db: down.map(|x| 20.0 * x.log10()),
            up_db: up.map(|x| 20.0 * x.log10()),
            down_limited_by: lower.as_ref().and_then(&mut limited_by),
            up_limited_by: upper.as_ref().and_then(&mut limited_by),
        }
    }
}

/// The stable design of docs/MODEL.md §5/§6.
#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    /// The rule that chose α.
    pub rule: &'static str,
    /// The criterion its windows used.
    pub criterion: String,
    /// Whether the design's spectral radius is below 1.
    pub strictly_stable: bool,
    /// The design α.
    pub alpha: Vec<f64>,
    /// α_design / α_nominal per joint (the equivalent Q scale if Q could be set per joint).
    pub scale_vs_nominal: Vec<f64>,
    /// Gauss–Seidel sweeps used.
    pub sweeps: usize,
    /// The loop with the design α.
    pub closed_loop: LoopReport,
    /// Per joint: the window of α_j with the others at the design.
    pub windows_others_at_design: Vec<JointWindow>,
    /// Per unresolved resonance: where its own joint's α (others at the design) lets it decay.
    pub resonance_windows: Vec<ResonanceWindow>,
    /// Per joint: the margins to the window's edges.
    pub margins: Vec<Margin>,
    /// The window of a common scale s of the design α (≡ its Q-scale window).
    pub uniform_scale: UniformWindow,
}

/// How many modes the table lists per loop.
const TABLE_MODES: usize = 8;

impl Report {
    /// The human-readable table (`cargo run --release -p stability`).
    pub fn write_table(&self, w: &mut impl Write) -> io::Result<()> {
        let g = &self.gains;
        writeln!(
            w,
            "Stability of the linearised sampled-data loop [docs/MODEL.md §6]"
        )?;
        writeln!(w, "  model: {}", self.model)?;
        writeln!(
            w,
            "  robot: {} ({} joints), h = {} s, q0 = {}, holding voltage v0 = {} V",
            self.robot,
            self.joints,
            self.step,
            fmt_list(&self.operating_point.q0),
            fmt_list(&self.operating_point.holding_voltage)
        )?;
        writeln!(
            w,
            "  DAFC: kp = {}, kd = {}, k1 = {}, Q = [[{}, {}], [{}, {}]], P = [[{:.6}, {:.6}], [{:.6}, {:.6}]]",
            g.kp,
            g.kd,
            g.k1,
            g.q.m11,
            g.q.m12,
            g.q.m12,
            g.q.m22,
            g.p.m11,
            g.p.m12,
            g.p.m12,
            g.p.m22
        )?;
        writeln!(
            w,
            "  Phi: 7n = {} states (plant 5n, int_e and yhat5 per joint); the other 8 yhat_l per \
             joint are inputless integrators at first order (lambda = 1, unobservable), excluded",
            7 * self.joints
        )?;
        writeln!(w)?;
        writeln!(
            w,
            "Linearised DAFC at the nominal alpha: v = kP e + kI ∫e + kII ∫∫e"
        )?;
        writeln!(w, "  joint      alpha         kP         kI        kII")?;
        for (l, a) in g.linearised.iter().zip(&g.alpha_nominal) {
            writeln!(
                w,
                "  {:>5} {:>10} {:>10.4} {:>10.4} {:>10.4}",
                l.joint,
                sig(*a),
                l.proportional,
                l.integral,
                l.double_integral
            )?;
        }
        writeln!(w)?;
        writeln!(
            w,
            "Open-loop plant, continuous eigenvalues of A (slowest first)"
        )?;
        write_continuous_modes(w, &self.open_loop.continuous_modes)?;
        writeln!(
            w,
            "  ZOH plant spectral radius: {:.9} (position integrators)",
            self.open_loop.zoh_spectral_radius
        )?;
        for r in &self.unresolved_resonances {
            writeln!(
                w,
                "  unresolved resonance: joint {} at {:.1} rad/s, zeta = {:.3e}, wn*h = {:.3} (> 1: fewer than 2 pi samples a period)",
                r.joint, r.natural_frequency, r.damping_ratio, r.omega_h
            )?;
        }
        writeln!(w)?;
        writeln!(
            w,
            "Closed loop, nominal alpha = {}",
            fmt_list(&self.nominal.alpha)
        )?;
        write_loop(w, &self.nominal, self.horizon)?;
        writeln!(w)?;
        writeln!(
            w,
            "Stability window of each alpha_j, others at the nominal alpha (strict; scan {:e}..{:e}; 3 s.f.)",
            self.scan.min, self.scan.max
        )?;
        write_windows(w, &self.windows_others_at_nominal)?;
        writeln!(w)?;
        write_uniform(w, &self.uniform_scale, "nominal")?;
        if let Some(u) = &self.uniform_scale_resolved_band {
            write_uniform(w, u, "nominal")?;
        }
        if !self.step_sensitivity.is_empty() {
            writeln!(w)?;
            writeln!(
                w,
                "Sensitivity to the step: strict window of the uniform scale s of the nominal alpha"
            )?;
            writeln!(w, "  h (ms)  unresolved  s window")?;
            for p in &self.step_sensitivity {
                let iv = if p.intervals.is_empty() {
                    "no stable scale".to_string()
                } else {
                    p.intervals
                        .iter()
                        .map(fmt_interval)
                        .collect::<Vec<_>>()
                        .join(" U ")
                };
                writeln!(
                    w,
                    "  {:>6.3}  {:>10}  {}",
                    p.step * 1e3,
                    p.unresolved_resonances,
                    iv
                )?;
            }
        }
        if let Some(e) = &self.strict_step_edge {
            writeln!(
                w,
                "  edge of the strictly stable range (bisection in h): h = {:.4} ms (a stable scale at {:.6}, none at {:.6})",
                e.step * 1e3,
                e.stable_step * 1e3,
                e.unstable_step * 1e3
            )?;
        }
        if !self.k1_sensitivity.is_empty() {
            writeln!(w)?;
            writeln!(
                w,
                "Sensitivity to k1 at h = {} ms: window of alpha_j of the resonance's joint, others at the design alpha",
                sig(self.step * 1e3)
            )?;
            writeln!(
                w,
                "  k1      joint  strict window          own loop (resolved modes)  resonance decays"
            )?;
            // 4 significant figures: these windows can be a few per cent wide.
            let list = |v: &[StableInterval]| {
                if v.is_empty() {
                    "none".to_string()
                } else {
                    v.iter()
                        .map(|iv| {
                            let end = |b: Option<Boundary>| {
                                b.map_or("(none in scan)".to_string(), |b| {
                                    format!("{}", round_sig(b.value, 4))
                                })
                            };
                            format!("[{}, {}]", end(iv.lower), end(iv.upper))
                        })
                        .collect::<Vec<_>>()
                        .join(" U ")
                }
            };
            for p in &self.k1_sensitivity {
                writeln!(
                    w,
                    "  {:<7} {:>5}  {:<22} {:<26} {}",
                    sig(p.k1),
                    p.joint,
                    list(&p.strict_intervals),
                    list(&p.resolved_intervals),
                    list(&p.resonance_intervals)
                )?;
            }
        }
        writeln!(w)?;
        match (&self.design, &self.design_error) {
            (Some(d), _) => {
                writeln!(w, "Stable design")?;
                writeln!(w, "  rule: {}", d.rule)?;
                writeln!(w, "  criterion: {}", d.criterion)?;
                writeln!(
                    w,
                    "  alpha = {} (x nominal: {}), {} sweeps",
                    fmt_list(&d.alpha),
                    fmt_list(&d.scale_vs_nominal),
                    d.sweeps
                )?;
                if !d.strictly_stable {
                    writeln!(
                        w,
                        "  NOTE: not strictly stable (spectral radius >= 1): no alpha is, at this h; see the resonance line"
                    )?;
                }
                write_loop(w, &d.closed_loop, self.horizon)?;
                writeln!(
                    w,
                    "  windows of alpha_j, others at the design ({}):",
                    d.criterion
                )?;
                write_windows(w, &d.windows_others_at_design)?;
                for m in &d.margins {
                    writeln!(
                        w,
                        "    joint {}: margin down x{} ({} dB, {}), up x{} ({} dB, {})",
                        m.joint,
                        opt(m.down),
                        opt(m.down_db),
                        m.down_limited_by.unwrap_or("-"),
                        opt(m.up),
                        opt(m.up_db),
                        m.up_limited_by.unwrap_or("-")
                    )?;
                }
                for r in &d.resonance_windows {
                    let iv = if r.intervals.is_empty() {
                        "never".to_string()
                    } else {
                        r.intervals
                            .iter()
                            .map(fmt_interval)
                            .collect::<Vec<_>>()
                            .join(" U ")
                    };
                    writeln!(
                        w,
                        "    the joint-{} resonance ({:.0} rad/s) itself decays only for alpha_{} in {}",
                        r.joint, r.natural_frequency, r.joint, iv
                    )?;
                }
                write_uniform(w, &d.uniform_scale, "design")?;
            }
            (None, Some(e)) => writeln!(w, "Stable design: none ({e})")?,
            (None, None) => {}
        }
        Ok(())
    }
}

fn write_loop(w: &mut impl Write, l: &LoopReport, horizon: f64) -> io::Result<()> {
    writeln!(
        w,
        "  spectral radius {:.9} -> {}; without unresolved resonances {:.9} -> {}",
        l.spectral_radius,
        stability_word(l.stable),
        l.resolved_spectral_radius,
        stability_word(l.resolved_spectral_radius < 1.0)
    )?;
    for r in &l.resonances {
        writeln!(
            w,
            "  resonance of joint {} ({:.0} rad/s): |lambda| = {:.9}, growth rate {:+.4} 1/s, x{:.3} over {} s",
            r.joint,
            r.natural_frequency,
            r.modulus,
            r.growth_rate,
            r.amplification_over_horizon,
            horizon
        )?;
    }
    write_discrete_modes(w, &l.modes)
}

fn cluster(m: &Mode) -> String {
    if m.multiplicity > 1 {
        format!("  (cluster of {}: shared participation)", m.multiplicity)
    } else {
        String::new()
    }
}

fn stability_word(stable: bool) -> &'static str {
    if stable { "STABLE" } else { "UNSTABLE" }
}

fn sig(x: f64) -> String {
    let r = round_sig(x, 3);
    if r == 0.0 || (1e-2..1e5).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

fn opt(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| format!("{x:.3}"))
}

fn fmt_list(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| sig(*x)).collect();
    format!("({})", parts.join(", "))
}

fn fmt_interval(iv: &StableInterval) -> String {
    let lo = iv.lower.map_or("(none in scan)".into(), |b| sig(b.value));
    let hi = iv.upper.map_or("(none in scan)".into(), |b| sig(b.value));
    format!("[{lo}, {hi}]")
}

fn write_windows(w: &mut impl Write, windows: &[JointWindow]) -> io::Result<()> {
    writeln!(
        w,
        "  joint   alpha_j held  stable?  stable alpha_j [lower, upper]  (x alpha_j held = equivalent Q scale)"
    )?;
    for jw in windows {
        let iv = if jw.intervals.is_empty() {
            "no stable alpha".to_string()
        } else {
            jw.intervals
                .iter()
                .zip(&jw.scale_intervals)
                .map(|(iv, [lo, hi])| {
                    let f = |x: &Option<f64>| x.map_or("-".to_string(), sig);
                    format!("{}  (x{}..x{})", fmt_interval(iv), f(lo), f(hi))
                })
                .collect::<Vec<_>>()
                .join(" U ")
        };
        writeln!(
            w,
            "  {:>5}  {:>13}  {:>7}  {}",
            jw.joint,
            sig(jw.alpha_nominal),
            if jw.stable_at_nominal { "yes" } else { "no" },
            iv
        )?;
    }
    Ok(())
}

fn write_uniform(w: &mut impl Write, u: &UniformWindow, what: &str) -> io::Result<()> {
    writeln!(
        w,
        "Uniform scale s of the {what} alpha (= Q scale c with alpha fixed; scan s {}..{}), {}:",
        sig(u.scan.min),
        sig(u.scan.max),
        u.criterion
    )?;
    if u.intervals.is_empty() {
        return writeln!(w, "    no stable scale");
    }
    for iv in &u.intervals {
        let alpha_lo: Vec<f64> = u
            .alpha_reference
            .iter()
            .map(|a| a * iv.lower_or(&u.scan))
            .collect();
        let alpha_hi: Vec<f64> = u
            .alpha_reference
            .iter()
            .map(|a| a * iv.upper_or(&u.scan))
            .collect();
        writeln!(
            w,
            "    s in {}  i.e. alpha from {} to {}",
            fmt_interval(iv),
            fmt_list(&alpha_lo),
            fmt_list(&alpha_hi)
        )?;
    }
    writeln!(w, "    s = 1 is {}", stability_word(u.stable_at_unit_scale))
}

fn write_discrete_modes(w: &mut impl Write, modes: &[Mode]) -> io::Result<()> {
    writeln!(
        w,
        "      |lambda|   lambda                      s = ln(lambda)/h (1/s)      wn (rad/s)   zeta     joint (share)  top state"
    )?;
    for m in modes.iter().take(TABLE_MODES) {
        let z = m.z.expect("discrete mode");
        writeln!(
            w,
            "  {:>12.9} {:>+11.8}{:>+11.8}i  {:>+12.4}{:>+12.4}i  {:>11.4}  {:>7}  {:>5} ({:>4.0}%)   {}{}",
            m.modulus.unwrap_or(f64::NAN),
            z.re,
            z.im,
            m.s.re,
            m.s.im,
            m.natural_frequency,
            m.damping_ratio.map_or("-".into(), |z| format!("{z:.4}")),
            m.joint,
            100.0 * m.joint_participation[m.joint - 1],
            m.dominant_state,
            cluster(m)
        )?;
    }
    Ok(())
}

fn write_continuous_modes(w: &mut impl Write, modes: &[Mode]) -> io::Result<()> {
    writeln!(
        w,
        "      s (1/s)                        wn (rad/s)   zeta     joint (share)  top state"
    )?;
    for m in modes {
        writeln!(
            w,
            "  {:>+14.6}{:>+14.6}i  {:>11.4}  {:>7}  {:>5} ({:>4.0}%)   {}{}",
            m.s.re,
            m.s.im,
            m.natural_frequency,
            m.damping_ratio.map_or("-".into(), |z| format!("{z:.4}")),
            m.joint,
            100.0 * m.joint_participation[m.joint - 1],
            m.dominant_state,
            cluster(m)
        )?;
    }
    Ok(())
}
