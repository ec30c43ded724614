//! Evaluation of a model at a list of (light, view) pairs, on the CPU (f64, all cores) or the GPU
//! (f32, `shaders/eval.wgsl`).

use rayon::prelude::*;

use crate::geometry::direction;
use crate::gpu::eval::EvalKernel;
use crate::gpu::GpuContext;
use crate::model::{self, EvalOptions, Model};
use crate::Result;

/// Where to compute.
#[derive(Clone, Copy)]
pub enum Backend<'a> {
    /// f64 on every core.
    Cpu,
    /// f32 through wgpu.
    Gpu(&'a GpuContext),
}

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

/// The value of `model` at every row.
pub fn evaluate(backend: Backend<'_>, model: Model, opts: EvalOptions, rows: &[EvalRow]) -> Result<Vec<f64>> {
    match backend {
        Backend::Cpu => Ok(rows.par_iter().map(|r| r.value(model, opts)).collect()),
        Backend::Gpu(ctx) => {
            // Directions in f64, rounded once to f32.
            let packed: Vec<[[f32; 4]; 2]> = rows
                .iter()
                .map(|r| {
                    let (l, v) = (direction(r.theta_i, r.phi_i), direction(r.theta_r, r.phi_r));
                    [[l.x, l.y, l.z, r.sigma].map(|x| x as f32), [v.x, v.y, v.z, r.k].map(|x| x as f32)]
                })
                .collect();
            let values = EvalKernel::new(ctx)?.run(ctx, model, opts, &packed)?;
            Ok(values.into_iter().map(f64::from).collect())
        }
    }
}
