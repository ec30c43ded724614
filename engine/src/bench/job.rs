//! The user's job against the kernel: `tson fit` run as its own process, end to end (start,
//! device, decoding, fit, maps and previews written), on a simulated capture set of `size²`
//! texels × the paper's 69 captures written once to a temporary folder as 16-bit PNG and as
//! float OpenEXR, grey and `--rgb`, timed in rounds beside the batched GPU fit of as many
//! simulated texels in this process (`tson bench fit`'s plain LM at 1 % noise), so that every
//! ratio comes from one run on one machine; the decoding alone, in this process, in the same
//! rounds; and `tson export --to gltf` of the maps in the same rounds, its fitted conversion
//! against `tson fit` on as many texels.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use serde::Serialize;

use rayon::prelude::*;

use super::data::texels;
use super::{Ratio, Spread};
use crate::capture::{decode, CaptureSet};
use crate::export::summary::ExportSummary;
use crate::files::OutputFolder;
use crate::fit::{Design, FitConfig, Form, Refine};
use crate::gpu::fit::{self as gpu_fit, Batch};
use crate::gpu::GpuContext;
use crate::maps::summary::Summary;
use crate::maps::Maps;
use crate::observations::{Bands, Channels, DEFAULT_BAND_MIB};
use crate::simulate::{simulate_into, Preset, SimulateOptions};
use crate::{plan, Error, Result};

#[derive(Clone, Debug)]
pub struct JobOptions {
    /// The tson binary to run (the running one, for `tson bench`).
    pub exe: PathBuf,
    /// The capture set's side, texels.
    pub size: usize,
    pub repeats: usize,
}

/// One `tson fit` command on one input format.
#[derive(Clone, Debug, Serialize)]
pub struct JobRow {
    pub input: String,
    pub command: String,
    /// Wall time of the process.
    pub wall: Spread,
    /// `wall` over the in-process GPU fit of as many texels, with its range.
    pub over_kernel: Ratio,
    /// The median run's summary: seconds loading (device, decoding, kernel compiled beside it),
    /// fitting and writing.
    pub load_s: f64,
    pub fit_s: f64,
    pub write_s: f64,
    pub decoded_mb_per_s: f64,
    /// The largest peak resident memory of the runs (their summaries'), bytes.
    pub peak_rss_bytes: u64,
}

/// The decoding of one input alone, in the bench's process, in the same rounds: every image read
/// by its decoder on all cores (`capture::decode::read`: for PNG the inflation and unfiltering,
/// into 16-bit values), and decoded by `tson fit`'s load into its bands (the decoder, then the
/// values' meanings, masks and band layout), as the luminance (`tson fit`) and as the three
/// channels (`--rgb`, through the scratch file where they exceed one band of the default
/// `--band-mib`), without the kernel's compilation beside it.
#[derive(Clone, Debug, Serialize)]
pub struct DecodeRow {
    pub input: String,
    /// Bytes of raw pixel data the set decodes to (`Bands::decoded_bytes`).
    pub raw_bytes: u64,
    pub decoder: Spread,
    pub luminance: Spread,
    pub channels: Spread,
}

impl DecodeRow {
    /// MB/s of raw pixel data at the median time of `of`.
    pub fn mb_per_s(&self, of: &Spread) -> f64 {
        self.raw_bytes as f64 / 1e6 / of.median.max(1e-9)
    }
}

