//! From a capture set's pixels to per-texel maps: every texel fitted at once (GPU batch or CPU
//! threads), band by band (`observations::Bands`), with the capture set's directions shared by all
//! texels or, for near-field sets, each texel's own.
//!
//! Layers: `sigma`, `k`, `albedo` (the diffuse albedo a·(1−k); with colour, `albedo.R/G/B` and
//! the shared `specular` weight, k then a_s/(a_s + Y) of the albedos' luminance Y), `rms`,
//! `status` and `model` (the codes of `fit::Status` and `fit::FitModel`), `sigma_stderr` and
//! `k_stderr` (−1 where undefined: a parameter on a bound, not fitted, or not determined),
//! `n_valid` (captures with every fitted channel valid).
//!
//! `fit_to_folder` refuses a model the set's design cannot determine (`capture::design`) before
//! fitting, and records the fit's warnings (`warnings`) and provenance (`provenance`) with the
//! maps.

use std::time::Instant;

use rayon::prelude::*;

use super::provenance::{captures_sha256, Provenance};
use super::summary::{Summary, Throughput};
use super::{Maps, MapsFolder};
use crate::backend::Backend;
use crate::capture::design::DesignCheck;
use crate::capture::masks::CaptureMasks;
use crate::capture::{CaptureSet, MANIFEST};
use crate::files::OutputFolder;
use crate::fit::rgb::{fit_rgb, luminance_k, RgbFitResult};
use crate::fit::{self, Data, Design, FitConfig, FitResult, Form, ModelChoice};
use crate::gpu::fit::colour::{fit_rgb_batch_masked, fit_rgb_batch_with, RgbBatch};
use crate::gpu::fit::{fit_batch_masked, fit_batch_with, Batch, FitDesigns, Order};
use crate::observations::{Bands, Channels, Pixels};
use crate::Result;

/// The `m` values of one fit from an observation-major array (stride `n`, starting at `at`) with
/// their weights (as given, else 1): 0 (and the value 0) where masked.
fn masked_column(values: &[f32], weights: Option<&[f32]>, at: usize, n: usize, m: usize) -> (Vec<f64>, Vec<f64>) {
    (0..m)
        .map(|j| {
            let v = values[at + j * n];
            if v.is_finite() {
                (f64::from(v), weights.map_or(1.0, |w| f64::from(w[at + j * n])))
            } else {
                (0.0, 0.0)
            }
        })
        .unzip()
}

fn se(v: Option<f64>) -> f32 {
    v.map_or(-1.0, |x| x as f32)
}

/// The layers of a grey fit's maps, in the order `grey_layers` gives a texel's values.
pub const GREY_LAYERS: [&str; 9] =
    ["sigma", "k", "albedo", "rms", "status", "model", "sigma_stderr", "k_stderr", "n_valid"];

/// A texel's values in the grey maps' layers (`GREY_LAYERS`): what the maps keep of its fit.
fn grey_layers(r: &FitResult) -> [f32; GREY_LAYERS.len()] {
    [
        r.sigma as f32,
        r.k as f32,
        (r.scale * (1.0 - r.k)) as f32,
        r.rms as f32,
        r.status.code() as f32,
        r.model.code() as f32,
        se(r.stderr.sigma),
        se(r.stderr.k),
        r.n_valid as f32,
    ]
}

/// The layers of a colour fit's maps, in the order `rgb_layers` gives a texel's values.
pub const RGB_LAYERS: [&str; 12] = [
    "sigma",
    "k",
    "albedo.R",
    "albedo.G",
    "albedo.B",
    "specular",
    "rms",
    "status",
    "model",
    "sigma_stderr",
    "k_stderr",
    "n_valid",
];

/// A texel's values in the colour maps' layers (`RGB_LAYERS`).
fn rgb_layers(r: &RgbFitResult) -> [f32; RGB_LAYERS.len()] {
    [
        r.sigma as f32,
        luminance_k(r.specular, r.albedo) as f32,
        r.albedo[0] as f32,
        r.albedo[1] as f32,
        r.albedo[2] as f32,
        r.specular as f32,
        r.rms as f32,
        r.status.code() as f32,
        r.model.code() as f32,
        se(r.stderr.sigma),
        se(r.stderr.k),
        r.n_valid_captures as f32,
    ]
}

