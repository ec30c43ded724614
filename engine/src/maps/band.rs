//! A band of a capture set's texel rows fitted on its own, and bands assembled into the maps
//! folder a fit of the whole set writes: the unit of work of a distributed fit (`tson.distributed`
//! runs one task per band on any machine that sees the set).
//!
//! Each texel is fitted from its own observations alone, so a band's maps are the rows of the
//! whole set's maps, bit for bit: the assembly is a concatenation. A band task writes its rows to
//! an OpenEXR file (`fit_band`, whole or not at all, so a task killed midway leaves nothing a
//! retry could mistake for its result) and returns a `BandFit` that says what the file holds;
//! `assemble` checks that the bands cover the set's rows exactly once and writes the maps folder.
//!
//! A band task reads only its rows of an OpenEXR image (the chunks that hold them); PNG, TIFF,
//! JPEG and RAW images, whose rows can only be reached by decoding those above them, it decodes
//! whole, so each band re-decodes the whole set (`tson captures convert` writes a set as OpenEXR
//! once). Each band counts its captures' masks over its rows; the assembly sums them, and judges
//! the design and the saturated-or-dark warning on the whole set as `tson fit` does.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::fit::{fit_capture_set, load_rows_for_fit, require_design, FittedSet, FolderFit};
use super::provenance::Provenance;
use super::summary::{Summary, Throughput};
use super::Maps;
use crate::backend::Backend;
use crate::capture::masks::CaptureMasks;
use crate::capture::CaptureSet;
use crate::files::OutputFolder;
use crate::fit::{ModelChoice, Solver};
use crate::{Error, Result};

/// What one band task wrote: the set's texel rows `rows` in the OpenEXR `file`, with the layers
/// in the fit's order (OpenEXR stores them sorted by name), and the task's times.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BandFit {
    pub rows: Range<usize>,
    pub file: PathBuf,
    pub layers: Vec<String>,
    pub backend: String,
    pub solver: Solver,
    pub load_s: f64,
    pub fit_s: f64,
    /// The image bytes the task decoded (an OpenEXR image's chunks that hold its rows; the whole
    /// of any other image).
    pub decoded_bytes: u64,
    /// Each capture's texels by mask, over the band's rows (none from a band fitted by a tson
    /// that did not count them: the assembly refuses it by name).
    #[serde(default)]
    pub masks: Vec<CaptureMasks>,
}

/// Fits the texel rows `rows` of `set` and writes their maps to `file` (whole or not at all); a
/// model the set's directions cannot determine is refused as `tson fit` refuses it (the masks,
/// which count the band's rows only, are judged for the whole set by `assemble`).
pub fn fit_band(
    set: &CaptureSet,
    rows: Range<usize>,
    backend: Backend<'_>,
    request: &FolderFit,
    max_band_bytes: usize,
    file: &Path,
) -> Result<BandFit> {
    crate::files::check_file_target(file)?;
    require_design(set, &[], request.config.model)?;
    let started = std::time::Instant::now();
    let bands = load_rows_for_fit(set, Some(rows.clone()), backend, request, max_band_bytes, &|_| {})?;
    let load_s = started.elapsed().as_secs_f64();
    let started = std::time::Instant::now();
    let maps = fit_capture_set(set, &bands, backend, &request.config, request.rgb, &|_| {})?;
    let fit_s = started.elapsed().as_secs_f64();
    crate::files::write_atomic_with(file, |partial| maps.write_exr(partial))?;
    Ok(BandFit {
        rows,
        file: file.to_path_buf(),
        layers: maps.layers.iter().map(|(name, _)| name.clone()).collect(),
        backend: backend.describe(),
        solver: request.config.solver,
        load_s,
        fit_s,
        decoded_bytes: bands.decoded_bytes,
        masks: bands.masks.clone(),
    })
}

