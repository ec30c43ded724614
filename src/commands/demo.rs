//! `tson demo`: the main job with no files needed — simulate a built-in sample, fit it, draw its
//! report and say where everything is.

use std::path::PathBuf;

use clap::Args;
use tson_engine::analysis::report::ReportOptions;
use tson_engine::backend::OpenBackend;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, Refine};
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, FolderFit};
use tson_engine::simulate::{simulate_into, Preset, SimulateOptions};
use tson_engine::{capture::CaptureSet, plan};

use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};
use crate::report_page;

/// Simulate a sample (brick beside a glazed tile, the paper's 69 captures), fit it on the GPU (or
/// the CPU with --backend cpu), and write the maps, their summary and the report.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where the capture set, the maps and the report go.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Texels per side.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Where the sample is fitted.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
}

pub fn run(args: DemoArgs, verbose: bool) -> CliResult {
    let captures = args.out.join("captures");
    let maps = args.out.join("maps");
    let options = SimulateOptions {
        preset: Preset::Mixed,
        size: args.size,
        views: plan::paper69_degrees(),
        noise: 0.01,
        seed: 1,
        bits: 16,
        unrectified: false,
        near_field: Default::default(),
        unsaturated: false,
        camera: Default::default(),
    };
    // Everything the demo will write is checked before anything is.
    options.check()?;
    std::fs::create_dir_all(&args.out).map_err(|e| CliError::Failure(format!("{}: {e}", args.out.display())))?;
    println!("1. simulating a {0}×{0} sample, brick on the left and a glazed tile on the right, under the paper's 69 captures", args.size);
    let folder = |target| OutputFolder { target, kind: "", inputs: &[], force: false };
    simulate_into(folder(&captures), &options)?;
    println!("2. fitting TSON (σ and the specular weight shared, albedo per channel) to every texel");
    let opened = backend::open(args.backend, verbose)?;
    let set = CaptureSet::open(&captures)?;
    let started = std::time::Instant::now();
    let config =
        FitConfig { solver: opened.backend().default_solver(), refine: Refine::BestStart, ..Default::default() };
    let request =
        FolderFit { config, rgb: true, model: "tson".into(), previews: true, command_line: std::env::args().collect() };
    let bands = load_for_fit(&set, opened.backend(), &request, 512 << 20, &|_| {})?;
    let inputs = [captures.as_path()];
    let out = OutputFolder { target: &maps, kind: "maps", inputs: &inputs, force: false };
    let summary =
        fit_to_folder(&set, &bands, opened.backend(), &request, out, started.elapsed().as_secs_f64(), &|_| {})?;
    println!(
        "   {} texels in {:.2} s on {}: median σ {:.4} rad, k {:.4}",
        summary.stats.texels,
        summary.timings_s.fit,
        summary.backend,
        summary.stats.median_sigma,
        summary.stats.median_k
    );
    let report = args.out.join("report");
    println!("3. drawing the paper's figures for the fit (in-plane plots, hemisphere graphs, histograms, PCA)");
    // The report's only input is the maps folder, which needs no backend of its own.
    let open_backend = || OpenBackend::open(args.backend.into());
    let options = ReportOptions { window: 64, subsample: 32, open_backend: &open_backend };
    report_page::write(std::slice::from_ref(&maps), folder(&report), &options)?;
    println!("4. done. Look at:");
    println!("   {}/index.html     the report (any browser, no network needed)", report.display());
    println!("   tson view {}     relights the sample in the browser (WebGPU), beside the captures", maps.display());
    println!(
        "   {}/maps.exr      σ, k, albedo.R/G/B, specular, rms, status, … (any EXR viewer, or Python: OpenEXR/imageio)",
        maps.display()
    );
    println!("   {}/summary.json  timings, adapter, counts per status and model, medians", maps.display());
    println!(
        "   {}/truth.exr  what the fit should find; {}/captures.json the capture set",
        captures.display(),
        captures.display()
    );
    println!("   Brick (Fig. 3): σ ≈ 0.35, k ≈ 0.03; smooth tile: σ ≈ 0.11, k ≈ 0.31.");
    Ok(())
}
