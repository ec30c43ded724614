//! `tson report`: a static HTML page (no network: every figure is a file beside it) with the
//! paper's figures for each input — a fit (`tson fit`'s MAPS folder, with its capture set), a
//! capture set (fitted here), or a points file — and report.json with the data behind them.

use std::path::PathBuf;

use clap::Args;
use tson_engine::analysis::report::ReportOptions;
use tson_engine::backend::OpenBackend;
use tson_engine::files::OutputFolder;

use crate::backend::{self, BackendArg};
use crate::error::CliResult;
use crate::report_page;

/// Write REPORT/index.html with the paper's figures (Fig. 3 in-plane plots, Figs. 4–5 hemisphere
/// density graphs, Figs. 7/9 histograms, the PCA and spectra) for each input: a MAPS folder of
/// `tson fit`, a capture-set folder, or a points CSV (theta_i,phi_i,theta_r,phi_r,value).
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// MAPS folders of `tson fit`, capture-set folders, or points CSV files; only read.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The report folder to write (index.html, report.json, the figures). An existing folder is
    /// replaced only if tson wrote it, and never an input or a folder holding or inside one.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out even if tson did not write it (inputs are still never replaced).
    #[arg(long)]
    pub force: bool,
    /// Where capture sets given directly are fitted.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// The central window of each capture the texture analysis reads, texels (the paper's 64).
    #[arg(long, default_value_t = 64)]
    pub window: usize,
    /// The window box-averaged down to this size, texels, for the histograms and the PCA (the
    /// paper's 32).
    #[arg(long, default_value_t = 32)]
    pub subsample: usize,
}

pub fn run(args: ReportArgs, verbose: bool) -> CliResult {
    let open_backend = || {
        let opened = OpenBackend::open(args.backend.into())?;
        backend::report_adapter(&opened, verbose);
        Ok(opened)
    };
    let options = ReportOptions { window: args.window, subsample: args.subsample, open_backend: &open_backend };
    let out = OutputFolder { target: &args.out, kind: "report", inputs: &[], force: args.force };
    let written = report_page::write(&args.inputs, out, &options)?;
    println!(
        "wrote {}/index.html: {} input(s), {} figures; the data behind them in report.json",
        args.out.display(),
        written.sections,
        written.figures
    );
    Ok(())
}
