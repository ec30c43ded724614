//! `tson captures convert`: a capture set rewritten once as OpenEXR, read by rows thereafter.

use std::path::PathBuf;

use clap::Args;
use tson_engine::capture::convert::convert_to_openexr;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;

use crate::error::CliResult;

/// Write a capture set as float OpenEXR (uncompressed scanlines), the same values and levels: a band of
/// texel rows of the converted set is read alone (a distributed fit's band task decodes only its
/// rows of each rectified image, where a PNG, TIFF, JPEG or RAW image must be decoded whole by every
/// band). Its maps are those of the original set.
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Capture-set folder (captures.json and its files); only read.
    pub dir: PathBuf,
    /// The converted set's folder (written whole or not at all).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out even if tson did not write it (the input set is never replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: ConvertArgs, _verbose: bool) -> CliResult {
    let set = CaptureSet::open(&args.dir)?;
    let inputs = [args.dir.as_path()];
    let out = OutputFolder { target: &args.out, kind: "captures", inputs: &inputs, force: args.force };
    let done = convert_to_openexr(&set, out)?;
    println!(
        "wrote {}: {} files as OpenEXR ({:.1} MB decoded, {:.1} MB written)",
        args.out.display(),
        done.files,
        done.decoded_bytes as f64 / 1e6,
        done.written_bytes as f64 / 1e6
    );
    Ok(())
}
