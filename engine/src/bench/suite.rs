//! `tson bench` with no subcommand: the whole report in one run — the same fits on every path (the
//! GPU's batched LM, the CPU's f64 LM on all cores, separable and plain, SciPy per fit) on the same
//! simulated texels, and the real CUReT samples; scaling in texels and in observations per texel;
//! a speed-against-error sweep with its Pareto front; the share of the adapter's measured peak the
//! fit kernel reaches; grid evaluation; the hard cases; peak memory. `Suite::markdown` is
//! BENCHMARKS.md.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use super::data::{doubled, mask_brightest, random_design, texels, Texels};
use super::grid::{self, GridRatio};
use super::job::{self, JobBench, JobOptions};
use super::{peak_rss, scipy, time_runs, Spread};
use crate::fit::hard_cases::{all_finite, hard_cases};
use crate::fit::{self, Data, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver, Status};
use crate::gpu::fit::{self as gpu_fit, Batch};
use crate::gpu::{peak, GpuContext};
use crate::{plan, Result};

/// Alternating rounds of the peak and fit-kernel timings (the share of the peak).
const PEAK_ROUNDS: usize = 7;

#[derive(Clone, Debug, Default)]
pub struct SuiteOptions {
    /// Smaller sizes (about a minute on 2 cores).
    pub quick: bool,
    /// The Python with NumPy and SciPy for the SciPy peer (default: the test command's .venv).
    pub python: Option<PathBuf>,
    /// The tson binary whose `tson fit` the whole-job part runs; None skips that part.
    pub exe: Option<PathBuf>,
}

