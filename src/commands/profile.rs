//! `tson profile`: the surface profile parameters of docs/analyses.md#surface-profile-parameters (the paper's Table 1) for each
//! profile line, and their mean over the files.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;
use tson_engine::analysis::profile::{self, ProfileParameters};

use crate::error::{CliError, CliResult};

/// Rt, Ra, Rmax, Rz (in the unit of the file, the paper's µm) and σ (radians, the standard
/// deviation of the local slope angle) of profile lines: CSV `x,z` or two whitespace-separated
/// columns, x at equal steps.
#[derive(Args, Debug)]
pub struct ProfileArgs {
    /// Profile files (CSV `x,z` or two whitespace-separated columns), one line each.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print JSON: {"lines": [{"file", "Rt", "Ra", "Rmax", "Rz", "sigma"}...], "mean": {...}}.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: ProfileArgs, _verbose: bool) -> CliResult {
    let mut lines: Vec<(String, ProfileParameters)> = Vec::new();
    for file in &args.files {
        let (x, z) = profile::read(file)?;
        let p = profile::parameters(&x, &z).map_err(|e| CliError::input(format!("{}: {e}", file.display())))?;
        lines.push((file.display().to_string(), p));
    }
    let mean = profile::mean(&lines.iter().map(|(_, p)| *p).collect::<Vec<_>>());
    if args.json {
        let entry = |file: Option<&str>, p: &ProfileParameters| {
            let mut v = serde_json::to_value(p).expect("json");
            if let Some(f) = file {
                v["file"] = f.into();
            }
            v
        };
        let out = json!({
            "lines": lines.iter().map(|(f, p)| entry(Some(f), p)).collect::<Vec<_>>(),
            "mean": entry(None, &mean),
        });
        println!("{}", serde_json::to_string_pretty(&out).expect("json"));
        return Ok(());
    }
    println!("{:<40} {:>10} {:>10} {:>10} {:>10} {:>8}", "file", "Rt", "Ra", "Rmax", "Rz", "σ (rad)");
    for (f, p) in lines.iter().map(|(f, p)| (f.as_str(), p)).chain(std::iter::once(("mean", &mean))) {
        println!("{:<40} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>8.4}", f, p.Rt, p.Ra, p.Rmax, p.Rz, p.sigma);
    }
    Ok(())
}