/// Each layer `names[l]` of the maps from value l of every texel.
fn push_layers<const N: usize>(maps: &mut Maps, names: &[&str; N], texels: &[[f32; N]]) {
    let layers: Vec<Vec<f32>> = (0..N).into_par_iter().map(|l| texels.iter().map(|t| t[l]).collect()).collect();
    for (name, layer) in names.iter().zip(layers) {
        maps.push(name, layer);
    }
}

/// Fits every texel of one band; `rgb` fits the three channels (σ and specular shared), else the
/// luminance. `designs`: each texel's own design (by its index in the band), for near-field sets.
/// Pixels with weights (exposure brackets) are fitted with them; others weigh 1 where valid.
pub fn fit_texels(
    design: &Design,
    designs: Option<FitDesigns<'_>>,
    pixels: &Pixels,
    backend: Backend<'_>,
    config: &FitConfig,
    rgb: bool,
) -> Result<Maps> {
    let n = pixels.texels();
    let m = pixels.captures;
    let mut maps = Maps::new(pixels.width, pixels.height);
    let design_of = |i: usize| designs.map(|d| d(i));
    if rgb && pixels.channels == 3 {
        let texels: Vec<[f32; RGB_LAYERS.len()]> = match backend {
            Backend::Gpu(ctx) => match &pixels.weights {
                None => {
                    let (values, order) = (&pixels.values, Order::ObservationMajor);
                    fit_rgb_batch_masked(ctx, design, n, values, order, designs, config, &|r| rgb_layers(&r))?
                }
                Some(w) => {
                    let batch = RgbBatch { n_fits: n, values: &pixels.values, weights: Some(w) };
                    fit_rgb_batch_with(ctx, design, batch, designs, config)?.iter().map(rgb_layers).collect()
                }
            },
            Backend::Cpu => (0..n)
                .into_par_iter()
                .map(|i| {
                    let weights = pixels.weights.as_deref();
                    let column = |c: usize| masked_column(&pixels.values, weights, (c * m) * n + i, n, m);
                    let [(y0, w0), (y1, w1), (y2, w2)] = [0, 1, 2].map(column);
                    let (y, w) = ([y0, y1, y2], [w0, w1, w2]);
                    let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: Some(&w[c]) });
                    rgb_layers(&fit_rgb(design_of(i).as_ref().unwrap_or(design), &data, config))
                })
                .collect(),
        };
        push_layers(&mut maps, &RGB_LAYERS, &texels);
    } else {
        let y = pixels.luminance();
        let wy = pixels.luminance_weights();
        let texels: Vec<[f32; GREY_LAYERS.len()]> = match backend {
            Backend::Gpu(ctx) => match &wy {
                None => {
                    let order = Order::ObservationMajor;
                    fit_batch_masked(ctx, design, n, &y, order, designs, config, &|r| grey_layers(&r))?
                }
                Some(w) => {
                    let batch = Batch { n_fits: n, values: &y, weights: Some(w) };
                    fit_batch_with(ctx, design, batch, designs, config)?.iter().map(grey_layers).collect()
                }
            },
            Backend::Cpu => (0..n)
                .into_par_iter()
                .map(|i| {
                    let (yi, wi) = masked_column(&y, wy.as_deref(), i, n, m);
                    let data = Data { values: &yi, weights: Some(&wi) };
                    grey_layers(&fit::fit(design_of(i).as_ref().unwrap_or(design), data, config))
                })
                .collect(),
        };
        push_layers(&mut maps, &GREY_LAYERS, &texels);
    }
    Ok(maps)
}

/// Fits every texel of a capture set loaded in `bands`, calling `progress(texels done)` after
/// each band; near-field sets fit each texel with its own directions.
pub fn fit_capture_set(
    set: &CaptureSet,
    bands: &Bands,
    backend: Backend<'_>,
    config: &FitConfig,
    rgb: bool,
    progress: &dyn Fn(usize),
) -> Result<Maps> {
    let pairs = set.directions();
    let design = Design::new(&pairs, Form::Scaled, false);
    let grid = (bands.width, bands.set_height);
    let near = !set.near_field().is_far();
    let mut maps = Maps::new(bands.width, 0);
    for b in 0..bands.count() {
        let pixels = crate::stages::time("fit: read band", || bands.band(b))?;
        let done = bands.first_row(b) * bands.width;
        // Texel i of the band is texel `first + i` of the set (whose rows start at `row_offset`).
        let first = (bands.row_offset + bands.first_row(b)) * bands.width;
        let texel_design = move |i: usize| Design::new(&set.texel_directions(grid, first + i), Form::Scaled, false);
        let designs: Option<FitDesigns<'_>> = if near { Some(&texel_design) } else { None };
        let band = fit_texels(&design, designs, &pixels, backend, config, rgb)?;
        let started = std::time::Instant::now();
        drop(pixels);
        maps.append_rows(band);
        crate::stages::add("fit: maps", started.elapsed().as_secs_f64());
        progress(done + band_texels(bands, b));
    }
    Ok(maps)
}

