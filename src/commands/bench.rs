//! `tson bench`: speed, with its spread and its error, measured in one run by the engine's
//! `bench` and printed here — the whole report, or grid evaluation or per-texel fits alone.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use tson_engine::bench::fit::FitBenchOptions;
use tson_engine::bench::job::JobOptions;
use tson_engine::bench::plan::PlanBenchOptions;
use tson_engine::bench::suite::SuiteOptions;
use tson_engine::bench::{self, Spread};
use tson_engine::gpu::GpuContext;

use crate::error::{CliError, CliResult};
use crate::figures::{self, sweep::SweepPlot};

/// Speed against error. With no subcommand, the whole report (`--quick` for a short run,
/// `--markdown BENCHMARKS.md --plot benchmarks/speed-error.png` for the repository's page).
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: Option<BenchWhat>,
    /// Smaller sizes (about a minute on 2 cores).
    #[arg(long)]
    pub quick: bool,
    /// Write every figure of the report as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the speed-against-error plot to this PNG (an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the report as Markdown to this file (BENCHMARKS.md).
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// The Python with NumPy and SciPy for the SciPy peer (default: .venv/bin/python, as the test
    /// command sets it up).
    #[arg(long)]
    pub python: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Dense grid evaluation: GPU vs CPU (one thread and all cores).
    Grid(GridBenchArgs),
    /// Per-texel fits of the paper's 69 captures: GPU vs CPU, separable vs plain.
    Fit(FitBenchArgs),
    /// The whole job: `tson fit` and `tson fit --rgb` end to end, as their own processes, on a
    /// simulated capture set written as 16-bit PNG and as float OpenEXR, against the GPU fit of
    /// as many texels in the same run.
    Job(JobBenchArgs),
    /// Adaptive capture planning on simulated samples: the captures each plan needs to reach the
    /// paper's 69-capture accuracy, the error at equal counts, and the planner's time per pick.
    Plan(PlanBenchArgs),
}

#[derive(Args, Debug)]
pub struct PlanBenchArgs {
    /// The simulated sets' side, texels.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u64).range(4..=512))]
    pub size: u64,
    /// Candidates: every (light, view) pair of an equal-area sampling of this many faces.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(2..=400))]
    pub faces: u64,
    /// Captures of each adaptive run, the seed included.
    #[arg(long, default_value_t = 69, value_parser = clap::value_parser!(u64).range(7..=400))]
    pub budget: u64,
    /// Representative texels the planner clusters the fit into.
    #[arg(long, default_value_t = tson_engine::planning::DEFAULT_REPRESENTATIVES as u64,
          value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub representatives: u64,
    /// The side of the set the planner's time per pick is measured on.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(8..=4096))]
    pub timing_size: u64,
    /// Noise scale of the simulated camera (as `tson simulate --noise`).
    #[arg(long, default_value_t = 0.01)]
    pub noise: f64,
    /// What each adaptive pick maximizes (as `tson plan next --criterion`).
    #[arg(long, value_enum, default_value = "a")]
    pub criterion: super::plan::CriterionArg,
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the error against captures to this PNG (an SVG beside it).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct JobBenchArgs {
    /// The capture set's side, texels (69 captures of SIZE × SIZE).
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(8..=8192))]
    pub size: u64,
    /// Timed rounds (after one untimed round).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub repeats: u64,
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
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
    #[arg(long, default_value_t = tson_engine::fit::DEFAULT_MAX_ITERATIONS)]
    pub max_iterations: u32,
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Multiplicative noise on the simulated values, relative standard deviation (`tson bench`
    /// uses 0.01).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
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
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: BenchArgs, verbose: bool) -> CliResult {
    if let Some(BenchWhat::Plan(a)) = args.what {
        return plan(a);
    }
    let ctx = GpuContext::new()?;
    if verbose {
        eprintln!("tson: adapter: {}", ctx.describe());
    }
    match args.what {
        Some(BenchWhat::Grid(a)) => grid(&ctx, a),
        Some(BenchWhat::Fit(a)) => fit(&ctx, a),
        Some(BenchWhat::Job(a)) => job(&ctx, a),
        Some(BenchWhat::Plan(_)) => unreachable!("run without a GPU above"),
        None => suite(&ctx, &args),
    }
}

fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> CliResult {
    let text = serde_json::to_string_pretty(value).expect("a report serializes") + "\n";
    std::fs::write(path, text).map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))
}

