//! `tson captures`: making and checking capture sets (one subcommand per file beside this one).

use clap::{Args, Subcommand};

use crate::error::CliResult;

/// Make, check or convert a capture set: a folder of photographs and its captures.json.
#[derive(Args, Debug)]
pub struct CapturesArgs {
    #[command(subcommand)]
    pub command: CapturesCommand,
}

#[derive(Subcommand, Debug)]
pub enum CapturesCommand {
    Init(super::captures_init::InitArgs),
    Check(super::captures_check::CheckArgs),
    Convert(super::captures_convert::ConvertArgs),
}

pub fn run(args: CapturesArgs, verbose: bool) -> CliResult {
    match args.command {
        CapturesCommand::Init(a) => super::captures_init::run(a, verbose),
        CapturesCommand::Check(a) => super::captures_check::run(a, verbose),
        CapturesCommand::Convert(a) => super::captures_convert::run(a, verbose),
    }
}
