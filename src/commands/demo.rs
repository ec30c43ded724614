//! `tson demo`: the main job with no files needed — simulate a built-in sample, fit it, write the
//! maps and say where they are.

use std::path::PathBuf;

use clap::Args;

use super::fit_maps::{self, FitArgs};
use super::fit_points::FitModelArg;
use super::simulate::{self, PresetArg, SimulateArgs};
use crate::backend::BackendArg;
use crate::error::CliResult;

/// Simulate a sample (brick beside a glazed tile, the paper's 69 captures), fit it on the GPU (or
/// the CPU with --backend cpu), and write the maps and their summary.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where the capture set and the maps go.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Texels per side.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
}

pub fn run(args: DemoArgs, verbose: bool) -> CliResult {
    let captures = args.out.join("captures");
    let maps = args.out.join("maps");
    std::fs::create_dir_all(&args.out)
        .map_err(|e| crate::error::CliError::Failure(format!("{}: {e}", args.out.display())))?;
    println!("1. simulating a {0}×{0} sample, brick on the left and a glazed tile on the right, under the paper's 69 captures", args.size);
    simulate::run(
        SimulateArgs {
            preset: PresetArg::Mixed,
            size: args.size,
            views: "paper69".into(),
            noise: 0.01,
            seed: 1,
            bits: 16,
            unrectified: false,
            camera_distance: None,
            light_distance: None,
            unsaturated: false,
            out: captures.clone(),
        },
        verbose,
    )?;
    println!("2. fitting TSON (σ and the specular weight shared, albedo per channel) to every texel");
    fit_maps::run(
        FitArgs {
            dir: captures.clone(),
            out: maps.clone(),
            model: FitModelArg::Tson,
            backend: args.backend,
            rgb: true,
            band_mib: 512,
        },
        verbose,
    )?;
    let report = args.out.join("report");
    println!("3. drawing the paper's figures for the fit (in-plane plots, hemisphere graphs, histograms, PCA)");
    super::report::run(
        super::report::ReportArgs {
            inputs: vec![maps.clone()],
            out: report.clone(),
            backend: args.backend,
            window: 64,
            subsample: 32,
        },
        verbose,
    )?;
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