/// The bands' maps, read from their files and stacked in row order: `fits` must cover the set's
/// `width × height` texels, every row once.
pub fn stack(fits: &[BandFit], width: usize, height: usize) -> Result<Maps> {
    let mut order: Vec<&BandFit> = fits.iter().collect();
    order.sort_by_key(|f| f.rows.start);
    let mut next = 0;
    let mut maps = Maps::new(width, 0);
    for fit in order {
        let name = fit.file.display().to_string();
        if fit.rows.start != next {
            let why = if fit.rows.start > next { "a gap before it" } else { "an overlap with the band before it" };
            return Err(Error::invalid(name, format!("band of rows {:?} leaves {why} (row {next})", fit.rows)));
        }
        let band = Maps::read_exr(&fit.file)?;
        if band.width != width || band.height != fit.rows.len() {
            return Err(Error::invalid(
                name,
                format!(
                    "holds {}×{} texels, but the band is {width}×{} (rows {:?})",
                    band.width,
                    band.height,
                    fit.rows.len(),
                    fit.rows
                ),
            ));
        }
        let mut layers = Vec::with_capacity(fit.layers.len());
        for layer in &fit.layers {
            let values = band.get(layer).ok_or_else(|| Error::invalid(&name, format!("has no layer `{layer}`")))?;
            layers.push((layer.clone(), values.to_vec()));
        }
        let same = maps.layers.iter().map(|(n, _)| n).eq(fit.layers.iter());
        if band.layers.len() != layers.len() || (!maps.layers.is_empty() && !same) {
            return Err(Error::invalid(name, "holds other layers than the other bands".to_string()));
        }
        maps.append_rows(Maps { width, height: fit.rows.len(), layers, ..Default::default() });
        next = fit.rows.end;
    }
    if next != height {
        return Err(Error::invalid("bands", format!("cover rows 0..{next} of the set's {height}")));
    }
    Ok(maps)
}

/// Stacks the bands of `set` (`stack`) and writes the maps folder `out` as `FittedSet::write`
/// does (the model `model`, with `previews`), its backend and solver the bands', its
/// timings the sums of the bands' (the work done, not the wall time). The bands' masks summed are
/// the whole set's: a model its design cannot determine is refused as `tson fit` refuses it, and
/// the warnings are `tson fit`'s (`warnings::after_fit`); the provenance is this process's command.
pub fn assemble(
    set: &CaptureSet,
    fits: &[BandFit],
    model: ModelChoice,
    previews: bool,
    out: OutputFolder<'_>,
) -> Result<Summary> {
    out.check()?;
    let (width, height, _) = set.grid()?;
    let first = fits.first().ok_or_else(|| Error::invalid("bands", "none were given"))?;
    if let Some(other) = fits.iter().find(|f| f.backend != first.backend || f.solver != first.solver) {
        return Err(Error::invalid(
            other.file.display().to_string(),
            format!(
                "was fitted by {} ({}), the band of rows {:?} by {} ({}): a set's bands must fit alike",
                other.backend,
                other.solver.name(),
                first.rows,
                first.backend,
                first.solver.name()
            ),
        ));
    }
    let mut maps = crate::stages::time("assemble: read bands", || stack(fits, width, height))?;
    let captures = set.manifest.images.len();
    if let Some(other) = fits.iter().find(|f| f.masks.len() != captures) {
        return Err(Error::invalid(
            other.file.display().to_string(),
            format!("counts the masks of {} captures; the set has {captures}", other.masks.len()),
        ));
    }
    let masks: Vec<CaptureMasks> =
        (0..captures).map(|j| fits.iter().fold(CaptureMasks::default(), |sum, f| sum.plus(f.masks[j]))).collect();
    let design = require_design(set, &masks, model)?;
    let command_line: Vec<String> = std::env::args().collect();
    let provenance = Provenance::of_fit(super::provenance::captures_sha256(set)?, &maps, &command_line);
    maps.attributes.extend(provenance.exr_attributes(super::summary::FORMAT, model.name()));
    let mut summary = Summary::for_fit(set, fits.len(), &maps, first.backend.clone(), model.name(), first.solver)?;
    summary.warnings = super::warnings::after_fit(&summary.stats, &masks, &set.manifest, &design);
    summary.provenance = provenance;
    let (load_s, fit_s) = fits.iter().fold((0.0, 0.0), |(l, f), b| (l + b.load_s, f + b.fit_s));
    let decoded: u64 = fits.iter().map(|b| b.decoded_bytes).sum();
    let texels = (width * height) as f64;
    summary.timings_s.load = load_s;
    summary.timings_s.fit = fit_s;
    summary.throughput = Throughput {
        texels_per_s: texels / fit_s.max(1e-9),
        decoded_mb_per_s: decoded as f64 / 1e6 / load_s.max(1e-9),
        texels_per_s_end_to_end: texels / (load_s + fit_s).max(1e-9),
    };
    FittedSet { maps, summary }.write(out, previews)
}
