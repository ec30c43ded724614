//! `tson bench fit`: per-texel fits at the paper's 69 captures, GPU against CPU, separable against
//! plain, SciPy per fit on a subsample of the same texels, and "model only what a scene needs":
//! TSON everywhere against the auto model with and without its lobe probe.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use super::data::{texels, Texels};
use super::suite::{masked_run, MaskedRow};
use super::{scipy, time_runs, Spread};
use crate::fit::{self, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver};
use crate::gpu::fit::{self as gpu_fit, Batch};
use crate::gpu::GpuContext;
use crate::{plan, Result};

/// What to run.
#[derive(Clone, Debug)]
pub struct FitBenchOptions {
    /// Texels fitted on the GPU per run.
    pub texels: usize,
    /// Texels fitted on the CPU per run (its rate is per fit, so a subsample suffices).
    pub cpu_texels: usize,
    pub repeats: usize,
    /// Texels SciPy fits (0: not run), and the Python it runs in.
    pub scipy_texels: usize,
    pub python: Option<PathBuf>,
    pub max_iterations: u32,
    /// Multiplicative noise on the simulated values, relative standard deviation.
    pub noise: f64,
}

/// |Δσ| and |Δk| against the truth: (σ median, σ max, k median, k max).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Errors {
    pub sigma_median: f64,
    pub sigma_max: f64,
    pub k_median: f64,
    pub k_max: f64,
}

impl Errors {
    pub fn of(results: &[FitResult], truth: &[[f64; 3]]) -> Errors {
        let mut ds: Vec<f64> = results.iter().zip(truth).map(|(r, t)| (r.sigma - t[0]).abs()).collect();
        let mut dk: Vec<f64> = results.iter().zip(truth).map(|(r, t)| (r.k - t[1]).abs()).collect();
        ds.sort_by(f64::total_cmp);
        dk.sort_by(f64::total_cmp);
        Errors {
            sigma_median: ds[ds.len() / 2],
            sigma_max: ds[ds.len() - 1],
            k_median: dk[dk.len() / 2],
            k_max: dk[dk.len() - 1],
        }
    }
}

/// One path's timing and error.
#[derive(Clone, Debug, Serialize)]
pub struct PathRun {
    pub texels: usize,
    pub spread: Spread,
    pub fits_per_s: f64,
    pub errors: Errors,
}

