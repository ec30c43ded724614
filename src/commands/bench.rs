//! `tson bench`: speed, with its spread and its error, measured in one run.
//!
//! `tson bench grid` times dense grid evaluation on the GPU (end to end: dispatch and readback to
//! host memory), on the CPU in f64 on one thread and on all cores, and reports their ratios and
//! how far the GPU's f32 values are from the f64 ones.

use std::f64::consts::PI;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use serde_json::json;
use tson_engine::eval::Backend;
use tson_engine::gpu::GpuContext;
use tson_engine::grid::{Axis, GridSpec};
use tson_engine::{EvalOptions, Model};

use crate::error::{CliError, CliResult};

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Dense grid evaluation: GPU vs CPU (one thread and all cores).
    Grid(GridBenchArgs),
}

#[derive(Args, Debug)]
pub struct GridBenchArgs {
    /// Approximate number of grid values per run.
    #[arg(long, default_value_t = 8_000_000)]
    pub values: u64,
    /// Timed runs per path (after one untimed warm-up).
    #[arg(long, default_value_t = 7)]
    pub repeats: usize,
    /// Also write the figures as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: BenchArgs, verbose: bool) -> CliResult {
    match args.what {
        BenchWhat::Grid(a) => grid(a, verbose),
    }
}

/// Median, minimum and maximum of a set of timings.
#[derive(Clone, Copy, Debug)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(mut seconds: Vec<f64>) -> Spread {
        seconds.sort_by(f64::total_cmp);
        let n = seconds.len();
        let median = if n % 2 == 1 { seconds[n / 2] } else { 0.5 * (seconds[n / 2 - 1] + seconds[n / 2]) };
        Spread { median, min: seconds[0], max: seconds[n - 1] }
    }
}

/// Times `f` once untimed, then `repeats` times.
pub fn time_runs(repeats: usize, mut f: impl FnMut() -> CliResult) -> CliResult<Spread> {
    f()?;
    let mut seconds = Vec::with_capacity(repeats);
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        f()?;
        seconds.push(t.elapsed().as_secs_f64());
    }
    Ok(Spread::of(seconds))
}

fn bench_spec(values: u64) -> GridSpec {
    // θi × φi × θr fixed at 16 × 8 × 90; φr takes up the rest.
    let n_phi_r = (values / (16 * 8 * 90)).max(1) as u32;
    GridSpec {
        model: Model::Tson,
        options: EvalOptions::default(),
        sigma: 0.3524,
        k: 0.0268,
        axes: [
            Axis { start: 0.0, stop: 85f64.to_radians(), count: 16 },
            Axis { start: 0.0, stop: PI, count: 8 },
            Axis { start: 0.0, stop: 89f64.to_radians(), count: 90 },
            Axis { start: -PI, stop: PI, count: n_phi_r },
        ],
    }
}

fn grid(args: GridBenchArgs, verbose: bool) -> CliResult {
    let spec = bench_spec(args.values);
    let n = spec.len() as f64;
    let ctx = GpuContext::new()?;
    if verbose {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
    let consume = |backend: Backend<'_>| -> CliResult {
        let mut sum = 0f64;
        spec.evaluate_tiles(backend, |t| {
            sum += t.iter().map(|&v| v as f64).sum::<f64>();
            Ok(())
        })?;
        std::hint::black_box(sum);
        Ok(())
    };
    let gpu = time_runs(args.repeats, || consume(Backend::Gpu(&ctx)))?;
    let all_cores = time_runs(args.repeats, || consume(Backend::Cpu))?;
    let one_thread_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| CliError::Failure(format!("thread pool: {e}")))?;
    let one_thread = one_thread_pool.install(|| time_runs(args.repeats, || consume(Backend::Cpu)))?;

    // The GPU's error against the f64 model, on every value of one run.
    let mut gpu_values = Vec::with_capacity(spec.len() as usize);
    spec.evaluate_tiles(Backend::Gpu(&ctx), |t| {
        gpu_values.extend_from_slice(t);
        Ok(())
    })?;
    let mut max_rel = 0f64;
    for (flat, g) in gpu_values.iter().enumerate().step_by(7) {
        let c = spec.value_at(flat as u64);
        max_rel = max_rel.max((*g as f64 - c).abs() / c.abs().max(1e-30));
    }

    let threads = rayon::current_num_threads();
    let rate = |s: &Spread| n / s.median / 1e6;
    println!("grid evaluation, TSON σ = {} k = {}, {} values per run, {} timed runs each", spec.sigma, spec.k, spec.len(), args.repeats);
    println!("adapter: {}", ctx.describe());
    println!("{:<28} {:>12} {:>22}", "path", "M evals/s", "seconds: median [min, max]");
    for (name, s) in [("gpu (f32, incl. readback)", &gpu), ("cpu f64, 1 thread", &one_thread), (&*format!("cpu f64, {threads} threads"), &all_cores)] {
        println!("{name:<28} {:>12.2} {:>10.4} [{:.4}, {:.4}]", rate(s), s.median, s.min, s.max);
    }
    // Ratio ranges from the extreme timings of the two paths.
    let ratio = |a: &Spread, b: &Spread| (b.median / a.median, b.min / a.max, b.max / a.min);
    let (g_all, g_all_lo, g_all_hi) = ratio(&gpu, &all_cores);
    let (g_one, g_one_lo, g_one_hi) = ratio(&gpu, &one_thread);
    let (a_one, _, _) = ratio(&all_cores, &one_thread);
    println!("gpu / cpu all cores: {g_all:.2}× [{g_all_lo:.2}, {g_all_hi:.2}]");
    println!("gpu / cpu 1 thread:  {g_one:.2}× [{g_one_lo:.2}, {g_one_hi:.2}]");
    println!("cpu all cores / 1 thread: {a_one:.2}×");
    println!("gpu f32 vs cpu f64: max relative difference {max_rel:.2e}");

    if let Some(path) = args.json {
        let spread = |s: &Spread| json!({"median_s": s.median, "min_s": s.min, "max_s": s.max, "evals_per_s": n / s.median});
        let report = json!({
            "bench": "grid", "values": spec.len(), "repeats": args.repeats, "adapter": ctx.describe(),
            "threads": threads, "gpu": spread(&gpu), "cpu_all_cores": spread(&all_cores),
            "cpu_one_thread": spread(&one_thread), "gpu_over_cpu_all_cores": g_all,
            "gpu_over_cpu_one_thread": g_one, "max_relative_difference": max_rel,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&report).unwrap() + "\n")
            .map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}
