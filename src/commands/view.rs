//! `tson view`: serves the WebGPU viewer for a fit's maps (and its capture set) on loopback.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::Args;
use tson_engine::maps::summary::{CapturesFound, Summary};
use tson_viewer::{serve, Config};

use crate::error::{CliError, CliResult};

/// Serve the viewer for MAPS (a `tson fit` folder): the page relights the sample on WebGPU with
/// the engine's WGSL, beside the captures (--captures, default: the capture set the fit names).
/// Prints the URL; Ctrl-C stops it.
#[derive(Args, Debug)]
pub struct ViewArgs {
    pub maps: PathBuf,
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// 0 picks a free port.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// The address to listen on (loopback unless you say otherwise; requests must still name a
    /// loopback host).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
}

pub fn run(args: ViewArgs, _verbose: bool) -> CliResult {
    if !args.maps.join("maps.exr").is_file() {
        return Err(CliError::input(format!(
            "{}: no maps.exr (a `tson fit --out` folder is expected)",
            args.maps.display()
        )));
    }
    let captures = match &args.captures {
        Some(dir) => Some(dir.clone()),
        None => fitted_captures(&args.maps),
    };
    let config = Config { maps: args.maps.clone(), captures, bind: args.bind, port: args.port };
    let open = args.open;
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    runtime
        .block_on(serve(
            config,
            move |addr| {
                let url = format!("http://{addr}/");
                println!("tson viewer at {url} (Ctrl-C to stop)");
                use std::io::Write;
                let _ = std::io::stdout().flush();
                if open {
                    let _ = std::process::Command::new("xdg-open").arg(&url).spawn();
                }
            },
            async {
                let _ = tokio::signal::ctrl_c().await;
            },
        ))
        .map_err(CliError::input)
}

/// The capture set the maps' summary names, or None with a warning saying why there is none.
fn fitted_captures(maps: &std::path::Path) -> Option<PathBuf> {
    let summary = match Summary::read(maps) {
        Ok(summary) => summary,
        Err(e) => {
            eprintln!("tson: warning: {e}; showing the maps without their captures");
            return None;
        }
    };
    match summary.open_captures(maps) {
        Ok(CapturesFound::Found(_)) => Some(summary.captures_dir(maps)),
        Ok(CapturesFound::Missing(why)) => {
            eprintln!("tson: warning: {why}; showing the maps without their captures (--captures names them)");
            None
        }
        Err(e) => {
            eprintln!("tson: warning: {e}; showing the maps without their captures");
            None
        }
    }
}