fn grid(ctx: &GpuContext, args: GridBenchArgs) -> CliResult {
    let b = bench::grid::run(ctx, args.values, args.repeats)?;
    println!("grid evaluation, TSON σ = 0.3524 k = 0.0268, {} values per run, {} timed runs each", b.values, b.repeats);
    println!("adapter: {}", b.adapter);
    println!("{:<28} {:>12} {:>22}", "path", "M evals/s", "seconds: median [min, max]");
    let rate = |s: &Spread| b.values as f64 / s.median / 1e6;
    for (name, s) in [
        ("gpu (f32, incl. readback)".to_string(), &b.gpu),
        ("cpu f64, 1 thread".to_string(), &b.cpu_one_thread),
        (format!("cpu f64, {} threads", b.threads), &b.cpu_all_cores),
    ] {
        println!("{name:<28} {:>12.2} {:>10.4} [{:.4}, {:.4}]", rate(s), s.median, s.min, s.max);
    }
    let r = |x: &bench::Ratio| format!("{:.2}× [{:.2}, {:.2}]", x.median, x.min, x.max);
    println!("gpu / cpu all cores: {}", r(&b.gpu_over_cpu_all_cores));
    println!("gpu / cpu 1 thread:  {}", r(&b.gpu_over_cpu_one_thread));
    println!("cpu all cores / 1 thread: {:.2}×", b.cpu_all_cores_over_one_thread.median);
    println!("gpu f32 vs cpu f64: max relative difference {:.2e}", b.max_relative_difference);
    if let Some(path) = args.json {
        write_json(&path, &b)?;
    }
    Ok(())
}

fn this_binary() -> Result<PathBuf, CliError> {
    std::env::current_exe().map_err(|e| CliError::Failure(format!("cannot find the tson binary to run: {e}")))
}

fn job(ctx: &GpuContext, args: JobBenchArgs) -> CliResult {
    let options = JobOptions { exe: this_binary()?, size: args.size as usize, repeats: args.repeats as usize };
    let b = bench::job::run(ctx, &options, &|part| eprintln!("tson bench job: {part}"))?;
    println!("adapter: {}", ctx.describe());
    print!("{}", b.markdown());
    if let Some(path) = args.json {
        write_json(&path, &b)?;
    }
    Ok(())
}

fn plan(args: PlanBenchArgs) -> CliResult {
    if !(0.0..=1.0).contains(&args.noise) {
        return Err(CliError::input(format!("--noise: must lie in [0, 1], got {}", args.noise)));
    }
    let options = PlanBenchOptions {
        size: args.size as usize,
        noise: args.noise,
        faces: args.faces as usize,
        representatives: args.representatives as usize,
        budget: args.budget as usize,
        timing_size: args.timing_size as usize,
        criterion: args.criterion.into(),
        ..Default::default()
    };
    let b = bench::plan::run(&options, &|part| eprintln!("tson bench plan: {part}"))?;
    let plot = match &args.plot {
        Some(path) => Some(save_plot(path, &figures::plan::ErrorPlot { bench: &b })?),
        None => None,
    };
    print!("{}", b.markdown(plot.as_deref()));
    if let Some(path) = args.json {
        write_json(&path, &b)?;
    }
    Ok(())
}

/// Draws `figure` to the PNG `path` (an SVG beside it), making its folder; returns the path.
fn save_plot(path: &std::path::Path, figure: &impl figures::Figure) -> CliResult<String> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| CliError::Failure(format!("{}: {e}", dir.display())))?;
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("plan").to_string();
    figures::save(figure, &dir, &stem)?;
    Ok(path.display().to_string())
}

fn fit(ctx: &GpuContext, args: FitBenchArgs) -> CliResult {
    let options = FitBenchOptions {
        texels: args.texels,
        cpu_texels: args.cpu_texels,
        repeats: args.repeats,
        scipy_texels: args.scipy_texels,
        python: args.python.clone(),
        max_iterations: args.max_iterations,
        noise: args.noise,
    };
    let b = bench::fit::run(ctx, &options)?;
    let noise = if b.noise > 0.0 { format!("{} % noise", 100.0 * b.noise) } else { "noise-free".into() };
    println!("per-texel TSON fits, scaled form, the paper's 69 captures, {noise}; best start refined");
    println!("adapter: {}", b.adapter);
    println!(
        "{:<34} {:>12} {:>24} {:>22} {:>22}",
        "path", "fits/s", "seconds: median [min,max]", "|Δσ| median / max", "|Δk| median / max"
    );
    for s in &b.solvers {
        let name = format!("{:?}", s.solver).to_lowercase();
        for (label, p) in [
            (format!("gpu {name} ({} texels)", s.gpu.texels), &s.gpu),
            (format!("cpu f64 {name}, {} threads", b.threads), &s.cpu),
        ] {
            let e = &p.errors;
            println!(
                "{label:<34} {:>12.0} {:>10.3} [{:.3}, {:.3}] {:>10.1e} / {:.1e} {:>10.1e} / {:.1e}",
                p.fits_per_s,
                p.spread.median,
                p.spread.min,
                p.spread.max,
                e.sigma_median,
                e.sigma_max,
                e.k_median,
                e.k_max
            );
        }
        println!(
            "  gpu / cpu: {:.1}×; kernel compile at first use {:.2} s; observations/s on the GPU {:.3e}; GPU iterations mean {:.1}, max {}",
            s.gpu.fits_per_s / s.cpu.fits_per_s,
            s.compile_s,
            s.gpu.fits_per_s * b.observations as f64,
            s.gpu_mean_iterations,
            s.gpu_max_iterations
        );
    }
    match &b.scipy {
        Ok(s) => {
            println!(
                "scipy least_squares, 6 starts ({} texels): {:.1} fits/s, max |Δσ| {:.1e}",
                s.texels, s.fits_per_s, s.sigma_err_max
            );
            if let Some(plain) = b.solvers.iter().find(|s| s.solver == tson_engine::fit::Solver::Plain) {
                println!("  gpu plain / scipy: {:.0}× per fit", plain.gpu.fits_per_s / s.fits_per_s);
            }
        }
        Err(why) => println!("scipy: not timed ({why})"),
    }
    println!("gpu plain, {}: {:.2}×", b.masked.describe(), b.masked.ratio());
    for a in &b.auto {
        println!(
            "gpu {:<16} ({} texels, {}): {:.3} s [{:.3}, {:.3}]; chosen lambert {} on {} tson {}",
            a.case,
            a.texels,
            a.data,
            a.spread.median,
            a.spread.min,
            a.spread.max,
            a.chosen_lambert,
            a.chosen_on,
            a.chosen_tson
        );
    }
    if let Some(path) = args.json {
        write_json(&path, &b)?;
    }
    Ok(())
}

