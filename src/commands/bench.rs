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
use tson_engine::backend::Backend;
use tson_engine::fit::{self, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver};
use tson_engine::gpu::fit as gpu_fit;
use tson_engine::gpu::GpuContext;
use tson_engine::grid::{Axis, GridSpec};
use tson_engine::plan;
use tson_engine::{EvalOptions, Model};

use crate::error::{CliError, CliResult};

/// Speed against error. With no subcommand, the whole report (`--quick` for a short run,
/// `--markdown BENCHMARKS.md --plot benchmarks/speed-error.png` for the repository's page).
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: Option<BenchWhat>,
    #[command(flatten)]
    pub suite: super::bench_suite::SuiteArgs,
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Dense grid evaluation: GPU vs CPU (one thread and all cores).
    Grid(GridBenchArgs),
    /// Per-texel fits of the paper's 69 captures: GPU vs CPU, separable vs plain.
    Fit(FitBenchArgs),
}

#[derive(Args, Debug)]
pub struct FitBenchArgs {
    /// Texels fitted on the GPU per run.
    #[arg(long, default_value_t = 1_000_000)]
    pub texels: usize,
    /// Texels fitted on the CPU per run (its rate is per fit, so a subsample suffices).
    #[arg(long, default_value_t = 20_000)]
    pub cpu_texels: usize,
    /// Timed runs per path (after one untimed warm-up that also compiles the kernel).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Texels fitted by SciPy's least_squares (6 starts each), when a Python with NumPy and SciPy
    /// is found (`--python`, else `.venv/bin/python` as scripts/test.sh sets it up); 0 skips it.
    #[arg(long, default_value_t = 20)]
    pub scipy_texels: usize,
    /// The Python to run the SciPy peer with.
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// Iteration cap of the LM refinement.
    #[arg(long, default_value_t = fit::DEFAULT_MAX_ITERATIONS)]
    pub max_iterations: u32,
    /// Also write the figures as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Multiplicative noise on the simulated values, relative standard deviation (`tson bench`
    /// uses 0.01).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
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
        Some(BenchWhat::Grid(a)) => grid(a, verbose),
        Some(BenchWhat::Fit(a)) => fit_bench(a, verbose),
        None => super::bench_suite::run(args.suite, verbose),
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

/// Evaluates the whole grid and consumes every value (so that nothing is optimized away).
fn evaluate_all(spec: &GridSpec, backend: Backend<'_>) -> CliResult {
    let mut sum = 0f64;
    backend.grid_tiles(spec, None, |t| {
        sum += t.iter().map(|&v| v as f64).sum::<f64>();
        Ok(())
    })?;
    std::hint::black_box(sum);
    Ok(())
}

fn grid(args: GridBenchArgs, verbose: bool) -> CliResult {
    let spec = bench_spec(args.values);
    let n = spec.len() as f64;
    let ctx = GpuContext::new()?;
    if verbose {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
    let consume = |backend: Backend<'_>| evaluate_all(&spec, backend);
    let gpu = time_runs(args.repeats, || consume(Backend::Gpu(&ctx)))?;
    let all_cores = time_runs(args.repeats, || consume(Backend::Cpu))?;
    let one_thread_pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| CliError::Failure(format!("thread pool: {e}")))?;
    let one_thread = one_thread_pool.install(|| time_runs(args.repeats, || consume(Backend::Cpu)))?;

    // The GPU's error against the f64 model, on every value of one run.
    let mut gpu_values = Vec::with_capacity(spec.len() as usize);
    Backend::Gpu(&ctx).grid_tiles(&spec, None, |t| {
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
    println!(
        "grid evaluation, TSON σ = {} k = {}, {} values per run, {} timed runs each",
        spec.sigma,
        spec.k,
        spec.len(),
        args.repeats
    );
    println!("adapter: {}", ctx.describe());
    println!("{:<28} {:>12} {:>22}", "path", "M evals/s", "seconds: median [min, max]");
    for (name, s) in [
        ("gpu (f32, incl. readback)", &gpu),
        ("cpu f64, 1 thread", &one_thread),
        (&*format!("cpu f64, {threads} threads"), &all_cores),
    ] {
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
        let spread =
            |s: &Spread| json!({"median_s": s.median, "min_s": s.min, "max_s": s.max, "evals_per_s": n / s.median});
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

fn errors(results: &[FitResult], truth: &[[f64; 3]]) -> (f64, f64, f64, f64) {
    let mut ds: Vec<f64> = results.iter().zip(truth).map(|(r, t)| (r.sigma - t[0]).abs()).collect();
    let mut dk: Vec<f64> = results.iter().zip(truth).map(|(r, t)| (r.k - t[1]).abs()).collect();
    ds.sort_by(f64::total_cmp);
    dk.sort_by(f64::total_cmp);
    (ds[ds.len() / 2], ds[ds.len() - 1], dk[dk.len() / 2], dk[dk.len() - 1])
}

fn fit_bench(args: FitBenchArgs, verbose: bool) -> CliResult {
    let ctx = GpuContext::new()?;
    if verbose {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
    let design = Design::new(&plan::paper69(), Form::Scaled, false);
    let m = design.len();
    let super::bench_suite::Data69 { design, truth, values } =
        super::bench_suite::texels(design, args.texels, 7, args.noise);
    let cpu_n = args.cpu_texels.min(args.texels);
    let cpu_values: Vec<f64> = values[..cpu_n * m].iter().map(|&v| v as f64).collect();
    let by_observation = gpu_fit::observation_major(&values, m);
    let batch = gpu_fit::Batch { n_fits: args.texels, values: &by_observation, weights: None };
    let first = gpu_fit::Batch { n_fits: 1, values: &values[..m], weights: None };
    println!(
        "per-texel TSON fits, scaled form, the paper's 69 captures, {}; best start refined",
        if args.noise > 0.0 { format!("{} % noise", 100.0 * args.noise) } else { "noise-free".into() }
    );
    println!("adapter: {}", ctx.describe());
    println!(
        "{:<34} {:>12} {:>24} {:>22} {:>22}",
        "path", "fits/s", "seconds: median [min,max]", "|Δσ| median / max", "|Δk| median / max"
    );
    let mut report = Vec::new();
    for solver in [Solver::Separable, Solver::Plain] {
        let config =
            FitConfig { solver, refine: Refine::BestStart, max_iterations: args.max_iterations, ..Default::default() };
        let compile = Instant::now();
        gpu_fit::fit_batch(&ctx, &design, first, &config)?;
        let compile_s = compile.elapsed().as_secs_f64();
        let mut results = Vec::new();
        let gpu = time_runs(args.repeats, || {
            results = gpu_fit::fit_batch(&ctx, &design, batch, &config)?;
            Ok(())
        })?;
        let (gs_med, gs_max, gk_med, gk_max) = errors(&results, &truth);
        let cpu_config = config.clone();
        let mut cpu_results = Vec::new();
        let cpu = time_runs(args.repeats, || {
            cpu_results = fit::fit_batch(&design, &cpu_values, None, &cpu_config);
            Ok(())
        })?;
        let (cs_med, cs_max, ck_med, ck_max) = errors(&cpu_results, &truth[..cpu_n]);
        let mean_it = results.iter().map(|r| r.iterations as f64).sum::<f64>() / results.len() as f64;
        let max_it = results.iter().map(|r| r.iterations).max().unwrap_or(0);
        let gpu_rate = args.texels as f64 / gpu.median;
        let cpu_rate = cpu_n as f64 / cpu.median;
        let name = format!("{solver:?}").to_lowercase();
        println!(
            "{:<34} {:>12.0} {:>10.3} [{:.3}, {:.3}] {:>10.1e} / {:.1e} {:>10.1e} / {:.1e}",
            format!("gpu {name} ({} texels)", args.texels),
            gpu_rate,
            gpu.median,
            gpu.min,
            gpu.max,
            gs_med,
            gs_max,
            gk_med,
            gk_max
        );
        println!(
            "{:<34} {:>12.0} {:>10.3} [{:.3}, {:.3}] {:>10.1e} / {:.1e} {:>10.1e} / {:.1e}",
            format!("cpu f64 {name}, {} threads", rayon::current_num_threads()),
            cpu_rate,
            cpu.median,
            cpu.min,
            cpu.max,
            cs_med,
            cs_max,
            ck_med,
            ck_max
        );
        println!("  gpu / cpu: {:.1}×; kernel compile at first use {compile_s:.2} s; observations/s on the GPU {:.3e}; GPU iterations mean {mean_it:.1}, max {max_it}", gpu_rate / cpu_rate, gpu_rate * m as f64);
        report.push(json!({"solver": name, "gpu": {"fits_per_s": gpu_rate, "median_s": gpu.median, "min_s": gpu.min, "max_s": gpu.max,
            "texels": args.texels, "compile_s": compile_s, "sigma_err_median": gs_med, "sigma_err_max": gs_max, "k_err_median": gk_med, "k_err_max": gk_max},
            "cpu": {"fits_per_s": cpu_rate, "median_s": cpu.median, "texels": cpu_n, "sigma_err_max": cs_max, "k_err_max": ck_max}}));
    }
    // SciPy per fit on a subsample, from the same data: the ratio of the GPU to the peer.
    let gpu_plain_rate = report.iter().find(|r| r["solver"] == "plain").and_then(|r| r["gpu"]["fits_per_s"].as_f64());
    if args.scipy_texels > 0 {
        match scipy_rate(&args, &design, &values, &truth, m) {
            Ok((rate, sigma_err)) => {
                println!(
                    "scipy least_squares, 6 starts ({} texels): {rate:.1} fits/s, max |Δσ| {sigma_err:.1e}",
                    args.scipy_texels.min(args.texels)
                );
                if let Some(g) = gpu_plain_rate {
                    println!("  gpu plain / scipy: {:.0}× per fit", g / rate);
                }
                report.push(
                    json!({"scipy": {"fits_per_s": rate, "texels": args.scipy_texels, "sigma_err_max": sigma_err}}),
                );
            }
            Err(why) => println!("scipy: not timed ({why})"),
        }
    }

    // "Model only what a scene needs": texels with 1 % noise (so that BIC decides), either all
    // purely diffuse (k = 0) or the first half so, as a region of a sample would be; fitted as TSON
    // everywhere, with --model auto fitting all three models everywhere (no probe), and with auto
    // skipping TSON where the lobe probe shows no specular term can pay for itself.
    let n_auto = args.texels.min(200_000);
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
        let noisy_batch = gpu_fit::Batch { n_fits: n_auto, values: &noisy_obs, weights: None };
        for (label, model, lobe_probe) in [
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
            gpu_fit::fit_batch(&ctx, &design, first, &config)?;
            let mut results = Vec::new();
            let t = time_runs(args.repeats, || {
                results = gpu_fit::fit_batch(&ctx, &design, noisy_batch, &config)?;
                Ok(())
            })?;
            let count = |m: FitModel| results.iter().filter(|r| r.model == m).count();
            println!(
                "gpu {label:<16} ({n_auto} texels, {share}): {:.3} s [{:.3}, {:.3}]; chosen lambert {} on {} tson {}",
                t.median,
                t.min,
                t.max,
                count(FitModel::Lambert),
                count(FitModel::OrenNayar),
                count(FitModel::Tson)
            );
            report.push(json!({"case": label, "data": share, "texels": n_auto, "median_s": t.median, "chosen_tson": count(FitModel::Tson),
                "chosen_on": count(FitModel::OrenNayar), "chosen_lambert": count(FitModel::Lambert)}));
        }
    }
    if let Some(path) = args.json {
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&json!({"bench": "fit", "adapter": ctx.describe(), "runs": report})).unwrap()
                + "\n",
        )
        .map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}

/// GPU against the CPU on all cores for a dense grid of about `values` values: (values, ratio of
/// the medians, lowest and highest ratio of the extreme timings).
pub fn grid_ratio(ctx: &GpuContext, values: u64, repeats: usize) -> CliResult<(u64, f64, f64, f64)> {
    let spec = bench_spec(values);
    let gpu = time_runs(repeats, || evaluate_all(&spec, Backend::Gpu(ctx)))?;
    let cpu = time_runs(repeats, || evaluate_all(&spec, Backend::Cpu))?;
    Ok((spec.len(), cpu.median / gpu.median, cpu.min / gpu.max, cpu.max / gpu.min))
}

/// SciPy's least_squares (tests/peer/bench_scipy.py, 6 starts) on the first `n` texels of
/// fit-major `values` at the paper's 69 captures: (fits/s, (σ, k) per texel).
pub fn scipy_fits(
    python: Option<&std::path::Path>,
    values: &[f32],
    m: usize,
    n: usize,
) -> Result<(f64, Vec<(f64, f64)>), String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let python = python.map(|p| p.to_path_buf()).unwrap_or_else(|| root.join(".venv/bin/python"));
    if !python.exists() {
        return Err(format!("{} not found; `bash scripts/test.sh` sets it up", python.display()));
    }
    let pairs = plan::paper69_degrees();
    let column =
        |f: &dyn Fn(&((f64, f64), (f64, f64))) -> f64| pairs.iter().map(|p| f(p).to_radians()).collect::<Vec<_>>();
    let spec = json!({
        "theta_i": column(&|p| p.0 .0), "phi_i": column(&|p| p.0 .1),
        "theta_r": column(&|p| p.1 .0), "phi_r": column(&|p| p.1 .1),
        "values": (0..n).map(|i| values[i * m..(i + 1) * m].to_vec()).collect::<Vec<_>>(),
        "starts": fit::DEFAULT_SIGMA_STARTS,
    });
    let dir = std::env::temp_dir().join(format!("tson-bench-scipy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let input = dir.join("texels.json");
    std::fs::write(&input, spec.to_string()).map_err(|e| e.to_string())?;
    let out = std::process::Command::new(&python)
        .arg(root.join("tests/peer/bench_scipy.py"))
        .arg(&input)
        .current_dir(root.join("tests/peer"))
        .output()
        .map_err(|e| format!("{}: {e}", python.display()))?;
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("failed").to_string());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())?;
    let column = |k: &str| {
        v[k].as_array()
            .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect::<Vec<_>>())
            .unwrap_or_default()
    };
    let (sigma, k) = (column("sigma"), column("k"));
    Ok((v["fits_per_s"].as_f64().unwrap_or(f64::NAN), sigma.into_iter().zip(k).collect()))
}

/// `scipy_fits` for `tson bench fit`: (fits/s, max |Δσ| against the truth).
fn scipy_rate(
    args: &FitBenchArgs,
    design: &Design,
    values: &[f32],
    truth: &[[f64; 3]],
    m: usize,
) -> Result<(f64, f64), String> {
    debug_assert_eq!(design.len(), m);
    let (rate, fits) = scipy_fits(args.python.as_deref(), values, m, args.scipy_texels.min(args.texels))?;
    Ok((rate, fits.iter().zip(truth).map(|(f, t)| (f.0 - t[0]).abs()).fold(0.0, f64::max)))
}
