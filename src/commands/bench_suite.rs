//! `tson bench` with no subcommand: the whole report in one run — speed against error for the GPU
//! batched LM, the CPU f64 LM on all cores, separable and plain, and SciPy per fit, on the same
//! data (simulated texels and the real CUReT samples); scaling in texels and in observations per
//! texel; a speed-against-error sweep with its Pareto front; the share of the adapter's measured
//! peak the fit kernel reaches; the hard cases; peak memory. `--markdown` writes BENCHMARKS.md.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use glam::DVec3;
use plotters::prelude::*;
use serde_json::json;
use tson_engine::fit::hard_cases::{all_finite, hard_cases};
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver, Status};
use tson_engine::geometry::direction;
use tson_engine::gpu::fit as gpu_fit;
use tson_engine::gpu::GpuContext;
use tson_engine::plan;

use super::bench::{time_runs, Spread};
use crate::error::{CliError, CliResult};
use crate::figures::{self, err, Figure, FONT};

#[derive(Args, Debug, Default)]
pub struct SuiteArgs {
    /// Smaller sizes (about a minute on 2 cores).
    #[arg(long)]
    pub quick: bool,
    /// Write every figure as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the speed-against-error plot (PNG; an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the report as Markdown (BENCHMARKS.md).
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// The Python with NumPy and SciPy for the SciPy peer (default: .venv/bin/python).
    #[arg(long)]
    pub python: Option<PathBuf>,
}

/// Alternating rounds of the peak and fit-kernel timings (the share of the peak).
const PEAK_ROUNDS: usize = 7;

pub(crate) struct Data69 {
    pub design: Design,
    pub truth: Vec<[f64; 3]>,
    /// Fit-major, f32 (what the GPU reads).
    pub values: Vec<f32>,
}

fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.max(1);
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` texels of TSON with parameters around the paper's samples, with multiplicative noise of
/// relative standard deviation `noise`.
pub(crate) fn texels(design: Design, n: usize, seed: u64, noise: f64) -> Data69 {
    let mut u = rng(seed);
    let m = design.len();
    let mut truth = Vec::with_capacity(n);
    let mut values = Vec::with_capacity(n * m);
    for _ in 0..n {
        let t = [0.08 + 0.5 * u(), 0.02 + 0.4 * u(), 0.2 + 0.8 * u()];
        for j in 0..m {
            let factor = 1.0 + noise * (2.0 * u() - 1.0) * 3f64.sqrt();
            values.push((design.predict(j, FitModel::Tson, t[0], t[1], t[2]) * factor) as f32);
        }
        truth.push(t);
    }
    Data69 { design, truth, values }
}

/// `m` random (light, view) pairs over the hemisphere (θ ≤ 80°).
fn random_design(m: usize, seed: u64) -> Design {
    let mut u = rng(seed);
    let mut d = || direction((80f64 * u().sqrt()).to_radians(), (360.0 * u()).to_radians());
    let pairs: Vec<(DVec3, DVec3)> = (0..m).map(|_| (d(), d())).collect();
    Design::new(&pairs, Form::Scaled, false)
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
    d: &Data69,
    n: usize,
    config: &FitConfig,
    repeats: usize,
    name: &str,
) -> CliResult<PathResult> {
    let m = d.design.len();
    let obs = gpu_fit::observation_major(&d.values[..n * m], m);
    let batch = gpu_fit::Batch { n_fits: n, values: &obs, weights: None };
    let mut results = Vec::new();
    let spread = time_runs(repeats, || {
        results = gpu_fit::fit_batch(ctx, &d.design, batch, config)?;
        Ok(())
    })?;
    Ok(PathResult { name: name.into(), spread, n, results })
}

fn cpu_run(d: &Data69, n: usize, config: &FitConfig, repeats: usize, name: &str) -> CliResult<PathResult> {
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

/// One point of the speed-against-error sweep.
struct Point {
    label: String,
    seconds_per_fit: f64,
    error: f64,
    pareto: bool,
}

struct SweepPlot<'a> {
    points: &'a [Point],
}

impl Figure for SweepPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), String> {
        let xs: Vec<f64> = self.points.iter().map(|p| p.seconds_per_fit).collect();
        let ys: Vec<f64> = self.points.iter().map(|p| p.error.max(1e-9)).collect();
        let (x0, x1) =
            (xs.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, xs.iter().copied().fold(0.0, f64::max) * 2.0);
        let (y0, y1) =
            (ys.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, ys.iter().copied().fold(0.0, f64::max) * 2.0);
        let mut chart = ChartBuilder::on(root)
            .caption("speed against error: seconds per fit vs median |Δσ| + |Δk| (Pareto front in red)", (FONT, 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("seconds per fit (log)")
            .y_desc("median |Δσ| + |Δk| against the truth (log)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        let mut front: Vec<(f64, f64)> =
            self.points.iter().filter(|p| p.pareto).map(|p| (p.seconds_per_fit, p.error.max(1e-9))).collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(LineSeries::new(front, RED.stroke_width(2))).map_err(err)?;
        for p in self.points {
            let color = if p.pareto { RED } else { BLUE };
            let at = (p.seconds_per_fit, p.error.max(1e-9));
            chart.draw_series(std::iter::once(Circle::new(at, 4, color.filled()))).map_err(err)?;
            chart.draw_series(std::iter::once(Text::new(p.label.clone(), at, (FONT, 10)))).map_err(err)?;
        }
        Ok(())
    }
}

/// Marks the points no other point beats in both time and error.
fn mark_pareto(points: &mut [Point]) {
    let copy: Vec<(f64, f64)> = points.iter().map(|p| (p.seconds_per_fit, p.error)).collect();
    for p in points.iter_mut() {
        p.pareto = !copy
            .iter()
            .any(|&(t, e)| (t < p.seconds_per_fit && e <= p.error) || (t <= p.seconds_per_fit && e < p.error));
    }
}

/// The process's peak resident memory, bytes.
fn peak_rss() -> u64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    usage.ru_maxrss as u64 * 1024
}

pub fn run(args: SuiteArgs, verbose: bool) -> CliResult {
    let started = Instant::now();
    let ctx = GpuContext::new()?;
    if verbose {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
    let q = args.quick;
    let (n_gpu, n_cpu, n_scipy, repeats) = if q { (100_000, 5_000, 10, 2) } else { (1_000_000, 20_000, 20, 3) };
    let threads = rayon::current_num_threads();
    let mut md = String::new();
    let mut report = serde_json::Map::new();
    let command = format!("tson bench{}", if q { " --quick" } else { "" });
    report.insert("adapter".into(), json!(ctx.describe()));
    report.insert("threads".into(), json!(threads));
    let _ = writeln!(md, "# Benchmarks\n\nMeasured in one run of `{command} --markdown BENCHMARKS.md --plot benchmarks/speed-error.png` \
        on a {threads}-thread CPU with the adapter {} (lavapipe is Mesa's software Vulkan: the \"GPU\" here runs on the same cores as the CPU paths). \
        Timings are medians of {repeats} runs after a warm-up, with [min, max]; the machine is shared, so single figures move by ±10 %.\n", ctx.describe());
    println!("tson bench{}: adapter {}, {threads} CPU threads", if q { " --quick" } else { "" }, ctx.describe());

    // 1. The same fits on every path.
    let data = texels(Design::new(&plan::paper69(), Form::Scaled, false), n_gpu, 7, 0.01);
    let m = data.design.len();
    let gpu_default = FitConfig { solver: gpu_fit::DEFAULT_SOLVER, refine: Refine::BestStart, ..Default::default() };
    let cpu_default = FitConfig { solver: fit::DEFAULT_SOLVER, refine: Refine::BestStart, ..Default::default() };
    let first = gpu_fit::Batch { n_fits: 1, values: &data.values[..m], weights: None };
    let compile = Instant::now();
    for solver in [Solver::Plain, Solver::Separable] {
        gpu_fit::fit_batch(&ctx, &data.design, first, &FitConfig { solver, ..gpu_default.clone() })?;
    }
    let compile_s = compile.elapsed().as_secs_f64();
    let mut paths = vec![
        gpu_run(&ctx, &data, n_gpu, &gpu_default, repeats, "GPU f32, plain LM")?,
        gpu_run(
            &ctx,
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
    let reference = fit::fit_batch(
        &data.design,
        &data.values[..n_cpu * m].iter().map(|&v| v as f64).collect::<Vec<_>>(),
        None,
        &FitConfig { refine: Refine::AllStarts, ..cpu_default.clone() },
    );
    let scipy = super::bench::scipy_fits(args.python.as_deref(), &data.values, m, n_scipy);
    let _ = writeln!(md, "## The same fits on every path\n\n{n_gpu} texels (GPU; CPU {n_cpu}, SciPy {n_scipy}: rates are per fit) of TSON at the paper's 69 captures, \
        σ ∈ [0.08, 0.58], k ∈ [0.02, 0.42], 1 % noise; the best of 6 σ starts refined. Observation evaluations/s = fits/s × 69 × (starts + LM iterations + 1). \
        Errors: |Δσ| + |Δk| against the truth, and |Δσ| against the f64 reference (CPU separable from every start).\n\n\
        | path | fits/s | seconds [min, max] | observation evals/s | median / p95 error vs truth | max \\|Δσ\\| vs f64 | statuses |\n|---|---|---|---|---|---|---|");
    println!(
        "{:<34} {:>12} {:>22} {:>14} {:>20} {:>12}",
        "path", "fits/s", "s [min, max]", "obs evals/s", "err vs truth (p50/p95)", "vs f64"
    );
    let mut rows = Vec::new();
    for p in &paths {
        let iterations = p.results.iter().map(|r| r.iterations as f64).sum::<f64>() / p.results.len().max(1) as f64;
        let evals = p.fits_per_s() * m as f64 * (6.0 + iterations + 1.0);
        let (e50, e95) = error_vs(&p.results, &data.truth);
        let vs_ref = p.results.iter().zip(&reference).map(|(a, b)| (a.sigma - b.sigma).abs()).fold(0.0, f64::max);
        println!(
            "{:<34} {:>12.0} {:>8.3} [{:.3}, {:.3}] {:>14.3e} {:>9.1e} / {:.1e} {:>12.1e}",
            p.name,
            p.fits_per_s(),
            p.spread.median,
            p.spread.min,
            p.spread.max,
            evals,
            e50,
            e95,
            vs_ref
        );
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.3} [{:.3}, {:.3}] | {:.3e} | {:.1e} / {:.1e} | {:.1e} | {} |",
            p.name,
            p.fits_per_s(),
            p.spread.median,
            p.spread.min,
            p.spread.max,
            evals,
            e50,
            e95,
            vs_ref,
            status_shares(&p.results)
        );
        rows.push(json!({"path": p.name, "fits": p.n, "fits_per_s": p.fits_per_s(), "median_s": p.spread.median, "min_s": p.spread.min, "max_s": p.spread.max,
            "observation_evals_per_s": evals, "mean_iterations": iterations, "error_median": e50, "error_p95": e95, "max_sigma_vs_f64": vs_ref, "statuses": status_shares(&p.results)}));
    }
    let scipy_rate = match &scipy {
        Ok((rate, sigma)) => {
            let (e50, e95) = error_vs(
                &sigma
                    .iter()
                    .map(|&(s, k)| FitResult { sigma: s, k, ..FitResult::invalid(FitModel::Tson, 0) })
                    .collect::<Vec<_>>(),
                &data.truth,
            );
            println!("{:<34} {:>12.1} {:>51.1e} / {:.1e}", "SciPy least_squares, 6 starts", rate, e50, e95);
            let _ = writeln!(
                md,
                "| SciPy least_squares (NumPy model), 6 starts | {rate:.1} | | | {e50:.1e} / {e95:.1e} | | |"
            );
            rows.push(
                json!({"path": "scipy", "fits": n_scipy, "fits_per_s": rate, "error_median": e50, "error_p95": e95}),
            );
            Some(*rate)
        }
        Err(why) => {
            println!("SciPy: not timed ({why})");
            let _ = writeln!(md, "| SciPy | not timed: {why} | | | | | |");
            None
        }
    };
    let gpu_rate = paths[0].fits_per_s();
    let cpu_same = paths[2].fits_per_s();
    let one_m = paths[0].spread.median * 1e6 / n_gpu as f64;
    let _ = writeln!(md, "\nKernel compile at first use (both solvers): {compile_s:.2} s. GPU plain / CPU plain (same algorithm): **{:.1}×**; GPU separable / CPU separable: {:.1}×{}; \
        1 M texels × 69 end to end on the GPU: **{one_m:.2} s** (target ≤ 1.5 s{}).\n",
        gpu_rate / cpu_same, paths[1].fits_per_s() / paths[3].fits_per_s(),
        scipy_rate.map_or(String::new(), |s| format!("; GPU plain / SciPy per fit: **{:.0}×**", gpu_rate / s)),
        if q { ", extrapolated from the quick run's 100 000" } else { "" });
    report.insert("paths".into(), json!(rows));
    report.insert("compile_s".into(), json!(compile_s));

    // The real CUReT samples: GPU against CPU on all 61.
    {
        let curet = tson_engine::curet::bundled();
        let mut worst: f64 = 0.0;
        let mut same_status = 0;
        let t = Instant::now();
        let samples = &curet.samples;
        let design = Design::new(&curet.pairs, Form::ScaledBrdf, false);
        for (_, values) in samples {
            let cpu = fit::fit(&design, Data { values: &values, weights: None }, &FitConfig::default());
            let v32: Vec<f32> = values.iter().map(|&v| v as f32).collect();
            let gpu = gpu_fit::fit_batch(
                &ctx,
                &design,
                gpu_fit::Batch { n_fits: 1, values: &v32, weights: None },
                &FitConfig::default(),
            )?
            .remove(0);
            worst = worst.max((gpu.sigma - cpu.sigma).abs());
            same_status += usize::from(gpu.status == cpu.status);
        }
        let _ = writeln!(md, "The real CUReT samples (61 surfaces, 205 BRDF values each, BRDF form): GPU against CPU f64, max |Δσ| {worst:.1e}, same status on {same_status} of {} ({:.1} s for both paths, one fit per kernel call). The SciPy peer agreement on them is a test (tests/peer).\n", samples.len(), t.elapsed().as_secs_f64());
        println!("CUReT: {} samples, GPU vs CPU max |Δσ| {worst:.1e}, same status {same_status}", samples.len());
        report.insert(
            "curet".into(),
            json!({"samples": samples.len(), "max_sigma_gpu_vs_cpu": worst, "same_status": same_status}),
        );
    }

    // 2. Scaling.
    let _ = writeln!(md, "## Scaling\n\nGPU plain LM (default configuration). Texels at 69 observations, then observations per texel (random directions) at a fixed texel count.\n\n| texels | observations | seconds | µs per fit | ns per observation |\n|---|---|---|---|---|");
    let mut scaling = Vec::new();
    let sizes: &[usize] = if q { &[1_000, 10_000, 100_000] } else { &[1_000, 10_000, 100_000, 1_000_000] };
    for &n in sizes {
        let p = gpu_run(&ctx, &data, n, &gpu_default, repeats, "")?;
        let _ = writeln!(
            md,
            "| {n} | 69 | {:.4} | {:.2} | {:.2} |",
            p.spread.median,
            1e6 * p.spread.median / n as f64,
            1e9 * p.spread.median / (n * m) as f64
        );
        scaling.push(json!({"texels": n, "observations": 69, "median_s": p.spread.median}));
    }
    let n_obs = if q { 20_000 } else { 100_000 };
    for &obs in &[10usize, 25, 69, 150, 400] {
        let d = texels(random_design(obs, 11 + obs as u64), n_obs, 3, 0.01);
        let first = gpu_fit::Batch { n_fits: 1, values: &d.values[..obs], weights: None };
        gpu_fit::fit_batch(&ctx, &d.design, first, &gpu_default)?;
        let p = gpu_run(&ctx, &d, n_obs, &gpu_default, repeats, "")?;
        let _ = writeln!(
            md,
            "| {n_obs} | {obs} | {:.4} | {:.2} | {:.2} |",
            p.spread.median,
            1e6 * p.spread.median / n_obs as f64,
            1e9 * p.spread.median / (n_obs * obs) as f64
        );
        scaling.push(json!({"texels": n_obs, "observations": obs, "median_s": p.spread.median}));
    }
    report.insert("scaling".into(), json!(scaling));
    println!("scaling: {} rows", scaling.len());

    // 3. Speed against error.
    let n_sweep = if q { 20_000 } else { 100_000 };
    let n_sweep_cpu = if q { 2_000 } else { 5_000 };
    let mut points = Vec::new();
    // Noise-free, so that the error is the solver's own.
    let data = texels(Design::new(&plan::paper69(), Form::Scaled, false), n_sweep, 9, 0.0);
    let first = gpu_fit::Batch { n_fits: 1, values: &data.values[..m], weights: None };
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
    for (label, config) in &gpu_configs {
        gpu_fit::fit_batch(&ctx, &data.design, first, config)?;
        let p = gpu_run(&ctx, &data, n_sweep, config, repeats, label)?;
        points.push(Point {
            label: label.clone(),
            seconds_per_fit: p.spread.median / n_sweep as f64,
            error: error_vs(&p.results, &data.truth).0,
            pareto: false,
        });
    }
    for (label, config) in [
        ("CPU f64 separable".to_string(), cpu_default.clone()),
        ("CPU f64 plain".to_string(), FitConfig { solver: Solver::Plain, ..cpu_default.clone() }),
        ("CPU f64 all starts".to_string(), FitConfig { refine: Refine::AllStarts, ..cpu_default.clone() }),
    ] {
        let p = cpu_run(&data, n_sweep_cpu, &config, repeats, &label)?;
        points.push(Point {
            label,
            seconds_per_fit: p.spread.median / n_sweep_cpu as f64,
            error: error_vs(&p.results, &data.truth).0,
            pareto: false,
        });
    }
    mark_pareto(&mut points);
    let _ = writeln!(md, "\n## Speed against error\n\n{n_sweep} texels on the GPU ({n_sweep_cpu} on the CPU), noise-free, so that the error is the solver's own: one setting changed at a time from the default. \
        Error: median |Δσ| + |Δk| against the truth (Lambert and Oren–Nayar models cannot fit k, so their error is mostly the k they leave out).\n\n\
        | configuration | µs per fit | error | on the Pareto front |\n|---|---|---|---|");
    for p in &points {
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2e} | {} |",
            p.label,
            1e6 * p.seconds_per_fit,
            p.error,
            if p.pareto { "yes" } else { "" }
        );
    }
    let plot_note = match &args.plot {
        Some(path) => {
            let dir = path.parent().map(|d| d.to_path_buf()).unwrap_or_default();
            std::fs::create_dir_all(&dir).ok();
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("speed-error").to_string();
            figures::save(
                &SweepPlot { points: &points },
                if dir.as_os_str().is_empty() { std::path::Path::new(".") } else { &dir },
                &stem,
            )?;
            format!("\n![speed against error]({})\n", path.display())
        }
        None => String::new(),
    };
    md.push_str(&plot_note);
    report.insert("speed_vs_error".into(), json!(points.iter().map(|p| json!({"label": p.label, "seconds_per_fit": p.seconds_per_fit, "error": p.error, "pareto": p.pareto})).collect::<Vec<_>>()));
    println!(
        "speed vs error: {} configurations, {} on the Pareto front",
        points.len(),
        points.iter().filter(|p| p.pareto).count()
    );

    // 4. The share of the adapter's peak: the kernel alone (one tile, data on the device, nothing
    // read back) on the sweep's noise-free texels, against the bound its own operation count sets.
    // Peak and kernel timed in alternation, each its best over the rounds: on a shared machine
    // the load changes from second to second, and timing one after the other compared a quiet
    // moment with a busy one (shares from 77 to 90 % between runs).
    let obs = gpu_fit::observation_major(&data.values, m);
    let batch = gpu_fit::Batch { n_fits: n_sweep, values: &obs, weights: None };
    // The same texels with every observation taken twice (the same fits, each pass twice as long):
    // the difference is the work that grows with the observations.
    let d = &data.design;
    let twice = Design {
        geometry: [&d.geometry[..], &d.geometry[..]].concat(),
        normal_geometry: [&d.normal_geometry[..], &d.normal_geometry[..]].concat(),
        factor: [&d.factor[..], &d.factor[..]].concat(),
        ..d.clone()
    };
    let twice_values: Vec<f32> = data.values.chunks(m).flat_map(|v| v.iter().chain(v).copied()).collect();
    let twice_obs = gpu_fit::observation_major(&twice_values, 2 * m);
    let twice_batch = gpu_fit::Batch { n_fits: n_sweep, values: &twice_obs, weights: None };
    let mut peak = tson_engine::gpu::peak::Peak { flops_per_s: 0.0, exps_per_s: 0.0 };
    let (mut kernel_s, mut passes) = (f64::INFINITY, Vec::new());
    let (mut twice_s, mut twice_passes) = (f64::INFINITY, Vec::new());
    for _ in 0..PEAK_ROUNDS {
        let p = tson_engine::gpu::peak::measure(&ctx, 1)?;
        peak = tson_engine::gpu::peak::Peak {
            flops_per_s: peak.flops_per_s.max(p.flops_per_s),
            exps_per_s: peak.exps_per_s.max(p.exps_per_s),
        };
        let timing = gpu_fit::time_kernel(&ctx, &data.design, batch, &gpu_default, 1)?;
        (kernel_s, passes) = (kernel_s.min(timing.seconds), timing.normal_passes);
        let timing = gpu_fit::time_kernel(&ctx, &twice, twice_batch, &gpu_default, 1)?;
        (twice_s, twice_passes) = (twice_s.min(timing.seconds), timing.normal_passes);
    }
    let tile = passes.len();
    // The normal-equation passes each fit needs (LM trial points, accepted or not, and the final
    // pass), as the kernel counts them, and what the adapter executes: fit i runs on lane i of a
    // SIMD group of `lanes` consecutive invocations, and a group runs passes until its slowest
    // lane has converged, the others masked.
    let lanes = (ctx.info.subgroup_max_size as usize).max(1);
    let useful = passes.iter().map(|&p| p as f64).sum::<f64>() / tile.max(1) as f64;
    let executed_of = |passes: &[u32]| {
        passes.chunks(lanes).map(|g| g.iter().copied().max().unwrap_or(0) as f64 * g.len() as f64).sum::<f64>()
            / passes.len().max(1) as f64
    };
    let executed = executed_of(&passes);
    // Operations: the multiplies and adds of the start scan (counted as generated) and of each
    // normal-equation pass, and the pass's one exp per observation. Each multiply or add is one
    // flop at the measured rate: lavapipe fuses none (its NIR lowers fma to a multiply and an
    // add, in the peak kernel too), so a flop is an instruction on this adapter.
    let scan_flops_of =
        |design: &Design| gpu_fit::kernel_ops(design, &gpu_default, false).start_scan.map_or(0, |o| o.flops) as f64;
    let scan_flops = scan_flops_of(&data.design);
    let bound_of = |design: &Design, normal_passes: f64| {
        let m = design.len() as f64;
        let flops = tile as f64
            * (scan_flops_of(design)
                + normal_passes
                    * m
                    * gpu_fit::kernel_ops(design, &gpu_default, false).normal_tson.per_observation.flops as f64);
        let exps = tile as f64 * m * normal_passes;
        (flops, exps, flops / peak.flops_per_s + exps / peak.exps_per_s)
    };
    let (flops, exps, bound) = bound_of(&data.design, executed);
    let (useful_flops, _, useful_bound) = bound_of(&data.design, useful);
    let share = bound / kernel_s;
    let useful_share = useful_bound / kernel_s;
    // The work that doubling the observations adds, against the bound it adds.
    let twice_executed = executed_of(&twice_passes);
    let marginal_share = (bound_of(&twice, twice_executed).2 - bound) / (twice_s - kernel_s);
    let end_to_end = paths[0].spread.median / paths[0].n as f64 * tile as f64;
    let normal_flops = gpu_fit::kernel_ops(&data.design, &gpu_default, false).normal_tson.per_observation.flops as f64;
    let _ = writeln!(md, "\n## Share of the adapter's peak\n\nMeasured in the same run by shaders/peak.wgsl: **{:.2} GFLOP/s** and **{:.2} G exp/s**. \
        On this adapter a flop is an instruction: lavapipe fuses no multiply-add (its compiler lowers `fma` to a multiply and an add, in the peak kernel as in the fit kernel; seen in their compiled x86 code), so the peak counts multiplies and adds, each one flop. \
        The plain fit kernel alone (one tile of {tile} noise-free texels with its data on the device, nothing read back) takes {kernel_s:.4} s (peak and kernel each the best of {PEAK_ROUNDS} rounds, timed in alternation). \
        Its operations: the start scan's {scan_flops:.0} multiplies and adds per fit (counted as the kernel is generated: S and D at the σ starts are constants, so the scan has no exp), \
        and per normal-equation pass {normal_flops:.0} multiplies and adds and one exp per observation (counted in the generated code), \
        as the adapter executes them — SIMD groups of {lanes} lanes (the adapter's subgroup size), each running normal-equation passes until its slowest fit converges: {executed:.2} per fit executed, \
        against {useful:.2} that each fit needs on average (LM trial points, accepted or not, and the final pass, as the kernel counts them) — come to {flops:.3e} flops and {exps:.3e} exps: \
        a bound of {bound:.4} s at that peak, so the kernel runs at **{:.0} %** of it. \
        Counting only each fit's own passes ({useful_flops:.3e} flops), the useful work is {:.0} % of the peak's worth; the difference is the masked lanes of a group waiting for its slowest fit. \
        End to end, with the host's checks, upload and readback: {:.0} %. \
        The peak is the adapter's best case (three vec4 chains of straight-line code; eight chains or a nested loop measured a half to a seventh of it). \
        Where the rest goes. The same texels with every observation taken twice (the same fits, each pass twice as long), timed in the same rounds, take {twice_s:.4} s: \
        the work that doubling adds runs at **{:.0} %** of the bound it adds (a pass over 138 observations costs less per observation than one over 69, so this is above the passes' own share below), so what costs the kernel its share is mostly work that does not grow with the observations as the passes do. \
        In the compiled code (Mesa 22.3.6, this kernel on 100 000 texels sampled with perf): the normal-equation passes take about 63 % of the kernel's time, at about 75 % of their bound \
        (per observation about 72 instructions: its 38 flops, the exp's 13 and about 19 moves between registers and the stack, LLVM scheduling the unrolled pass sum by sum and spilling each observation's terms); \
        copying each fit's values from the storage buffer, which lavapipe reads lane by lane (four values a read), about 10 %; the start scan's sums 8 % and its choice of start 4 %; \
        the LM step between passes 8 %; the design's constants, materialized once per SIMD group, 4 %; writing the results 3 %. Only the passes and the scan's sums are in the bound.\n",
        peak.flops_per_s / 1e9, peak.exps_per_s / 1e9, 100.0 * share, 100.0 * useful_share, 100.0 * useful_bound / end_to_end, 100.0 * marginal_share);
    println!("peak: {:.2} GFLOP/s, {:.2} Gexp/s; the fit kernel alone ({kernel_s:.4} s) at {:.0} % of the bound of what it executes ({:.0} % counting useful work only; {lanes}-lane groups, {executed:.2} vs {useful:.2} normal passes per fit); the work that doubling the observations adds at {:.0} % of its bound",
        peak.flops_per_s / 1e9, peak.exps_per_s / 1e9, 100.0 * share, 100.0 * useful_share, 100.0 * marginal_share);
    report.insert("peak".into(), json!({"flops_per_s": peak.flops_per_s, "exps_per_s": peak.exps_per_s, "tile": tile, "kernel_s": kernel_s,
        "scan_flops_per_fit": scan_flops, "normal_pass_flops_per_observation": normal_flops, "fit_flops": flops, "fit_exps": exps,
        "bound_s": bound, "share": share, "simd_lanes": lanes, "normal_passes_executed": executed, "normal_passes_useful": useful,
        "useful_bound_s": useful_bound, "useful_share": useful_share, "useful_share_end_to_end": useful_bound / end_to_end,
        "twice_observations_kernel_s": twice_s, "twice_observations_passes_executed": twice_executed, "added_work_share": marginal_share}));

    // 5. Grid evaluation against the CPU.
    let grid = super::bench::grid_ratio(&ctx, if q { 2_000_000 } else { 8_000_000 }, repeats)?;
    let _ = writeln!(md, "## Grid evaluation\n\nDense TSON grid ({} values), GPU end to end (dispatch and readback) against the CPU f64 on all cores: **{:.2}×** [{:.2}, {:.2}] (target ≥ 3×; `tson bench grid` has the details).\n", grid.0, grid.1, grid.2, grid.3);
    println!("grid: GPU / CPU all cores {:.2}× [{:.2}, {:.2}]", grid.1, grid.2, grid.3);
    report.insert("grid".into(), json!({"values": grid.0, "gpu_over_cpu": grid.1, "min": grid.2, "max": grid.3}));

    // 6. Hard cases.
    let _ = writeln!(md, "## Hard cases\n\nEach fitted on both backends (engine/src/hard_cases.rs; asserted by engine/tests/gpu_fit.rs): the status, and whether any output is non-finite (none may be).\n\n| case | CPU f64 | GPU f32 | non-finite output |\n|---|---|---|---|");
    let mut hard = Vec::new();
    let mut any_bad = false;
    for case in hard_cases() {
        let cpu = fit::fit(
            &case.design,
            Data { values: &case.values, weights: case.weights.as_deref() },
            &FitConfig::default(),
        );
        let v32: Vec<f32> = case.values.iter().map(|&v| v as f32).collect();
        let w32: Option<Vec<f32>> = case.weights.as_ref().map(|w| w.iter().map(|&v| v as f32).collect());
        let gpu = gpu_fit::fit_batch(
            &ctx,
            &case.design,
            gpu_fit::Batch { n_fits: 1, values: &v32, weights: w32.as_deref() },
            &FitConfig::default(),
        )?
        .remove(0);
        let bad = !all_finite(&cpu) || !all_finite(&gpu);
        any_bad |= bad;
        println!(
            "  {:<30} cpu {:<15} gpu {:<15} {}",
            case.name,
            cpu.status.name(),
            gpu.status.name(),
            if bad { "NON-FINITE" } else { "finite" }
        );
        let _ = writeln!(
            md,
            "| {} | {} (σ {:.3}, k {:.3}) | {} (σ {:.3}, k {:.3}) | {} |",
            case.name,
            cpu.status.name(),
            cpu.sigma,
            cpu.k,
            gpu.status.name(),
            gpu.sigma,
            gpu.k,
            if bad { "**yes**" } else { "none" }
        );
        hard.push(json!({"case": case.name, "cpu": cpu.status.name(), "gpu": gpu.status.name(), "non_finite": bad}));
    }
    report.insert("hard_cases".into(), json!(hard));

    // The targets, as ratios measured in this run.
    let met = |ok: bool| if ok { "met" } else { "**not met**" };
    let scipy_ratio = scipy_rate.map(|r| gpu_rate / r);
    let _ = writeln!(md, "\n## Targets (this run)\n\n| target | measured | |\n|---|---|---|\n\
        | 1 M texels × 69 in ≤ 1.5 s end to end | {one_m:.2} s{} | {} |\n\
        | fit kernel ≥ 80 % of its arithmetic/exp bound | {:.0} % of what it executes, {:.0} % counting useful work only (estimated); the work that doubling the observations adds at {:.0} % | {} |\n\
        | GPU ≥ 5× CPU f64 on all cores, same algorithm | {:.1}× (plain) | {} |\n\
        | GPU ≥ 10 000× SciPy per fit | {} | {} |\n\
        | grid evaluation ≥ 3× the CPU | {:.2}× | {} |\n\
        | the same bench on a real GPU, against Gpufit's published 3 × 10⁶ fits/s (2-D Gaussian, 25 points) | not run: no device was lent to this task | — |\n",
        if q { " (extrapolated)" } else { "" }, met(one_m <= 1.5), 100.0 * share, 100.0 * useful_share, 100.0 * marginal_share, met(share >= 0.8), gpu_rate / cpu_same, met(gpu_rate / cpu_same >= 5.0),
        scipy_ratio.map_or("not timed".to_string(), |r| format!("{r:.0}×")), scipy_ratio.map_or("—", |r| met(r >= 10_000.0)), grid.1, met(grid.1 >= 3.0));

    // 7. Peak memory.
    let rss = peak_rss();
    let _ = writeln!(md, "\n## Memory\n\nPeak resident memory of the whole run: {:.2} GB. (`tson fit` of a 1024×1024 × 69 RGB capture set: see README.)\n\nTotal run time {:.0} s.", rss as f64 / 1e9, started.elapsed().as_secs_f64());
    println!("peak memory {:.2} GB; {:.0} s", rss as f64 / 1e9, started.elapsed().as_secs_f64());
    report.insert("peak_rss_bytes".into(), json!(rss));
    for (path, text) in [
        (args.markdown.as_ref(), md.clone()),
        (args.json.as_ref(), serde_json::to_string_pretty(&serde_json::Value::Object(report)).expect("json") + "\n"),
    ] {
        if let Some(path) = path {
            std::fs::write(path, text).map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
        }
    }
    if any_bad {
        return Err(CliError::Failure("a hard case gave a non-finite output".into()));
    }
    paths.clear();
    Ok(())
}
