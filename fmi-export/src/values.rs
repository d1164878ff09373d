//! The values of a model's variables, indexed by value reference (one vector per type).

use serde::{Deserialize, Serialize};

use crate::model::{BooleanRef, IntegerRef, RealRef, RealVector};

/// Every variable's current value; the FMI layer's getters and setters read and write these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Values {
    pub(crate) real: Vec<f64>,
    pub(crate) integer: Vec<i32>,
    pub(crate) boolean: Vec<bool>,
}

impl Values {
    pub fn real(&self, r: RealRef) -> f64 {
        self.real[r.0 as usize]
    }

    pub fn set_real(&mut self, r: RealRef, value: f64) {
        self.real[r.0 as usize] = value;
    }

    /// `len` consecutive Real values starting at `first` (a vector variable such as `q[1..n]`).
    pub fn reals(&self, first: RealRef, len: usize) -> &[f64] {
        &self.real[first.0 as usize..first.0 as usize + len]
    }

    /// Mutable access to `len` consecutive Real values starting at `first`.
    pub fn reals_mut(&mut self, first: RealRef, len: usize) -> &mut [f64] {
        &mut self.real[first.0 as usize..first.0 as usize + len]
    }

    /// The values of a vector variable.
    pub fn vector(&self, v: RealVector) -> &[f64] {
        self.reals(v.first, v.len)
    }

    /// The values of a vector variable, mutably.
    pub fn vector_mut(&mut self, v: RealVector) -> &mut [f64] {
        self.reals_mut(v.first, v.len)
    }

    pub fn integer(&self, r: IntegerRef) -> i32 {
        self.integer[r.0 as usize]
    }

    pub fn boolean(&self, r: BooleanRef) -> bool {
        self.boolean[r.0 as usize]
    }

    /// How many Real values there are.
    pub fn real_count(&self) -> usize {
        self.real.len()
    }

    /// Whether both hold the same number of values of each type.
    pub fn same_shape(&self, other: &Values) -> bool {
        self.real.len() == other.real.len()
            && self.integer.len() == other.integer.len()
            && self.boolean.len() == other.boolean.len()
    }
}