fn band_texels(bands: &Bands, b: usize) -> usize {
    bands.rows_per_band.min(bands.height - bands.first_row(b)) * bands.width
}

/// The stage of `stages` that decodes the images.
const DECODE_STAGE: &str = "load: decode";
/// Stages of the writing taken with the fit, before the maps folder is written.
const STATISTICS_STAGE: &str = "write: statistics";
/// The digest of the inputs, taken beside the fit (each uses what the other leaves of the CPU,
/// and on a GPU the fit leaves most of it).
const DIGEST_STAGE: &str = "fit: capture-set digest beside fitting";
/// What of the digest is left when the fit ends, waited for before the maps are written.
const DIGEST_WAIT_STAGE: &str = "write: capture-set digest after the fit";

/// Loads `set` into bands for a fit by `request` (luminance, or the three channels with `rgb`)
/// while, on the GPU, the fit's kernel compiles beside the decoding: the kernel depends only on
/// the set's directions, and its compilation is single-threaded work of the same order as the
/// decoding.
pub fn load_for_fit(
    set: &CaptureSet,
    backend: Backend<'_>,
    request: &FolderFit,
    max_band_bytes: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Bands> {
    load_rows_for_fit(set, None, backend, request, max_band_bytes, progress)
}

/// `load_for_fit` of the texel rows `rows` alone (every row where `None`).
pub fn load_rows_for_fit(
    set: &CaptureSet,
    rows: Option<std::ops::Range<usize>>,
    backend: Backend<'_>,
    request: &FolderFit,
    max_band_bytes: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Bands> {
    let keep = if request.rgb { Channels::AsStored } else { Channels::Luminance };
    let load = || {
        crate::stages::time(DECODE_STAGE, || match &rows {
            Some(rows) => Bands::load_rows(set, keep, rows.clone(), max_band_bytes, progress),
            None => Bands::load_channels(set, keep, max_band_bytes, progress),
        })
    };
    let Backend::Gpu(ctx) = backend else {
        return load();
    };
    let design = Design::new(&set.directions(), Form::Scaled, false);
    let per_fit = !set.near_field().is_far();
    std::thread::scope(|scope| {
        let compiling = scope.spawn(|| {
            crate::stages::time("load: kernel compiled beside decoding", || {
                if request.rgb {
                    crate::gpu::fit::colour::prepare_rgb(ctx, &design, &request.config, per_fit, set.has_weights())
                } else {
                    crate::gpu::fit::prepare(ctx, &design, &request.config, per_fit, set.has_weights())
                }
            })
        });
        let bands = load();
        let compiled = compiling.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        let bands = bands?;
        compiled?;
        Ok(bands)
    })
}

/// How a capture set is fitted into a maps folder.
#[derive(Clone, Debug)]
pub struct FolderFit {
    pub config: FitConfig,
    /// Fit the three channels (σ and the specular weight shared, the albedo per channel).
    pub rgb: bool,
    /// The model asked for, as the summary names it (`tson`, `on`, `lambert`, `auto`).
    pub model: String,
    /// Write a preview PNG of each layer.
    pub previews: bool,
    /// The command that asked for the fit, the program first (recorded with the maps).
    pub command_line: Vec<String>,
}

/// What `set`'s directions determine, counting the captures with valid pixels by `masks` (every
/// capture where `masks` is empty: before the pixels are read), and an input error naming what
/// is missing and what the set can fit instead where it cannot determine `model`.
pub fn require_design(set: &CaptureSet, masks: &[CaptureMasks], model: ModelChoice) -> Result<DesignCheck> {
    let usable: Vec<bool> = masks.iter().map(|m| m.valid() > 0).collect();
    let design = DesignCheck::of(&set.manifest, &usable);
    design.require(model, &set.dir.join(MANIFEST))?;
    Ok(design)
}

/// A capture set fitted in memory: its maps, and their summary with the load's and the fit's
/// timings (the writing's are added when it is written).
pub struct FittedSet {
    pub maps: Maps,
    pub summary: Summary,
}

/// Fits every texel of `set` (loaded in `bands`, which took `load_s` seconds) in memory. A model
/// the set's design cannot determine is refused before anything is fitted (`require_design`); the
/// summary holds the fit's `warnings` and, with the maps' EXR attributes, its `provenance`.
pub fn fit_in_memory(
    set: &CaptureSet,
    bands: &Bands,
    backend: Backend<'_>,
    request: &FolderFit,
    load_s: f64,
    progress: &dyn Fn(usize),
) -> Result<FittedSet> {
    let design = require_design(set, &bands.masks, request.config.model)?;
    let started = Instant::now();
    let (maps, fit_s, digest) = std::thread::scope(|scope| {
        // On a pool of its own, of half the cores: on the global pool the fit's host work (its
        // partition, uploads and statistics) would queue behind the digest's files.
        let digest = scope.spawn(|| {
            let threads = std::thread::available_parallelism().map_or(1, |n| (n.get() / 2).max(1));
            crate::stages::time(DIGEST_STAGE, || match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                Ok(beside) => beside.install(|| captures_sha256(set)),
                Err(_) => captures_sha256(set),
            })
        });
        let maps = fit_capture_set(set, bands, backend, &request.config, request.rgb, progress);
        let fit_s = started.elapsed().as_secs_f64();
        let digest = crate::stages::time(DIGEST_WAIT_STAGE, || digest.join());
        (maps, fit_s, digest.unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
    });
    let mut maps = maps?;
    let provenance = Provenance::of_fit(digest?, &maps, &request.command_line);
    maps.attributes.extend(provenance.exr_attributes(super::summary::FORMAT, &request.model));
    let mut summary = crate::stages::time(STATISTICS_STAGE, || {
        Summary::for_fit(set, bands.count(), &maps, backend.describe(), &request.model, request.config.solver)
    })?;
    summary.warnings = super::warnings::after_fit(&summary.stats, &bands.masks, &set.manifest, &design);
    summary.provenance = provenance;
    let texels = (bands.width * bands.height) as f64;
    summary.timings_s.load = load_s;
    summary.timings_s.fit = fit_s;
    summary.timings_s.stages = crate::stages::take().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    let decode_s = summary.timings_s.stages.get(DECODE_STAGE).copied().unwrap_or(load_s);
    summary.throughput = Throughput {
        texels_per_s: texels / fit_s.max(1e-9),
        decoded_mb_per_s: bands.decoded_bytes as f64 / 1e6 / decode_s.max(1e-9),
        texels_per_s_end_to_end: texels / (load_s + fit_s).max(1e-9),
    };
    Ok(FittedSet { maps, summary })
}

impl FittedSet {
    /// Writes the maps folder `out.target` — maps.exr, with `previews` a preview of each layer,
    /// summary.json — whole or not at all, never over `out.inputs` or a folder tson did not write.
    /// Returns the summary it wrote, with the timings of every stage.
    pub fn write(mut self, out: OutputFolder<'_>, previews: bool) -> Result<Summary> {
        let folder = MapsFolder::create(out)?;
        let started = Instant::now();
        self.summary.previews = folder.write_maps(&self.maps, previews)?;
        let t = &mut self.summary.timings_s;
        let before: f64 = [STATISTICS_STAGE, DIGEST_WAIT_STAGE].iter().filter_map(|s| t.stages.get(*s)).sum();
        t.write = started.elapsed().as_secs_f64() + before;
        // The load's and the fit's stages were taken with the fit; these are the writing's.
        t.stages.extend(crate::stages::take().into_iter().map(|(k, v)| (k.to_string(), v)));
        let texels = (self.maps.width * self.maps.height) as f64;
        self.summary.throughput.texels_per_s_end_to_end = texels / (t.load + t.fit + t.write).max(1e-9);
        self.summary.peak_memory_bytes = crate::host::peak_resident_bytes();
        folder.commit(&self.summary)?;
        Ok(self.summary)
    }
}

/// Fits every texel of `set` (loaded in `bands`, which took `load_s` seconds) and writes the maps
/// folder `out.target` (`FittedSet::write`), the folder checked before the fit; a model the set's
/// design cannot determine is refused before anything is fitted or written. Returns the summary
/// it wrote, its `warnings` included.
pub fn fit_to_folder(
    set: &CaptureSet,
    bands: &Bands,
    backend: Backend<'_>,
    request: &FolderFit,
    out: OutputFolder<'_>,
    load_s: f64,
    progress: &dyn Fn(usize),
) -> Result<Summary> {
    out.check()?;
    fit_in_memory(set, bands, backend, request, load_s, progress)?.write(out, request.previews)
}
