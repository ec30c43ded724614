//! `tson report`: a static HTML page (no network: every figure is a file beside it) with the
//! paper's figures for each input — a fit (`tson fit`'s MAPS folder, with its capture set), a
//! capture set (fitted here), or a points file — and report.json with the data behind them.

use std::path::PathBuf;

use clap::Args;
use tson_engine::analysis::report::ReportOptions;
use tson_engine::backend::OpenBackend;

use crate::backend::{self, BackendArg};
use crate::error::CliResult;
use crate::report_page;

/// Write REPORT/index.html with the paper's figures (Fig. 3 in-plane plots, Figs. 4–5 hemisphere
/// density graphs, Figs. 7/9 histograms, the PCA and spectra) for each input: a MAPS folder of
/// `tson fit`, a capture-set folder, or a points CSV (theta_i,phi_i,theta_r,phi_r,value).
#[derive(Args, Debug)]
pub struct ReportArgs {
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    /// Where capture sets given directly are fitted.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    #[arg(long, default_value_t = 64)]
    pub window: usize,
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
    let written = report_page::write(&args.inputs, &args.out, &options)?;
    println!(
        "wrote {}/index.html: {} input(s), {} figures; the data behind them in report.json",
        args.out.display(),
        written.sections,
        written.figures
    );
    Ok(())
}