/// One solver on both backends.
#[derive(Clone, Debug, Serialize)]
pub struct SolverRun {
    pub solver: Solver,
    pub gpu: PathRun,
    pub cpu: PathRun,
    /// The kernel's compile at first use, seconds.
    pub compile_s: f64,
    pub gpu_mean_iterations: f64,
    pub gpu_max_iterations: u32,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScipyRun {
    pub texels: usize,
    pub fits_per_s: f64,
    pub sigma_err_max: f64,
}

/// TSON everywhere, or the auto model, on texels that are all or half diffuse.
#[derive(Clone, Debug, Serialize)]
pub struct AutoRun {
    pub case: &'static str,
    pub data: &'static str,
    pub texels: usize,
    pub spread: Spread,
    pub chosen_lambert: usize,
    pub chosen_on: usize,
    pub chosen_tson: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct FitBench {
    pub adapter: String,
    pub threads: usize,
    pub noise: f64,
    pub observations: usize,
    pub solvers: Vec<SolverRun>,
    /// SciPy's run, or why it was not run.
    pub scipy: std::result::Result<ScipyRun, String>,
    /// The GPU plain fit with each texel's brightest observations masked, against the unmasked one.
    pub masked: MaskedRow,
    pub auto: Vec<AutoRun>,
}

/// Runs `tson bench fit`.
pub fn run(ctx: &GpuContext, o: &FitBenchOptions) -> Result<FitBench> {
    let data = texels(Design::new(&plan::paper69(), Form::Scaled, false), o.texels, 7, o.noise);
    let plain = FitConfig {
        solver: Solver::Plain,
        refine: Refine::BestStart,
        max_iterations: o.max_iterations,
        ..Default::default()
    };
    let masked = masked_run(ctx, &data, o.texels, &plain, o.repeats)?;
    let Texels { design, truth, values } = data;
    let m = design.len();
    let cpu_n = o.cpu_texels.min(o.texels);
    let cpu_values: Vec<f64> = values[..cpu_n * m].iter().map(|&v| v as f64).collect();
    let by_observation = gpu_fit::observation_major(&values, m);
    let batch = Batch { n_fits: o.texels, values: &by_observation, weights: None };
    let first = Batch { n_fits: 1, values: &values[..m], weights: None };
    let mut solvers = Vec::new();
    for solver in [Solver::Separable, Solver::Plain] {
        let config =
            FitConfig { solver, refine: Refine::BestStart, max_iterations: o.max_iterations, ..Default::default() };
        let compile = Instant::now();
        gpu_fit::fit_batch(ctx, &design, first, &config)?;
        let compile_s = compile.elapsed().as_secs_f64();
        let mut results = Vec::new();
        let gpu = time_runs(o.repeats, || {
            results = gpu_fit::fit_batch(ctx, &design, batch, &config)?;
            Ok(())
        })?;
        let mut cpu_results = Vec::new();
        let cpu = time_runs(o.repeats, || {
            cpu_results = fit::fit_batch(&design, &cpu_values, None, &config);
            Ok(())
        })?;
        solvers.push(SolverRun {
            solver,
            gpu: PathRun {
                texels: o.texels,
                spread: gpu,
                fits_per_s: o.texels as f64 / gpu.median,
                errors: Errors::of(&results, &truth),
            },
            cpu: PathRun {
                texels: cpu_n,
                spread: cpu,
                fits_per_s: cpu_n as f64 / cpu.median,
                errors: Errors::of(&cpu_results, &truth[..cpu_n]),
            },
            compile_s,
            gpu_mean_iterations: results.iter().map(|r| r.iterations as f64).sum::<f64>() / results.len() as f64,
            gpu_max_iterations: results.iter().map(|r| r.iterations).max().unwrap_or(0),
        });
    }
    let scipy = if o.scipy_texels > 0 {
        let n = o.scipy_texels.min(o.texels);
        scipy::fits(&scipy::python(o.python.as_deref()), &values, m, n).map(|(rate, fits)| ScipyRun {
            texels: n,
            fits_per_s: rate,
            sigma_err_max: fits.iter().zip(&truth).map(|(f, t)| (f.0 - t[0]).abs()).fold(0.0, f64::max),
        })
    } else {
        Err("not asked for (--scipy-texels 0)".into())
    };

    // Texels with 1 % noise (so that BIC decides), either all purely diffuse (k = 0) or the first
    // half so, as a region of a sample would be; fitted as TSON everywhere, with the auto model
    // fitting all three models everywhere (no probe), and with auto skipping TSON where the lobe
    // probe shows no specular term can pay for itself.
    let n_auto = o.texels.min(200_000);
    let mut auto = Vec::new();
    for (share, diffuse_until) in [("all diffuse", n_auto), ("first half diffuse", n_auto / 2)] {
        let mut noisy = values[..n_auto * m].to_vec();
        for (i, row) in noisy.chunks_mut(m).enumerate() {
            let t = truth[i];
            for (j, v) in row.iter_mut().enumerate() {
                let k = if i < diffuse_until { 0.0 } else { t[1] };
                let clean = design.predict(j, FitModel::Tson, t[0], k, t[2]);
                *v = (clean * (1.0 + 0.01 * (((i * 31 + j * 17) % 101) as f64 / 50.0 - 1.0))) as f32;
            }
        }
        let noisy_obs = gpu_fit::observation_major(&noisy, m);
        let noisy_batch = Batch { n_fits: n_auto, values: &noisy_obs, weights: None };
        for (case, model, lobe_probe) in [
            ("tson everywhere", ModelChoice::Fixed(FitModel::Tson), true),
            ("auto, no probe", ModelChoice::Auto, false),
            ("auto", ModelChoice::Auto, true),
        ] {
            let config = FitConfig {
                model,
                lobe_probe,
                solver: gpu_fit::DEFAULT_SOLVER,
                refine: Refine::BestStart,
                ..Default::default()
            };
            gpu_fit::fit_batch(ctx, &design, first, &config)?;
            let mut results = Vec::new();
            let spread = time_runs(o.repeats, || {
                results = gpu_fit::fit_batch(ctx, &design, noisy_batch, &config)?;
                Ok(())
            })?;
            let count = |m: FitModel| results.iter().filter(|r| r.model == m).count();
            auto.push(AutoRun {
                case,
                data: share,
                texels: n_auto,
                spread,
                chosen_lambert: count(FitModel::Lambert),
                chosen_on: count(FitModel::OrenNayar),
                chosen_tson: count(FitModel::Tson),
            });
        }
    }
    Ok(FitBench {
        adapter: ctx.describe(),
        threads: rayon::current_num_threads(),
        noise: o.noise,
        observations: m,
        solvers,
        scipy,
        masked,
        auto,
    })
}
