//! Fixed-step integrators for the plant over one communication step (inputs held, ZOH).
//!
//! The choice of method and default step is argued, with measurements, in `INTEGRATOR.md`.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::Error;

/// Integration method for the internal steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum IntegrationMethod {
    /// Classic 4th-order Runge–Kutta (4 right-hand-side evaluations per step). Explicit: it
    /// must resolve the fastest mode (≈ 4176 rad/s on the SCARA) to be accurate.
    Rk4,
    /// Exponential time-differencing RK4 (ETDRK4, Cox & Matthews 2002; 4 right-hand-side
    /// evaluations per step) with the stiff linear part — the links on their springs, coupled
    /// through D(q) across all joints, and the motors/armatures (their mixing of the modes
    /// where motors differ stays explicit) — integrated exactly in modal coordinates (see the
    /// `exponential` module and `INTEGRATOR.md`). The default.
    ExponentialRk4,
}

/// Integrator settings (the FMU exposes them as parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntegratorSettings {
    /// Method for the internal steps.
    pub method: IntegrationMethod,
    /// Largest internal step (s). A communication step h is split into
    /// `ceil(h / max_internal_step)` equal internal steps.
    pub max_internal_step: f64,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            method: IntegrationMethod::ExponentialRk4,
            max_internal_step: Self::DEFAULT_MAX_INTERNAL_STEP,
        }
    }
}

impl IntegratorSettings {
    /// Default largest internal step (s); see `INTEGRATOR.md` for the convergence evidence.
    pub const DEFAULT_MAX_INTERNAL_STEP: f64 = 1e-3;

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.max_internal_step.is_finite() && self.max_internal_step > 0.0) {
            return Err(Error::InvalidSetting {
                setting: "max_internal_step",
                value: self.max_internal_step,
                reason: "must be finite and positive",
            });
        }
        Ok(())
    }

    /// Number of equal internal steps for a communication step `h`.
    pub fn internal_steps(&self, h: f64) -> usize {
        // The small slack keeps h = k · max_internal_step at k steps despite rounding.
        let steps = (h / self.max_internal_step * (1.0 - 1e-12)).ceil();
        (steps as usize).max(1)
    }
}

/// Scratch vectors of the integrators (5n each); never carry information between steps.
#[derive(Debug, Clone)]
pub(crate) struct IntegratorBuffers {
    k1: DVector<f64>,
    k2: DVector<f64>,
    k3: DVector<f64>,
    k4: DVector<f64>,
    tmp: DVector<f64>,
}

impl IntegratorBuffers {
    pub(crate) fn new(len: usize) -> Self {
        Self {
            k1: DVector::zeros(len),
            k2: DVector::zeros(len),
            k3: DVector::zeros(len),
            k4: DVector::zeros(len),
            tmp: DVector::zeros(len),
        }
    }
}

/// One internal step of `method` from x (in place) with step h; `f(x, dx)` is the
/// right-hand side with the inputs already bound.
pub(crate) fn step<E>(
    method: IntegrationMethod,
    buffers: &mut IntegratorBuffers,
    x: &mut [f64],
    h: f64,
    mut f: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
) -> Result<(), E> {
    match method {
        IntegrationMethod::ExponentialRk4 => unreachable!("handled by the plant"),
        IntegrationMethod::Rk4 => {
            let IntegratorBuffers {
                k1,
                k2,
                k3,
                k4,
                tmp,
            } = buffers;
            let (k1, k2, k3, k4, tmp) = (
                k1.as_mut_slice(),
                k2.as_mut_slice(),
                k3.as_mut_slice(),
                k4.as_mut_slice(),
                tmp.as_mut_slice(),
            );
            let half = 0.5 * h;
            f(x, k1)?;
            for i in 0..x.len() {
                tmp[i] = x[i] + half * k1[i];
            }
            f(tmp, k2)?;
            for i in 0..x.len() {
                tmp[i] = x[i] + half * k2[i];
            }
            f(tmp, k3)?;
            for i in 0..x.len() {
                tmp[i] = x[i] + h * k3[i];
            }
            f(tmp, k4)?;
            let sixth = h / 6.0;
            for i in 0..x.len() {
                x[i] += sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            Ok(())
        }
    }
}