/// One fit path on the simulated texels.
#[derive(Clone, Debug, Serialize)]
pub struct PathRow {
    pub path: String,
    pub fits: usize,
    pub fits_per_s: f64,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    /// fits/s × observations × (starts + mean LM iterations + 1).
    pub observation_evals_per_s: f64,
    pub mean_iterations: f64,
    /// |Δσ| + |Δk| against the truth.
    pub error_median: f64,
    pub error_p95: f64,
    /// The largest |Δσ| from the f64 reference (the CPU's separable fit from every start).
    pub max_sigma_vs_f64: f64,
    pub statuses: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScipyRow {
    pub fits: usize,
    pub fits_per_s: f64,
    pub error_median: f64,
    pub error_p95: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CuretRow {
    pub samples: usize,
    pub max_sigma_gpu_vs_cpu: f64,
    pub same_status: usize,
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScalingRow {
    pub texels: usize,
    pub observations: usize,
    pub median_s: f64,
}

/// One point of the speed-against-error sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    pub label: String,
    pub seconds_per_fit: f64,
    /// Median |Δσ| + |Δk| against the truth.
    pub error: f64,
    /// No other point is both faster and more accurate.
    pub pareto: bool,
}

/// The fit kernel against the adapter's peak.
#[derive(Clone, Debug, Serialize)]
pub struct PeakShare {
    pub flops_per_s: f64,
    pub exps_per_s: f64,
    /// Fits in the timed tile.
    pub tile: usize,
    pub kernel_s: f64,
    pub scan_flops_per_fit: f64,
    pub normal_pass_flops_per_observation: f64,
    pub normal_pass_exps_per_observation: f64,
    pub fit_flops: f64,
    pub fit_exps: f64,
    /// The time the kernel's operations take at the peak rates.
    pub bound_s: f64,
    /// bound_s / kernel_s.
    pub share: f64,
    pub simd_lanes: usize,
    /// Normal-equation passes per fit as the adapter executes them (a SIMD group runs until its
    /// slowest lane is done) and as each fit needs them.
    pub normal_passes_executed: f64,
    pub normal_passes_useful: f64,
    pub useful_bound_s: f64,
    pub useful_share: f64,
    pub useful_share_end_to_end: f64,
    /// The same texels with every observation taken twice.
    pub twice_observations_kernel_s: f64,
    pub twice_observations_passes_executed: f64,
    /// The work that doubling the observations adds, against the bound it adds.
    pub added_work_share: f64,
}

/// The same texels with their brightest observations masked, fitted as `tson fit` fits a
/// capture set (the masked texels in the kernel that reads the masks from the values), timed in
/// alternation with the unmasked fit of the same texels.
#[derive(Clone, Debug, Serialize)]
pub struct MaskedRow {
    pub fits: usize,
    /// Observations masked per texel, and their share.
    pub masked_per_fit: usize,
    pub masked_share: f64,
    pub masked: Spread,
    pub unmasked: Spread,
    /// |Δσ| + |Δk| of the masked fits against the truth.
    pub error_median: f64,
    pub error_p95: f64,
}

impl MaskedRow {
    /// The masked fit's time over the unmasked fit's.
    pub fn ratio(&self) -> f64 {
        self.masked.median / self.unmasked.median
    }

    /// What was masked and both times.
    pub fn describe(&self) -> String {
        let (a, b) = (&self.masked, &self.unmasked);
        format!(
            "the {} brightest of each texel's captures masked ({:.1} % of the observations, as a capture set masks \
             saturated pixels): {:.3} s [{:.3}, {:.3}] against {:.3} s [{:.3}, {:.3}] unmasked, timed in alternation",
            self.masked_per_fit,
            100.0 * self.masked_share,
            a.median,
            a.min,
            a.max,
            b.median,
            b.min,
            b.max
        )
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct HardCaseRow {
    pub case: &'static str,
    pub cpu: &'static str,
    pub gpu: &'static str,
    pub cpu_sigma: f64,
    pub cpu_k: f64,
    pub gpu_sigma: f64,
    pub gpu_k: f64,
    pub non_finite: bool,
}

/// Everything one run of `tson bench` measured.
#[derive(Clone, Debug, Serialize)]
pub struct Suite {
    pub quick: bool,
    pub adapter: String,
    pub threads: usize,
    pub repeats: usize,
    pub n_gpu: usize,
    pub n_cpu: usize,
    pub paths: Vec<PathRow>,
    /// SciPy's run, or why there was none.
    pub scipy: std::result::Result<ScipyRow, String>,
    pub masked: MaskedRow,
    pub compile_s: f64,
    pub curet: CuretRow,
    pub scaling: Vec<ScalingRow>,
    pub sweep_texels: (usize, usize),
    pub speed_vs_error: Vec<SweepPoint>,
    pub peak: PeakShare,
    pub grid: GridRatio,
    pub hard_cases: Vec<HardCaseRow>,
    /// `tson fit` end to end on a capture set (`job`), or why it did not run.
    pub job: std::result::Result<JobBench, String>,
    pub peak_rss_bytes: u64,
    pub seconds: f64,
}

struct PathResult {
    name: String,
    spread: Spread,
    n: usize,
    results: Vec<FitResult>,
}

impl PathResult {
    fn fits_per_s(&self) -> f64 {
        self.n as f64 / self.spread.median
    }
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Median and 95th percentile of |Δσ| + |Δk| against `truth`.
fn error_vs(results: &[FitResult], truth: &[[f64; 3]]) -> (f64, f64) {
    let e: Vec<f64> = results.iter().zip(truth).map(|(r, t)| (r.sigma - t[0]).abs() + (r.k - t[1]).abs()).collect();
    (quantile(e.clone(), 0.5), quantile(e, 0.95))
}

fn gpu_run(
    ctx: &GpuContext,
    d: &Texels,
    n: usize,
    config: &FitConfig,
    repeats: usize,
    name: &str,
) -> Result<PathResult> {
    let m = d.design.len();
    let obs = gpu_fit::observation_major(&d.values[..n * m], m);
    let batch = Batch { n_fits: n, values: &obs, weights: None };
    let mut results = Vec::new();
    let spread = time_runs(repeats, || {
        results = gpu_fit::fit_batch(ctx, &d.design, batch, config)?;
        Ok(())
    })?;
    Ok(PathResult { name: name.into(), spread, n, results })
}

/// The masked fit against the unmasked one on the same `n` texels, in alternation.
pub fn masked_run(ctx: &GpuContext, d: &Texels, n: usize, config: &FitConfig, repeats: usize) -> Result<MaskedRow> {
    let m = d.design.len();
    let masked_per_fit = 3;
    let (masked_values, masked_share) = mask_brightest(&d.values[..n * m], m, masked_per_fit);
    let masked_obs = gpu_fit::observation_major(&masked_values, m);
    let obs = gpu_fit::observation_major(&d.values[..n * m], m);
    let batch = Batch { n_fits: n, values: &obs, weights: None };
    let masked_fit = || {
        gpu_fit::fit_batch_masked(
            ctx,
            &d.design,
            n,
            &masked_obs,
            gpu_fit::Order::ObservationMajor,
            None,
            config,
            &|r| r,
        )
    };
    let mut results = masked_fit()?;
    gpu_fit::fit_batch(ctx, &d.design, batch, config)?;
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        gpu_fit::fit_batch(ctx, &d.design, batch, config)?;
        without.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        results = masked_fit()?;
        with.push(t.elapsed().as_secs_f64());
    }
    let (e50, e95) = error_vs(&results, &d.truth);
    Ok(MaskedRow {
        fits: n,
        masked_per_fit,
        masked_share,
        masked: Spread::of(with),
        unmasked: Spread::of(without),
        error_median: e50,
        error_p95: e95,
    })
}

fn cpu_run(d: &Texels, n: usize, config: &FitConfig, repeats: usize, name: &str) -> Result<PathResult> {
    let m = d.design.len();
    let values: Vec<f64> = d.values[..n * m].iter().map(|&v| v as f64).collect();
    let mut results = Vec::new();
    let spread = time_runs(repeats, || {
        results = fit::fit_batch(&d.design, &values, None, config);
        Ok(())
    })?;
    Ok(PathResult { name: name.into(), spread, n, results })
}

fn status_shares(results: &[FitResult]) -> String {
    let n = results.len().max(1) as f64;
    Status::ALL
        .iter()
        .filter_map(|s| {
            let c = results.iter().filter(|r| r.status == *s).count();
            (c > 0).then(|| format!("{} {:.1} %", s.name(), 100.0 * c as f64 / n))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Marks the points no other point beats in both time and error.
fn mark_pareto(points: &mut [SweepPoint]) {
    let copy: Vec<(f64, f64)> = points.iter().map(|p| (p.seconds_per_fit, p.error)).collect();
    for p in points.iter_mut() {
        p.pareto = !copy
            .iter()
            .any(|&(t, e)| (t < p.seconds_per_fit && e <= p.error) || (t <= p.seconds_per_fit && e < p.error));
    }
}

/// Runs the whole suite; `progress` hears a line as each part is done.
pub fn run(ctx: &GpuContext, o: &SuiteOptions, progress: &dyn Fn(&str)) -> Result<Suite> {
    let started = Instant::now();
    let q = o.quick;
    let (n_gpu, n_cpu, n_scipy, repeats) = if q { (100_000, 5_000, 10, 2) } else { (1_000_000, 20_000, 20, 3) };
    let threads = rayon::current_num_threads();

    // 1. The same fits on every path.
    let data = texels(Design::new(&plan::paper69(), Form::Scaled, false), n_gpu, 7, 0.01);
    let m = data.design.len();
    let gpu_default = FitConfig { solver: gpu_fit::DEFAULT_SOLVER, refine: Refine::BestStart, ..Default::default() };
    let cpu_default = FitConfig { solver: fit::DEFAULT_SOLVER, refine: Refine::BestStart, ..Default::default() };
    let first = Batch { n_fits: 1, values: &data.values[..m], weights: None };
    let compile = Instant::now();
    for solver in [Solver::Plain, Solver::Separable] {
        gpu_fit::fit_batch(ctx, &data.design, first, &FitConfig { solver, ..gpu_default.clone() })?;
    }
    let compile_s = compile.elapsed().as_secs_f64();
    let paths = [
        gpu_run(ctx, &data, n_gpu, &gpu_default, repeats, "GPU f32, plain LM")?,
        gpu_run(
            ctx,
            &data,
            n_gpu,
            &FitConfig { solver: Solver::Separable, ..gpu_default.clone() },
            repeats,
            "GPU f32, separable",
        )?,
        cpu_run(
            &data,
            n_cpu,
            &FitConfig { solver: Solver::Plain, ..cpu_default.clone() },
            repeats,
            &format!("CPU f64 plain LM, {threads} threads"),
        )?,
        cpu_run(&data, n_cpu, &cpu_default, repeats, &format!("CPU f64 separable, {threads} threads"))?,
    ];
    // The f64 reference: the CPU's separable fit from every start.
    let reference_values: Vec<f64> = data.values[..n_cpu * m].iter().map(|&v| v as f64).collect();
    let reference = fit::fit_batch(
        &data.design,
        &reference_values,
        None,
        &FitConfig { refine: Refine::AllStarts, ..cpu_default.clone() },
    );
    let rows: Vec<PathRow> = paths
        .iter()
        .map(|p| {
            let iterations = p.results.iter().map(|r| r.iterations as f64).sum::<f64>() / p.results.len().max(1) as f64;
            let n_starts = gpu_default.sigma_starts.len() as f64;
            let (e50, e95) = error_vs(&p.results, &data.truth);
            PathRow {
                path: p.name.clone(),
                fits: p.n,
                fits_per_s: p.fits_per_s(),
                median_s: p.spread.median,
                min_s: p.spread.min,
                max_s: p.spread.max,
                observation_evals_per_s: p.fits_per_s() * m as f64 * (n_starts + iterations + 1.0),
                mean_iterations: iterations,
                error_median: e50,
                error_p95: e95,
                max_sigma_vs_f64: p
                    .results
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a.sigma - b.sigma).abs())
                    .fold(0.0, f64::max),
                statuses: status_shares(&p.results),
            }
        })
        .collect();
    let scipy = scipy::fits(&scipy::python(o.python.as_deref()), &data.values, m, n_scipy).map(|(rate, fits)| {
        let as_results: Vec<FitResult> =
            fits.iter().map(|&(s, k)| FitResult { sigma: s, k, ..FitResult::invalid(FitModel::Tson, 0) }).collect();
        let (e50, e95) = error_vs(&as_results, &data.truth);
        ScipyRow { fits: n_scipy, fits_per_s: rate, error_median: e50, error_p95: e95 }
    });
    let masked = masked_run(ctx, &data, n_gpu, &gpu_default, repeats)?;
    progress("the same fits on every path");

    // The real CUReT samples: GPU against CPU on all 61, one fit per kernel call.
    let curet = crate::curet::bundled();
    let (mut worst, mut same_status) = (0f64, 0);
    let t = Instant::now();
    let design = Design::new(&curet.pairs, Form::ScaledBrdf, false);
    for (_, values) in &curet.samples {
        let cpu = fit::fit(&design, Data { values, weights: None }, &FitConfig::default());
        let v32: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        let gpu =
            gpu_fit::fit_batch(ctx, &design, Batch { n_fits: 1, values: &v32, weights: None }, &FitConfig::default())?
                .remove(0);
        worst = worst.max((gpu.sigma - cpu.sigma).abs());
        same_status += usize::from(gpu.status == cpu.status);
    }
    let curet = CuretRow {
        samples: curet.samples.len(),
        max_sigma_gpu_vs_cpu: worst,
        same_status,
        seconds: t.elapsed().as_secs_f64(),
    };
    progress("the CUReT samples");

    // 2. Scaling: texels at 69 observations, then observations per texel (random directions).
    let mut scaling = Vec::new();
    let sizes: &[usize] = if q { &[1_000, 10_000, 100_000] } else { &[1_000, 10_000, 100_000, 1_000_000] };
    for &n in sizes {
        let p = gpu_run(ctx, &data, n, &gpu_default, repeats, "")?;
        scaling.push(ScalingRow { texels: n, observations: m, median_s: p.spread.median });
    }
    let n_obs = if q { 20_000 } else { 100_000 };
    for &obs in &[10usize, 25, 69, 150, 400] {
        let d = texels(random_design(obs, 11 + obs as u64), n_obs, 3, 0.01);
        gpu_fit::fit_batch(ctx, &d.design, Batch { n_fits: 1, values: &d.values[..obs], weights: None }, &gpu_default)?;
        let p = gpu_run(ctx, &d, n_obs, &gpu_default, repeats, "")?;
        scaling.push(ScalingRow { texels: n_obs, observations: obs, median_s: p.spread.median });
    }
    progress("scaling");

    // 3. Speed against error, noise-free, so that the error is the solver's own.
    let n_sweep = if q { 20_000 } else { 100_000 };
    let n_sweep_cpu = if q { 2_000 } else { 5_000 };
    let sweep = texels(Design::new(&plan::paper69(), Form::Scaled, false), n_sweep, 9, 0.0);
    let first = Batch { n_fits: 1, values: &sweep.values[..m], weights: None };
    let with = |f: &dyn Fn(&mut FitConfig)| {
        let mut c = gpu_default.clone();
        f(&mut c);
        c
    };
    let gpu_configs: Vec<(String, FitConfig)> = vec![
        ("GPU default (plain, 30 it, 6 starts)".into(), gpu_default.clone()),
        ("GPU 3 iterations".into(), with(&|c| c.max_iterations = 3)),
        ("GPU 5 iterations".into(), with(&|c| c.max_iterations = 5)),
        ("GPU 10 iterations".into(), with(&|c| c.max_iterations = 10)),
        (
            "GPU xtol 1e-3".into(),
            with(&|c| {
                c.xtol = 1e-3;
                c.ftol = 1e-4;
            }),
        ),
        ("GPU 1 start".into(), with(&|c| c.sigma_starts = vec![0.35])),
        ("GPU 3 starts".into(), with(&|c| c.sigma_starts = vec![0.1, 0.35, 1.0])),
        ("GPU separable".into(), with(&|c| c.solver = Solver::Separable)),
        ("GPU Lambert".into(), with(&|c| c.model = ModelChoice::Fixed(FitModel::Lambert))),
        ("GPU Oren-Nayar".into(), with(&|c| c.model = ModelChoice::Fixed(FitModel::OrenNayar))),
        ("GPU auto (BIC)".into(), with(&|c| c.model = ModelChoice::Auto)),
    ];
    let mut points = Vec::new();
    for (label, config) in &gpu_configs {
        gpu_fit::fit_batch(ctx, &sweep.design, first, config)?;
        let p = gpu_run(ctx, &sweep, n_sweep, config, repeats, label)?;
        points.push(SweepPoint {
            label: label.clone(),
            seconds_per_fit: p.spread.median / n_sweep as f64,
            error: error_vs(&p.results, &sweep.truth).0,
            pareto: false,
        });
    }
    for (label, config) in [
        ("CPU f64 separable".to_string(), cpu_default.clone()),
        ("CPU f64 plain".to_string(), FitConfig { solver: Solver::Plain, ..cpu_default.clone() }),
        ("CPU f64 all starts".to_string(), FitConfig { refine: Refine::AllStarts, ..cpu_default.clone() }),
    ] {
        let p = cpu_run(&sweep, n_sweep_cpu, &config, repeats, &label)?;
        points.push(SweepPoint {
            label,
            seconds_per_fit: p.spread.median / n_sweep_cpu as f64,
            error: error_vs(&p.results, &sweep.truth).0,
            pareto: false,
        });
    }
    mark_pareto(&mut points);
    progress("speed against error");

    // 4. The share of the adapter's peak: the kernel alone on the sweep's noise-free texels, against
    // the bound its own operations set, peak and kernel timed in alternation (each the best of
    // its rounds), and the same texels with every observation taken twice.
    let obs = gpu_fit::observation_major(&sweep.values, m);
    let batch = Batch { n_fits: n_sweep, values: &obs, weights: None };
    let twice = doubled(&sweep.design);
    let twice_values: Vec<f32> = sweep.values.chunks(m).flat_map(|v| v.iter().chain(v).copied()).collect();
    let twice_obs = gpu_fit::observation_major(&twice_values, 2 * m);
    let twice_batch = Batch { n_fits: n_sweep, values: &twice_obs, weights: None };
    let mut best_peak = peak::Peak { flops_per_s: 0.0, exps_per_s: 0.0 };
    let (mut kernel_s, mut passes) = (f64::INFINITY, Vec::new());
    let (mut twice_s, mut twice_passes) = (f64::INFINITY, Vec::new());
    for _ in 0..PEAK_ROUNDS {
        let p = peak::measure(ctx, 1)?;
        best_peak = peak::Peak {
            flops_per_s: best_peak.flops_per_s.max(p.flops_per_s),
            exps_per_s: best_peak.exps_per_s.max(p.exps_per_s),
        };
        let timing = gpu_fit::time_kernel(ctx, &sweep.design, batch, &gpu_default, 1)?;
        (kernel_s, passes) = (kernel_s.min(timing.seconds), timing.normal_passes);
        let timing = gpu_fit::time_kernel(ctx, &twice, twice_batch, &gpu_default, 1)?;
        (twice_s, twice_passes) = (twice_s.min(timing.seconds), timing.normal_passes);
    }
    let tile = passes.len();
    // Fit i runs on lane i of a SIMD group of `lanes` consecutive invocations, and a group runs
    // passes until its slowest lane has converged, the others masked.
    let lanes = (ctx.info.subgroup_max_size as usize).max(1);
    let useful = passes.iter().map(|&p| p as f64).sum::<f64>() / tile.max(1) as f64;
    let executed_of = |passes: &[u32]| {
        passes.chunks(lanes).map(|g| g.iter().copied().max().unwrap_or(0) as f64 * g.len() as f64).sum::<f64>()
            / passes.len().max(1) as f64
    };
    let executed = executed_of(&passes);
    // The operations, as the kernels are generated: the start scan's, and per normal-equation
    // pass its per-observation and per-pass ones.
    let ops_of = |design: &Design| gpu_fit::kernel_ops(design, &gpu_default, false);
    let bound_of = |design: &Design, normal_passes: f64| {
        let ops = ops_of(design);
        let pass = ops.normal_tson;
        let pass_flops = design.len() as f64 * pass.per_observation.flops as f64 + pass.per_pass.flops as f64;
        let flops = tile as f64 * (ops.start_scan.map_or(0, |o| o.flops) as f64 + normal_passes * pass_flops);
        let exps = tile as f64 * normal_passes * (design.len() * pass.per_observation.exps) as f64;
        (flops, exps, flops / best_peak.flops_per_s + exps / best_peak.exps_per_s)
    };
    let (flops, exps, bound) = bound_of(&sweep.design, executed);
    let (_, _, useful_bound) = bound_of(&sweep.design, useful);
    let twice_executed = executed_of(&twice_passes);
    let end_to_end = paths[0].spread.median / paths[0].n as f64 * tile as f64;
    let ops = ops_of(&sweep.design);
    let peak = PeakShare {
        flops_per_s: best_peak.flops_per_s,
        exps_per_s: best_peak.exps_per_s,
        tile,
        kernel_s,
        scan_flops_per_fit: ops.start_scan.map_or(0, |o| o.flops) as f64,
        normal_pass_flops_per_observation: ops.normal_tson.per_observation.flops as f64,
        normal_pass_exps_per_observation: ops.normal_tson.per_observation.exps as f64,
        fit_flops: flops,
        fit_exps: exps,
        bound_s: bound,
        share: bound / kernel_s,
        simd_lanes: lanes,
        normal_passes_executed: executed,
        normal_passes_useful: useful,
        useful_bound_s: useful_bound,
        useful_share: useful_bound / kernel_s,
        useful_share_end_to_end: useful_bound / end_to_end,
        twice_observations_kernel_s: twice_s,
        twice_observations_passes_executed: twice_executed,
        added_work_share: (bound_of(&twice, twice_executed).2 - bound) / (twice_s - kernel_s),
    };
    progress("the share of the peak");

    // 5. Grid evaluation against the CPU.
    let grid = grid::ratio(ctx, if q { 2_000_000 } else { 8_000_000 }, repeats)?;
    progress("grid evaluation");

    // 6. The hard cases, on both backends.
    let mut hard = Vec::new();
    for case in hard_cases() {
        let cpu = fit::fit(
            &case.design,
            Data { values: &case.values, weights: case.weights.as_deref() },
            &FitConfig::default(),
        );
        let v32: Vec<f32> = case.values.iter().map(|&v| v as f32).collect();
        let w32: Option<Vec<f32>> = case.weights.as_ref().map(|w| w.iter().map(|&v| v as f32).collect());
        let gpu = gpu_fit::fit_batch(
            ctx,
            &case.design,
            Batch { n_fits: 1, values: &v32, weights: w32.as_deref() },
            &FitConfig::default(),
        )?
        .remove(0);
        hard.push(HardCaseRow {
            case: case.name,
            cpu: cpu.status.name(),
            gpu: gpu.status.name(),
            cpu_sigma: cpu.sigma,
            cpu_k: cpu.k,
            gpu_sigma: gpu.sigma,
            gpu_k: gpu.k,
            non_finite: !all_finite(&cpu) || !all_finite(&gpu),
        });
    }
    progress("hard cases");

    // 6. The user's job: `tson fit` as its own process on a capture set of 1024² texels.
    let job = match &o.exe {
        Some(exe) => {
            let options = JobOptions { exe: exe.clone(), size: if q { 256 } else { 1024 }, repeats };
            Ok(job::run(ctx, &options, progress)?)
        }
        None => Err("no tson binary given".to_string()),
    };
    progress("the whole job");

    Ok(Suite {
        quick: q,
        adapter: ctx.describe(),
        threads,
        repeats,
        n_gpu,
        n_cpu,
        paths: rows,
        scipy,
        masked,
        compile_s,
        curet,
        scaling,
        sweep_texels: (n_sweep, n_sweep_cpu),
        speed_vs_error: points,
        peak,
        grid,
        hard_cases: hard,
        job,
        peak_rss_bytes: peak_rss(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

impl Suite {
    /// GPU plain LM per fit against SciPy's, where SciPy ran.
    pub fn gpu_over_scipy(&self) -> Option<f64> {
        self.scipy.as_ref().ok().map(|s| self.paths[0].fits_per_s / s.fits_per_s)
    }

    /// 1 M texels × 69 end to end on the GPU, seconds (extrapolated from a quick run's count).
    pub fn one_million_s(&self) -> f64 {
        self.paths[0].median_s * 1e6 / self.n_gpu as f64
    }

    /// The report as Markdown (BENCHMARKS.md); `plot` is the speed-against-error figure's path
    /// as the page links it, where one was drawn.
    pub fn markdown(&self, plot: Option<&str>) -> String {
        let mut md = String::new();
        let command = if self.quick { "tson bench --quick" } else { "tson bench" };
        let p = &self.paths;
        let _ = writeln!(
            md,
            "# Benchmarks\n\nMeasured in one run of `{command} --markdown BENCHMARKS.md --plot benchmarks/speed-error.png` \
             on a {}-thread CPU with the adapter {}. Timings are medians of {} runs after a warm-up, with [min, max]. \
             What the figures mean and how the kernel got here: docs/performance.md.\n",
            self.threads, self.adapter, self.repeats
        );
        let _ = writeln!(
            md,
            "## The same fits on every path\n\n{} texels (GPU; CPU {}, SciPy {}: rates are per fit) of TSON at the paper's 69 \
             captures, σ ∈ [0.08, 0.58], k ∈ [0.02, 0.42], 1 % noise; the best of 6 σ starts refined. Observation \
             evaluations/s = fits/s × 69 × (starts + LM iterations + 1). Errors: |Δσ| + |Δk| against the truth, and |Δσ| \
             against the f64 reference (CPU separable from every start).\n\n\
             | path | fits/s | seconds [min, max] | observation evals/s | median / p95 error vs truth | max \\|Δσ\\| vs f64 | statuses |\n\
             |---|---|---|---|---|---|---|",
            self.n_gpu,
            self.n_cpu,
            self.scipy.as_ref().map_or(0, |s| s.fits)
        );
        for r in p {
            let _ = writeln!(
                md,
                "| {} | {:.0} | {:.3} [{:.3}, {:.3}] | {:.3e} | {:.1e} / {:.1e} | {:.1e} | {} |",
                r.path,
                r.fits_per_s,
                r.median_s,
                r.min_s,
                r.max_s,
                r.observation_evals_per_s,
                r.error_median,
                r.error_p95,
                r.max_sigma_vs_f64,
                r.statuses
            );
        }
        match &self.scipy {
            Ok(s) => {
                let _ = writeln!(
                    md,
                    "| SciPy least_squares (NumPy model), 6 starts | {:.1} | | | {:.1e} / {:.1e} | | |",
                    s.fits_per_s, s.error_median, s.error_p95
                );
            }
            Err(why) => {
                let _ = writeln!(md, "| SciPy | not timed: {why} | | | | | |");
            }
        }
        let _ = writeln!(
            md,
            "\nKernel compile at first use (both solvers): {:.2} s. GPU plain / CPU plain (same algorithm): **{:.1}×**; \
             GPU separable / CPU separable: {:.1}×{}; 1 M texels × 69 end to end on the GPU: **{:.2} s**{}.\n",
            self.compile_s,
            p[0].fits_per_s / p[2].fits_per_s,
            p[1].fits_per_s / p[3].fits_per_s,
            self.gpu_over_scipy().map_or(String::new(), |r| format!("; GPU plain / SciPy per fit: **{r:.0}×**")),
            self.one_million_s(),
            if self.quick { format!(" (extrapolated from {} texels)", self.n_gpu) } else { String::new() }
        );
        let mk = &self.masked;
        let _ = writeln!(
            md,
            "Masked observations: {}, fitted as `tson fit` fits a capture set: **{:.2}×**; error vs truth {:.1e} / {:.1e}.\n",
            mk.describe(),
            mk.ratio(),
            mk.error_median,
            mk.error_p95
        );
        let c = &self.curet;
        let _ = writeln!(
            md,
            "The real CUReT samples (61 surfaces, 205 BRDF values each, BRDF form): GPU against CPU f64, max |Δσ| {:.1e}, \
             same status on {} of {} ({:.1} s for both paths, one fit per kernel call).\n",
            c.max_sigma_gpu_vs_cpu, c.same_status, c.samples, c.seconds
        );
        let _ = writeln!(
            md,
            "## Scaling\n\nGPU plain LM (default configuration). Texels at 69 observations, then observations per texel \
             (random directions) at a fixed texel count.\n\n| texels | observations | seconds | µs per fit | ns per observation |\n\
             |---|---|---|---|---|"
        );
        for s in &self.scaling {
            let _ = writeln!(
                md,
                "| {} | {} | {:.4} | {:.2} | {:.2} |",
                s.texels,
                s.observations,
                s.median_s,
                1e6 * s.median_s / s.texels as f64,
                1e9 * s.median_s / (s.texels * s.observations) as f64
            );
        }
        let _ = writeln!(
            md,
            "\n## Speed against error\n\n{} texels on the GPU ({} on the CPU), noise-free, so that the error is the solver's \
             own: one setting changed at a time from the default. Error: median |Δσ| + |Δk| against the truth (Lambert and \
             Oren–Nayar cannot fit k, so their error is mostly the k they leave out).\n\n\
             | configuration | µs per fit | error | on the Pareto front |\n|---|---|---|---|",
            self.sweep_texels.0, self.sweep_texels.1
        );
        for pt in &self.speed_vs_error {
            let _ = writeln!(
                md,
                "| {} | {:.2} | {:.2e} | {} |",
                pt.label,
                1e6 * pt.seconds_per_fit,
                pt.error,
                if pt.pareto { "yes" } else { "" }
            );
        }
        if let Some(plot) = plot {
            let _ = writeln!(md, "\n![speed against error]({plot})");
        }
        let k = &self.peak;
        let _ = writeln!(
            md,
            "\n## Share of the adapter's peak\n\nThe adapter's peak, measured in the same run (shaders/peak.wgsl): \
             **{:.2} GFLOP/s** and **{:.2} G exp/s**. The plain fit kernel alone (one tile of {} noise-free texels, data on the \
             device, nothing read back; peak and kernel each the best of {PEAK_ROUNDS} rounds, timed in alternation): {:.4} s. \
             Its operations, counted from the generated code (`tson kernel --verbose`): the start scan's {:.0} flops per fit, \
             and per normal-equation pass {:.0} flops and {:.0} exp per observation; with SIMD groups of {} lanes, each \
             running passes until its slowest fit converges, {:.2} passes per fit are executed against {:.2} that each fit \
             needs. That is {:.3e} flops and {:.3e} exps, {:.4} s at the peak: the kernel runs at **{:.0} %** of its bound \
             ({:.0} % counting each fit's own passes only; {:.0} % end to end, with the host's checks, upload and readback). \
             The same texels with every observation taken twice take {:.4} s: the work that doubling adds runs at **{:.0} %** \
             of the bound it adds.\n",
            k.flops_per_s / 1e9,
            k.exps_per_s / 1e9,
            k.tile,
            k.kernel_s,
            k.scan_flops_per_fit,
            k.normal_pass_flops_per_observation,
            k.normal_pass_exps_per_observation,
            k.simd_lanes,
            k.normal_passes_executed,
            k.normal_passes_useful,
            k.fit_flops,
            k.fit_exps,
            k.bound_s,
            100.0 * k.share,
            100.0 * k.useful_share,
            100.0 * k.useful_share_end_to_end,
            k.twice_observations_kernel_s,
            100.0 * k.added_work_share
        );
        let g = &self.grid;
        let _ = writeln!(
            md,
            "## Grid evaluation\n\nDense TSON grid ({} values), GPU end to end (dispatch and readback) against the CPU f64 on \
             all cores: **{:.2}×** [{:.2}, {:.2}] (`tson bench grid` has the details).\n",
            g.values, g.gpu_over_cpu.median, g.gpu_over_cpu.min, g.gpu_over_cpu.max
        );
        let _ = writeln!(
            md,
            "## Hard cases\n\nEach fitted on both backends (engine/src/fit/hard_cases.rs; asserted by engine/tests/gpu_fit.rs): \
             the status, and whether any output is non-finite (none may be).\n\n\
             | case | CPU f64 | GPU f32 | non-finite output |\n|---|---|---|---|"
        );
        for h in &self.hard_cases {
            let _ = writeln!(
                md,
                "| {} | {} (σ {:.3}, k {:.3}) | {} (σ {:.3}, k {:.3}) | {} |",
                h.case,
                h.cpu,
                h.cpu_sigma,
                h.cpu_k,
                h.gpu,
                h.gpu_sigma,
                h.gpu_k,
                if h.non_finite { "**yes**" } else { "none" }
            );
        }
        match &self.job {
            Ok(job) => {
                let _ = writeln!(md, "\n## The whole job: `tson fit` on a capture set\n\n{}", job.markdown());
            }
            Err(why) => {
                let _ = writeln!(md, "\n## The whole job\n\nNot run: {why}.\n");
            }
        }
        let met = |ok: bool| if ok { "met" } else { "**not met**" };
        let scipy = self.gpu_over_scipy();
        let _ = writeln!(
            md,
            "\n## Targets (this run)\n\n| target | measured | |\n|---|---|---|\n\
             | 1 M texels × 69 in ≤ 1.5 s end to end | {:.2} s{} | {} |\n\
             | fit kernel ≥ 80 % of its arithmetic/exp bound | {:.0} % of what it executes, {:.0} % counting useful work only; the work that doubling the observations adds at {:.0} % | {} |\n\
             | GPU ≥ 5× CPU f64 on all cores, same algorithm | {:.1}× (plain) | {} |\n\
             | GPU ≥ 10 000× SciPy per fit | {} | {} |\n\
             | masked fit ≤ 1.3× the unmasked fit of the same texels | {:.2}× | {} |\n\
             | grid evaluation ≥ 3× the CPU | {:.2}× | {} |",
            self.one_million_s(),
            if self.quick { " (extrapolated)" } else { "" },
            met(self.one_million_s() <= 1.5),
            100.0 * k.share,
            100.0 * k.useful_share,
            100.0 * k.added_work_share,
            met(k.share >= 0.8),
            p[0].fits_per_s / p[2].fits_per_s,
            met(p[0].fits_per_s / p[2].fits_per_s >= 5.0),
            scipy.map_or("not timed".to_string(), |r| format!("{r:.0}×")),
            scipy.map_or("—", |r| met(r >= 10_000.0)),
            self.masked.ratio(),
            met(self.masked.ratio() <= 1.3),
            g.gpu_over_cpu.median,
            met(g.gpu_over_cpu.median >= 3.0)
        );
        let _ = writeln!(
            md,
            "\n## Memory\n\nPeak resident memory of the whole run: {:.2} GB.\n\nTotal run time {:.0} s.",
            self.peak_rss_bytes as f64 / 1e9,
            self.seconds
        );
        md
    }
}
