//! What "stable" means for a window: strictly (every mode of Φ inside the unit circle) or, when
//! that is impossible because of a resonance the sampled controller cannot resolve, every other
//! mode strictly and that resonance's growth bounded over the scenario.

use serde::Serialize;

use crate::eigen::{Complex64, eigenvalues};
use crate::mode::Mode;
use crate::{Error, SampledLoop};

/// An open-loop plant mode that the sampled controller cannot resolve: an almost undamped
/// resonance (ζ < [`Self::MAX_DAMPING`]) sampled fewer than 2π times per period
/// (ωn h > [`Self::MIN_OMEGA_H`]). Its closed-loop fate is decided by the phase of the
/// zero-order hold and of the forward-Euler update at ω, not by the loop's design: feedback of
/// any size tips its tiny damping one way or the other. On the SCARA at h = 1 ms this is the
/// joint-4 link on its spring (ω ≈ 4176 rad/s, ωh ≈ 4.2, ζ ≈ 1e-7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Resonance {
    /// 1-based joint whose states carry the mode.
    pub joint: usize,
    /// Open-loop continuous eigenvalue s (Im s > 0).
    pub s: crate::ComplexValue,
    /// ωn = |s| (rad/s).
    pub natural_frequency: f64,
    /// Open-loop ζ.
    pub damping_ratio: f64,
    /// ωn h.
    pub omega_h: f64,
    /// The open-loop discrete eigenvalue e^{s h} (Im ≥ 0 member), where its closed-loop
    /// continuation is looked for.
    #[serde(skip)]
    pub(crate) z_open: Complex64,
}

impl Resonance {
    /// Largest open-loop ζ of a mode treated as an unresolved resonance.
    pub const MAX_DAMPING: f64 = 0.01;
    /// Smallest ωn h of a mode treated as an unresolved resonance (fewer than 2π samples per
    /// period).
    pub const MIN_OMEGA_H: f64 = 1.0;

    /// The unresolved resonances among the open-loop plant modes, for step `h`.
    pub fn find(open_loop_modes: &[Mode], h: f64) -> Vec<Self> {
        open_loop_modes
            .iter()
            .filter(|m| {
                m.s.im > 0.0
                    && m.natural_frequency * h > Self::MIN_OMEGA_H
                    && m.damping_ratio.is_some_and(|z| z < Self::MAX_DAMPING)
            })
            .map(|m| Self {
                joint: m.joint,
                s: m.s,
                natural_frequency: m.natural_frequency,
                damping_ratio: m.damping_ratio.unwrap_or(0.0),
                omega_h: m.natural_frequency * h,
                z_open: (Complex64::new(m.s.re, m.s.im) * h).exp(),
            })
            .collect()
    }
}

/// The test a gain must pass to be inside a window.
#[derive(Debug, Clone, PartialEq)]
pub enum Criterion {
    /// ρ(Φ) < 1: every mode decays (the stability of the linearised loop).
    Strict,
    /// Every mode except the unresolved `resonances` decays, and each resonance grows by at
    /// most `max_amplification` over `horizon` seconds: |λ| < A^{h/T}.
    ResolvedBand {
        /// The resonances left out of the strict test.
        resonances: Vec<Resonance>,
        /// T (s): the scenario's duration (docs/MODEL.md §3: t_f = 15 s).
        horizon: f64,
        /// A: the largest growth factor of a resonance accepted over T.
        max_amplification: f64,
    },
}

impl Criterion {
    /// A short name for the report.
    pub fn name(&self) -> String {
        match self {
            Criterion::Strict => "strict: spectral radius < 1".into(),
            Criterion::ResolvedBand {
                resonances,
                horizon,
                max_amplification,
            } => {
                let list: Vec<String> = resonances
                    .iter()
                    .map(|r| format!("joint {} at {:.0} rad/s", r.joint, r.natural_frequency))
                    .collect();
                format!(
                    "resolved band: every mode decays except the unresolved resonance(s) [{}], \
                     which may grow at most x{max_amplification} over {horizon} s",
                    list.join(", ")
                )
            }
        }
    }
}

/// The closed-loop eigenvalues split into the resonances' continuations and the rest.
#[derive(Debug, Clone)]
pub struct SplitSpectrum {
    /// max |λ| over all modes.
    pub spectral_radius: f64,
    /// max |λ| over the modes that are not a resonance's continuation.
    pub resolved_spectral_radius: f64,
    /// |λ| of each resonance's continuation (the eigenvalue nearest its open-loop e^{sh}).
    pub resonance_moduli: Vec<f64>,
}

impl SplitSpectrum {
    /// Splits the eigenvalues of Φ(α).
    pub fn new(cl: &SampledLoop, alpha: &[f64], resonances: &[Resonance]) -> Result<Self, Error> {
        let mut values = eigenvalues(&cl.matrix(alpha), "closed-loop matrix")?;
        let spectral_radius = values.iter().map(|l| l.norm()).fold(0.0, f64::max);
        let mut resonance_moduli = Vec::with_capacity(resonances.len());
        for r in resonances {
            // The continuation of the pair e^{±sh}: the nearest eigenvalue to each member.
            let mut modulus: f64 = 0.0;
            for target in [r.z_open, r.z_open.conj()] {
                if let Some((k, _)) = values
                    .iter()
                    .enumerate()
                    .min_by(|a, b| (a.1 - target).norm().total_cmp(&(b.1 - target).norm()))
                {
                    modulus = modulus.max(values[k].norm());
                    values.swap_remove(k);
                }
            }
            resonance_moduli.push(modulus);
        }
        let resolved_spectral_radius = values.iter().map(|l| l.norm()).fold(0.0, f64::max);
        Ok(Self {
            spectral_radius,
            resolved_spectral_radius,
            resonance_moduli,
        })
    }
}

impl SampledLoop {
    /// A number below 1 exactly when Φ(α) passes `criterion`: ρ for [`Criterion::Strict`];
    /// for [`Criterion::ResolvedBand`], max(ρ_resolved, |λ_res| / A^{h/T}).
    pub fn criterion_value(&self, alpha: &[f64], criterion: &Criterion) -> Result<f64, Error> {
        match criterion {
            Criterion::Strict => self.spectral_radius(alpha),
            Criterion::ResolvedBand {
                resonances,
                horizon,
                max_amplification,
            } => {
                let split = SplitSpectrum::new(self, alpha, resonances)?;
                let allowed = max_amplification.powf(self.step() / horizon);
                Ok(split
                    .resonance_moduli
                    .iter()
                    .map(|m| m / allowed)
                    .fold(split.resolved_spectral_radius, f64::max))
            }
        }
    }
}
