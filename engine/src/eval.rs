//! Evaluation of a model at a list of (light, view) pairs: the rows, and their values on the CPU
//! (f64, all cores); the GPU's are `gpu::eval` (`shaders/eval.wgsl`), `Backend::evaluate` chooses.

use rayon::prelude::*;

use crate::geometry::direction;
use crate::model::{self, EvalOptions, Model};

/// One evaluation: directions in radians and the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalRow {
    pub theta_i: f64,
    pub phi_i: f64,
    pub theta_r: f64,
    pub phi_r: f64,
    pub sigma: f64,
    pub k: f64,
}

impl EvalRow {
    /// The value on the CPU, in f64.
    pub fn value(&self, model: Model, opts: EvalOptions) -> f64 {
        let l = direction(self.theta_i, self.phi_i);
        let v = direction(self.theta_r, self.phi_r);
        model::value(model, opts, l, v, self.sigma, self.k)
    }
}

/// The value of `model` at every row, in f64 on every core (`Backend::evaluate` chooses).
pub fn evaluate_cpu(model: Model, opts: EvalOptions, rows: &[EvalRow]) -> Vec<f64> {
    rows.par_iter().map(|r| r.value(model, opts)).collect()
}