fn suite(ctx: &GpuContext, args: &BenchArgs) -> CliResult {
    println!(
        "tson bench{}: adapter {}, {} CPU threads",
        if args.quick { " --quick" } else { "" },
        ctx.describe(),
        rayon::current_num_threads()
    );
    let options = SuiteOptions { quick: args.quick, python: args.python.clone(), exe: Some(this_binary()?) };
    let s = bench::suite::run(ctx, &options, &|part| println!("  measured {part}"))?;
    println!(
        "{:<34} {:>12} {:>22} {:>14} {:>20} {:>12}",
        "path", "fits/s", "s [min, max]", "obs evals/s", "err vs truth (p50/p95)", "vs f64"
    );
    for r in &s.paths {
        println!(
            "{:<34} {:>12.0} {:>8.3} [{:.3}, {:.3}] {:>14.3e} {:>9.1e} / {:.1e} {:>12.1e}",
            r.path,
            r.fits_per_s,
            r.median_s,
            r.min_s,
            r.max_s,
            r.observation_evals_per_s,
            r.error_median,
            r.error_p95,
            r.max_sigma_vs_f64
        );
    }
    match &s.scipy {
        Ok(p) => println!(
            "{:<34} {:>12.1} {:>51.1e} / {:.1e}",
            "SciPy least_squares, 6 starts", p.fits_per_s, p.error_median, p.error_p95
        ),
        Err(why) => println!("SciPy: not timed ({why})"),
    }
    println!(
        "CUReT: {} samples, GPU vs CPU max |Δσ| {:.1e}, same status {}",
        s.curet.samples, s.curet.max_sigma_gpu_vs_cpu, s.curet.same_status
    );
    let k = &s.peak;
    println!(
        "peak: {:.2} GFLOP/s, {:.2} Gexp/s; the fit kernel alone ({:.4} s) at {:.0} % of the bound of what it executes ({:.0} % counting useful work only); the work that doubling the observations adds at {:.0} % of its bound",
        k.flops_per_s / 1e9, k.exps_per_s / 1e9, k.kernel_s, 100.0 * k.share, 100.0 * k.useful_share, 100.0 * k.added_work_share
    );
    println!(
        "grid: GPU / CPU all cores {:.2}× [{:.2}, {:.2}]",
        s.grid.gpu_over_cpu.median, s.grid.gpu_over_cpu.min, s.grid.gpu_over_cpu.max
    );
    for h in &s.hard_cases {
        println!(
            "  {:<30} cpu {:<15} gpu {:<15} {}",
            h.case,
            h.cpu,
            h.gpu,
            if h.non_finite { "NON-FINITE" } else { "finite" }
        );
    }
    println!("peak memory {:.2} GB; {:.0} s", s.peak_rss_bytes as f64 / 1e9, s.seconds);
    let plot = match &args.plot {
        Some(path) => {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            std::fs::create_dir_all(&dir).map_err(|e| CliError::Failure(format!("{}: {e}", dir.display())))?;
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("speed-error").to_string();
            figures::save(&SweepPlot { points: &s.speed_vs_error }, &dir, &stem)?;
            Some(path.display().to_string())
        }
        None => None,
    };
    if let Some(path) = &args.markdown {
        // The sections other benchmarks generated (benchmarks/*.py) stay on the page.
        let old = std::fs::read_to_string(path).unwrap_or_default();
        let page = tson_engine::bench::page::with_generated_sections(&s.markdown(plot.as_deref()), &old);
        tson_engine::files::write_atomic(path, page)?;
    }
    if let Some(path) = &args.json {
        write_json(path, &s)?;
    }
    if s.hard_cases.iter().any(|h| h.non_finite) {
        return Err(CliError::Failure("a hard case gave a non-finite output".into()));
    }
    Ok(())
}