/// `tson export MAPS --to gltf` of the maps of one of the runs, timed in the same rounds: the
/// fitted conversion of every texel (docs/export.md#the-fitted-targets) against `tson fit` on
/// the same texels.
#[derive(Clone, Debug, Serialize)]
pub struct ExportRow {
    /// `--backend`: where the roughness is searched.
    pub backend: String,
    /// Wall time of the process.
    pub wall: Spread,
    /// The conversion's own time (export.json's `fit_s`).
    pub conversion: Spread,
    /// `conversion` over the wall time of `tson fit` (grey, 16-bit PNG) in the same rounds.
    pub conversion_over_fit: Ratio,
    /// Bytes the export wrote.
    pub bytes: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct JobBench {
    pub size: usize,
    pub captures: usize,
    /// The share of texels with at least one masked (saturated) capture.
    pub masked_share: f64,
    /// Bytes of the images of each input, as they lie on disk.
    pub input_bytes: Vec<(String, u64)>,
    /// The batched GPU fit of `size²` simulated texels (plain LM, 1 % noise, warm).
    pub kernel: Spread,
    pub rows: Vec<JobRow>,
    pub decode: Vec<DecodeRow>,
    /// `--backend gpu`, then `--backend cpu`.
    pub export: Vec<ExportRow>,
}

/// A temporary folder removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `exe args…`, returning its wall time; a failure is an error with the command's standard
/// error.
fn timed_process(exe: &Path, args: &[&str]) -> Result<f64> {
    let started = Instant::now();
    let output = Command::new(exe)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .output()
        .map_err(|e| Error::io(exe, e))?;
    let wall = started.elapsed().as_secs_f64();
    if !output.status.success() {
        let why = String::from_utf8_lossy(&output.stderr);
        return Err(Error::invalid(format!("{} {}", exe.display(), args.join(" ")), format!("failed: {why}")));
    }
    Ok(wall)
}

/// Bytes of the files in `dir` whose extension is `extension` (any, for None).
fn folder_bytes(dir: &Path, extension: Option<&str>) -> u64 {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .filter(|e| extension.is_none_or(|want| e.path().extension().is_some_and(|x| x == want)))
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

/// Runs the whole-job benchmark; `progress` hears a line as each part is done.
pub fn run(ctx: &GpuContext, o: &JobOptions, progress: &dyn Fn(&str)) -> Result<JobBench> {
    let base = std::env::temp_dir().join(format!("tson-bench-job-{}", std::process::id()));
    std::fs::create_dir_all(&base).map_err(|e| Error::io(&base, e))?;
    let scratch = Scratch(base);
    let inputs = [("16-bit PNG", 16u8, "png"), ("float OpenEXR", 32, "exr")];
    let mut input_bytes = Vec::new();
    for (name, bits, extension) in inputs {
        let dir = scratch.0.join(extension);
        let options = SimulateOptions {
            preset: Preset::Mixed,
            size: o.size,
            views: plan::paper69_degrees(),
            noise: 0.01,
            seed: 1,
            bits,
            unrectified: false,
            near_field: Default::default(),
            unsaturated: false,
            camera: Default::default(),
        };
        simulate_into(OutputFolder { target: &dir, kind: "captures", inputs: &[], force: false }, &options)?;
        input_bytes.push((name.to_string(), folder_bytes(&dir, Some(extension))));
    }
    progress("the capture sets written");

    // The kernel on as many simulated texels, in this process.
    let n = o.size * o.size;
    let data = texels(Design::new(&plan::paper69(), Form::Scaled, false), n, 7, 0.01);
    let m = data.design.len();
    let config = FitConfig { solver: gpu_fit::DEFAULT_SOLVER, refine: Refine::BestStart, ..Default::default() };
    let by_observation = gpu_fit::observation_major(&data.values, m);
    let batch = Batch { n_fits: n, values: &by_observation, weights: None };
    let kernel_once = || -> Result<f64> {
        let t = Instant::now();
        gpu_fit::fit_batch(ctx, &data.design, batch, &config)?;
        Ok(t.elapsed().as_secs_f64())
    };

    let commands: Vec<(&str, &str, bool)> =
        inputs.iter().flat_map(|&(name, _, ext)| [(name, ext, false), (name, ext, true)]).collect();
    let out = scratch.0.join("maps");
    let run_fit = |ext: &str, rgb: bool| -> Result<f64> {
        let dir = scratch.0.join(ext);
        let mut args = vec!["fit", dir.to_str().expect("a temporary path"), "--out", out.to_str().expect("same")];
        if rgb {
            args.push("--rgb");
        }
        let _ = std::fs::remove_dir_all(&out);
        timed_process(&o.exe, &args)
    };
    let exported = scratch.0.join("export");
    const EXPORT_BACKENDS: [&str; 2] = ["gpu", "cpu"];
    let run_export = |backend: &str| -> Result<(f64, f64)> {
        let _ = std::fs::remove_dir_all(&exported);
        let args = ["export", out.to_str().expect("a temporary path"), "--to", "gltf", "--backend", backend, "--out"];
        let wall = timed_process(&o.exe, &[&args[..], &[exported.to_str().expect("same")]].concat())?;
        Ok((wall, ExportSummary::read(&exported)?.fit_s))
    };
    let sets: Vec<CaptureSet> =
        inputs.iter().map(|&(_, _, ext)| CaptureSet::open(&scratch.0.join(ext))).collect::<Result<_>>()?;
    let band_bytes = (DEFAULT_BAND_MIB as usize) << 20;
    // Each input's decoder alone, then its load as the luminance and as the channels.
    let decode_once = |set: &CaptureSet| -> Result<([f64; 3], u64)> {
        let t = Instant::now();
        set.manifest
            .images
            .par_iter()
            .try_for_each(|im| decode::read(&set.dir.join(&im.file), &|_| f64::INFINITY).map(drop))?;
        let decoder = t.elapsed().as_secs_f64();
        let mut raw_bytes = 0;
        let mut load = |keep| -> Result<f64> {
            let t = Instant::now();
            raw_bytes = Bands::load_channels(set, keep, band_bytes, &|_| {})?.decoded_bytes;
            Ok(t.elapsed().as_secs_f64())
        };
        Ok(([decoder, load(Channels::Luminance)?, load(Channels::AsStored)?], raw_bytes))
    };
    // One untimed round, then the rounds, each command once a round beside the kernel.
    kernel_once()?;
    for &(_, ext, rgb) in &commands {
        run_fit(ext, rgb)?;
    }
    for backend in EXPORT_BACKENDS {
        run_export(backend)?;
    }
    for set in &sets {
        decode_once(set)?;
    }
    let mut decode_times = vec![[(); 3].map(|_| Vec::new()); sets.len()];
    let mut raw_bytes = vec![0u64; sets.len()];
    let (mut export_walls, mut conversions) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    let mut kernel = Vec::new();
    let mut walls = vec![Vec::new(); commands.len()];
    let mut summaries: Vec<Vec<Summary>> = vec![Vec::new(); commands.len()];
    let mut peaks = vec![0u64; commands.len()];
    let mut masked_share = 0.0;
    for round in 0..o.repeats.max(1) {
        kernel.push(kernel_once()?);
        for (c, &(_, ext, rgb)) in commands.iter().enumerate() {
            walls[c].push(run_fit(ext, rgb)?);
            let summary = Summary::read(&out)?;
            peaks[c] = peaks[c].max(summary.peak_memory_bytes);
            summaries[c].push(summary);
            if round == 0 && c == 0 {
                let maps = Maps::read_exr(&out.join(crate::maps::MAPS_FILE))?;
                let n_valid = maps.get("n_valid").unwrap_or(&[]);
                masked_share = n_valid.iter().filter(|&&v| (v as usize) < m).count() as f64 / n as f64;
            }
        }
        for (s, set) in sets.iter().enumerate() {
            let (times, bytes) = decode_once(set)?;
            for (spread, t) in decode_times[s].iter_mut().zip(times) {
                spread.push(t);
            }
            raw_bytes[s] = bytes;
        }
        // The maps of the round's last command, converted on each backend.
        for (b, backend) in EXPORT_BACKENDS.into_iter().enumerate() {
            let (wall, conversion) = run_export(backend)?;
            export_walls[b].push(wall);
            conversions[b].push(conversion);
        }
        progress(&format!("round {} of {}", round + 1, o.repeats.max(1)));
    }
    let kernel = Spread::of(kernel);
    let rows = commands
        .iter()
        .enumerate()
        .map(|(c, &(input, _, rgb))| {
            let wall = Spread::of(walls[c].clone());
            // The summary of the run whose wall time is nearest the median.
            let nearest = (0..walls[c].len())
                .min_by(|&a, &b| (walls[c][a] - wall.median).abs().total_cmp(&(walls[c][b] - wall.median).abs()))
                .expect("a round ran");
            let s = &summaries[c][nearest];
            JobRow {
                input: input.to_string(),
                command: if rgb { "tson fit --rgb".into() } else { "tson fit".into() },
                over_kernel: kernel.ratio_of(&wall),
                wall,
                load_s: s.timings_s.load,
                fit_s: s.timings_s.fit,
                write_s: s.timings_s.write,
                decoded_mb_per_s: s.throughput.decoded_mb_per_s,
                peak_rss_bytes: peaks[c],
            }
        })
        .collect::<Vec<JobRow>>();
    let decode = inputs
        .iter()
        .zip(decode_times)
        .zip(raw_bytes)
        .map(|((&(input, _, _), [decoder, luminance, channels]), raw_bytes)| DecodeRow {
            input: input.to_string(),
            raw_bytes,
            decoder: Spread::of(decoder),
            luminance: Spread::of(luminance),
            channels: Spread::of(channels),
        })
        .collect();
    let bytes = folder_bytes(&exported, None);
    let export = EXPORT_BACKENDS
        .into_iter()
        .zip(export_walls.into_iter().zip(conversions))
        .map(|(backend, (walls, conversions))| {
            let conversion = Spread::of(conversions);
            ExportRow {
                backend: backend.to_string(),
                wall: Spread::of(walls),
                conversion_over_fit: rows[0].wall.ratio_of(&conversion),
                conversion,
                bytes,
            }
        })
        .collect();
    Ok(JobBench { size: o.size, captures: m, masked_share, input_bytes, kernel, rows, decode, export })
}

impl JobBench {
    /// The table of BENCHMARKS.md.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let mut md = String::new();
        let bytes = |name: &str| self.input_bytes.iter().find(|(n, _)| n == name).map_or(0, |(_, b)| *b);
        let _ = writeln!(
            md,
            "A simulated `mixed` capture set of {0}×{0} texels × {1} captures ({2:.1} % of the texels with a saturated \
             capture, masked), written once as 16-bit PNG ({3:.0} MB) and as float OpenEXR ({4:.0} MB); each `tson fit` \
             run as its own process, end to end, in rounds beside the batched GPU fit of as many simulated texels in the \
             bench's process (plain LM, 1 % noise, warm): **{5:.3} s** [{6:.3}, {7:.3}]. Load, fit and write: the median \
             run's summary.json (load includes opening the device and compiling the kernels beside the decoding).\n\n\
             | input | command | wall, s [min, max] | × the kernel [range] | load | fit | write | decoded MB/s | peak memory |\n\
             |---|---|---|---|---|---|---|---|---|",
            self.size,
            self.captures,
            100.0 * self.masked_share,
            bytes("16-bit PNG") as f64 / 1e6,
            bytes("float OpenEXR") as f64 / 1e6,
            self.kernel.median,
            self.kernel.min,
            self.kernel.max
        );
        for r in &self.rows {
            let _ = writeln!(
                md,
                "| {} | `{}` | {:.2} [{:.2}, {:.2}] | **{:.2}×** [{:.2}, {:.2}] | {:.2} | {:.2} | {:.2} | {:.0} | {:.2} GB |",
                r.input,
                r.command,
                r.wall.median,
                r.wall.min,
                r.wall.max,
                r.over_kernel.median,
                r.over_kernel.min,
                r.over_kernel.max,
                r.load_s,
                r.fit_s,
                r.write_s,
                r.decoded_mb_per_s,
                r.peak_rss_bytes as f64 / 1e9
            );
        }
        let _ = writeln!(
            md,
            "\nThe decoding alone, in the bench's process, in the same rounds (no kernel compiling beside it): every \
             image read by its decoder on all cores (for PNG the inflation and unfiltering, into 16-bit values), and \
             `tson fit`'s load into its bands (the decoder, then the values' meanings, masks and band layout) as the \
             luminance (`tson fit`) and as the three channels (`--rgb`: through a scratch file where they exceed one \
             {DEFAULT_BAND_MIB} MiB band). MB/s of raw pixel data at the median time, seconds median [min, max].\n\n\
             | input | raw pixel data | decoder alone | load, luminance | load, three channels |\n|---|---|---|---|---|"
        );
        for d in &self.decode {
            let cell =
                |s: &Spread| format!("**{:.0} MB/s**: {:.2} s [{:.2}, {:.2}]", d.mb_per_s(s), s.median, s.min, s.max);
            let _ = writeln!(
                md,
                "| {} | {:.0} MB | {} | {} | {} |",
                d.input,
                d.raw_bytes as f64 / 1e6,
                cell(&d.decoder),
                cell(&d.luminance),
                cell(&d.channels)
            );
        }
        let _ = writeln!(
            md,
            "\n`tson export MAPS --to gltf` of the {0}×{0} maps of the last command, in the same rounds, with the \
             roughness searched on each backend (`--backend`); the conversion is the fit of every texel, against \
             `{1}`'s wall time on the {2}.\n\n\
             | `--backend` | wall, s [min, max] | conversion, s [min, max] | × `{1}` [range] | written |\n\
             |---|---|---|---|---|",
            self.size, self.rows[0].command, self.rows[0].input
        );
        for e in &self.export {
            let _ = writeln!(
                md,
                "| {} | {:.2} [{:.2}, {:.2}] | {:.2} [{:.2}, {:.2}] | **{:.2}×** [{:.2}, {:.2}] | {:.1} MB |",
                e.backend,
                e.wall.median,
                e.wall.min,
                e.wall.max,
                e.conversion.median,
                e.conversion.min,
                e.conversion.max,
                e.conversion_over_fit.median,
                e.conversion_over_fit.min,
                e.conversion_over_fit.max,
                e.bytes as f64 / 1e6
            );
        }
        md
    }
}
