//! `tson texture`: the texture analysis of the paper's §5–6 for a capture set — gray-level
//! histograms, the PCA of image sets of type I and II, autocorrelation and power spectrum — as
//! JSON, and with `--out` as figures.

use std::path::PathBuf;

use clap::Args;
use tson_engine::analysis::texture;
use tson_engine::capture::CaptureSet;

use crate::error::{CliError, CliResult};
use crate::figures::texture::draw_figures;
use tson_engine::files::{OutputFolder, StagedDir};

/// Texture analysis of a capture set: prints JSON (histograms, PCA eigenvalues and shares per set,
/// spectra, the texture-element size); `--out DIR` also draws the figures (PNG and SVG).
#[derive(Args, Debug)]
pub struct TextureArgs {
    /// Capture-set folder; only read.
    pub dir: PathBuf,
    /// The central window analysed, texels (the paper's 64).
    #[arg(long, default_value_t = 64)]
    pub window: usize,
    /// The window box-averaged down to this size for histograms and PCA (the paper's 32).
    #[arg(long, default_value_t = 32)]
    pub subsample: usize,
    /// Write the figures and texture.json to this folder (under a temporary name, renamed when
    /// complete). An existing folder is replaced only if tson wrote it, never the capture set.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace --out even if tson did not write it (the capture set is still never replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: TextureArgs, _verbose: bool) -> CliResult {
    let set = CaptureSet::open(&args.dir)?;
    let inputs = [args.dir.as_path()];
    let staged = match &args.out {
        Some(out) => {
            Some(StagedDir::new(OutputFolder { target: out, kind: "texture", inputs: &inputs, force: args.force })?)
        }
        None => None,
    };
    let report = texture::analyze(&set, args.window, args.subsample)?;
    if let (Some(out), Some(staged)) = (&args.out, staged) {
        draw_figures(&report, staged.path(), &set.manifest.sample.name, "")?;
        let path = staged.path().join("texture.json");
        std::fs::write(&path, serde_json::to_string_pretty(&report).expect("json") + "\n")
            .map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
        staged.commit()?;
        eprintln!("wrote the figures and texture.json to {}", out.display());
    }
    println!("{}", serde_json::to_string_pretty(&report).expect("json"));
    Ok(())
}
