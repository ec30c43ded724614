//! What `tson report` shows, as data: for each input — a maps folder of `tson fit` (its previews
//! and, from the capture set its summary names, the measured data), a capture set (fitted here), or
//! a points file (normalized by the θr = 0 row of each light and fitted in the paper's normalized
//! form) — the fitted σ and k, the facts worth a table, the per-capture normalized values with
//! their in-plane curves, and the texture analysis. Drawing the figures and writing the page are
//! the front end's; `ReportFile` is the `report.json` beside the page (`tson-report/1`).

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::in_plane::{self, CaptureValue, InPlaneCurve};
use super::texture::{self, TextureReport};
use crate::backend::OpenBackend;
use crate::capture::{CaptureSet, MANIFEST};
use crate::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Refine, Status};
use crate::geometry::Angles;
use crate::maps::fit::fit_capture_set;
use crate::maps::summary::{relative_path, CapturesFound, MapStats, Preview, Summary, SUMMARY};
use crate::maps::Maps;
use crate::observations::{Bands, Channels};
use crate::points::Points;
use crate::{Error, Result};

pub const FORMAT: &str = "tson-report/1";

/// What an input is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    /// A maps folder of `tson fit`.
    Maps,
    /// A capture set, fitted for the report.
    Captures,
    /// A points file.
    Points,
}

impl InputKind {
    pub fn name(self) -> &'static str {
        match self {
            InputKind::Maps => "maps",
            InputKind::Captures => "captures",
            InputKind::Points => "points",
        }
    }
}

/// One input's part of the report.
#[derive(Clone, Debug)]
pub struct Section {
    /// The sample's name (a fit's or a capture set's), else the input's file name.
    pub name: String,
    pub kind: InputKind,
    /// The median σ and k of a fit, or the normalized fit of a points file.
    pub sigma: f64,
    pub k: f64,
    /// (what, value) rows for the section's table.
    pub facts: Vec<(String, String)>,
    /// Each capture's normalized median (or each point's normalized value).
    pub values: Vec<CaptureValue>,
    pub curves: Vec<InPlaneCurve>,
    /// A maps folder's previews, with the file each is in.
    pub previews: Vec<(Preview, PathBuf)>,
    /// A maps folder's layers, for figures drawn larger than the previews.
    pub maps: Option<Maps>,
    pub texture: Option<TextureReport>,
    /// What the reader should know about missing parts (a capture set that is not there).
    pub warnings: Vec<String>,
}

/// How the sections are computed.
pub struct ReportOptions<'a> {
    /// The texture analysis' central window and its subsampled size, texels.
    pub window: usize,
    pub subsample: usize,
    /// Opens the backend that capture sets given directly are fitted on (called at most once per
    /// such input).
    pub open_backend: &'a dyn Fn() -> Result<OpenBackend>,
}

/// `path` as the report page at `report_dir` reaches it: relative where a relative path leads there.
fn shown_path(report_dir: &Path, path: &Path) -> String {
    relative_path(report_dir, path).unwrap_or_else(|_| path.to_path_buf()).display().to_string()
}

/// Texels per name, as "converged 2300, singular 4" (largest first).
fn counts_text(counts: &std::collections::BTreeMap<String, usize>) -> String {
    let mut sorted: Vec<(&String, &usize)> = counts.iter().filter(|(_, n)| **n > 0).collect();
    sorted.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    sorted.iter().map(|(name, n)| format!("{name} {n}")).collect::<Vec<_>>().join(", ")
}

/// The section of one input; paths on the page are relative to the report's folder `report_dir`.
pub fn section(input: &Path, options: &ReportOptions<'_>, report_dir: &Path) -> Result<Section> {
    let name = input.file_name().map_or_else(|| input.display().to_string(), |n| n.to_string_lossy().to_string());
    let mut s = Section {
        name,
        kind: InputKind::Points,
        sigma: 0.0,
        k: 0.0,
        facts: Vec::new(),
        values: Vec::new(),
        curves: Vec::new(),
        previews: Vec::new(),
        maps: None,
        texture: None,
        warnings: Vec::new(),
    };
    let set = if input.join(SUMMARY).is_file() {
        let summary = Summary::read(input)?;
        s.kind = InputKind::Maps;
        if !summary.sample.is_empty() {
            s.name = summary.sample.clone();
        }
        (s.sigma, s.k) = (summary.stats.median_sigma, summary.stats.median_k);
        s.facts.push(("maps".into(), shown_path(report_dir, input)));
        s.facts.push(("texels".into(), format!("{} × {}", summary.width, summary.height)));
        s.facts.push(("fitted on".into(), summary.backend.clone()));
        s.facts.push(("status (texels)".into(), counts_text(&summary.stats.status)));
        s.facts.push(("model kept (texels)".into(), counts_text(&summary.stats.model)));
        s.previews = summary.previews.iter().map(|p| (p.clone(), input.join(&p.file))).collect();
        s.maps = Some(Maps::read_exr(&input.join(crate::maps::MAPS_FILE))?);
        match summary.open_captures(input)? {
            CapturesFound::Found(set) => Some(*set),
            CapturesFound::Missing(why) => {
                s.facts.push((
                    "capture set".into(),
                    format!(
                        "{} (not found: no measured data in this section)",
                        shown_path(report_dir, &summary.captures_dir(input))
                    ),
                ));
                s.warnings.push(why);
                None
            }
        }
    } else if input.join(MANIFEST).is_file() {
        let set = CaptureSet::open(input)?;
        if !set.manifest.sample.name.is_empty() {
            s.name = set.manifest.sample.name.clone();
        }
        let opened = (options.open_backend)()?;
        let bands = Bands::load_channels(&set, Channels::Luminance, 512 << 20, &|_| {})?;
        let config =
            FitConfig { solver: opened.backend().default_solver(), refine: Refine::BestStart, ..Default::default() };
        let stats = MapStats::of(&fit_capture_set(&set, &bands, opened.backend(), &config, false, &|_| {})?);
        s.kind = InputKind::Captures;
        (s.sigma, s.k) = (stats.median_sigma, stats.median_k);
        s.facts.push(("texels".into(), format!("{} × {}", bands.width, bands.height)));
        s.facts.push(("fitted on".into(), opened.describe()));
        Some(set)
    } else if input.is_file() {
        s.values = points_values(input)?;
        (s.sigma, s.k) = fit_normalized(&s.values)?;
        s.facts.push(("points".into(), s.values.len().to_string()));
        s.curves = in_plane::in_plane(&s.values);
        return Ok(s);
    } else {
        return Err(Error::invalid(
            input.display().to_string(),
            "neither a MAPS folder (summary.json), a capture set (captures.json) nor a points file",
        ));
    };
    if let Some(set) = set {
        s.facts.push((
            "capture set".into(),
            format!("{} ({} captures)", shown_path(report_dir, &set.dir), set.manifest.images.len()),
        ));
        s.texture = Some(texture::analyze(&set, options.window, options.subsample)?);
        s.values = in_plane::normalized_medians(&set, 1 << 16)?;
    }
    s.curves = in_plane::in_plane(&s.values);
    Ok(s)
}

/// The normalized values of a points file: each row divided by the θr = 0 row of its light.
fn points_values(path: &Path) -> Result<Vec<CaptureValue>> {
    let points = Points::read(path, Form::Scaled)?;
    let angles = |t: f64, p: f64| Angles { theta: t, phi: p };
    let mut out = Vec::new();
    for (i, d) in points.degrees.iter().enumerate() {
        let normal =
            points.degrees.iter().position(|e| e[2] == 0.0 && e[0] == d[0] && (e[1] - d[1]).rem_euclid(360.0) == 0.0);
        let Some(r) = normal else {
            return Err(Error::invalid(
                format!("{}: line {}", path.display(), i + 2),
                format!("no row with theta_r = 0 under the light ({}°, {}°) to normalize by", d[0], d[1]),
            ));
        };
        if points.weight(i) > 0.0 && points.values[r] > 0.0 {
            out.push(CaptureValue {
                index: i,
                light: angles(d[0], d[1]),
                view: angles(d[2], d[3]),
                value: points.values[i] / points.values[r],
                texels: 1,
            });
        }
    }
    Ok(out)
}

/// The normalized form fitted to normalized values (the paper's own fit; CPU, f64).
fn fit_normalized(values: &[CaptureValue]) -> Result<(f64, f64)> {
    let pairs: Vec<_> = values.iter().map(|v| (v.light.direction(), v.view.direction())).collect();
    let design = Design::new(&pairs, Form::Normalized, false);
    let y: Vec<f64> = values.iter().map(|v| v.value).collect();
    let config = FitConfig {
        form: Form::Normalized,
        model: ModelChoice::Fixed(FitModel::Tson),
        refine: Refine::AllStarts,
        ..Default::default()
    };
    let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
    if r.status == Status::InvalidInput {
        return Err(Error::invalid("points", format!("{} normalized values are too few to fit σ and k", values.len())));
    }
    Ok((r.sigma, r.k))
}

/// A figure of the page, by its files (relative to the report folder; `svg` empty where there is
/// none).
#[derive(Clone, Debug, Serialize)]
pub struct FigureRef {
    /// "plot" (a figure of the paper's kind) or "map" (a layer of a fit's maps).
    pub kind: &'static str,
    pub caption: String,
    pub png: String,
    pub svg: String,
}

/// The texture analysis as `report.json` gives it.
#[derive(Clone, Debug, Serialize)]
pub struct TextureSummary {
    pub window: usize,
    pub subsample: usize,
    pub sets: Vec<TextureSet>,
    pub correlation_length_px: Option<f64>,
    pub dominant_period_px: Option<f64>,
    pub element_size_mm: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TextureSet {
    pub kind: &'static str,
    pub shared: Angles,
    pub images: Vec<usize>,
    pub shares: Vec<f64>,
}

impl TextureSummary {
    pub fn of(report: &TextureReport) -> TextureSummary {
        TextureSummary {
            window: report.window,
            subsample: report.subsample,
            sets: report
                .sets
                .iter()
                .map(|s| TextureSet {
                    kind: s.kind,
                    shared: s.shared,
                    images: s.images.clone(),
                    shares: s.pca.shares.clone(),
                })
                .collect(),
            correlation_length_px: report.spectrum.correlation_length_px,
            dominant_period_px: report.spectrum.dominant_period_px,
            element_size_mm: report.element_size_mm,
        }
    }
}

/// One input in `report.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ReportInput {
    pub name: String,
    pub kind: InputKind,
    pub sigma: f64,
    pub k: f64,
    pub capture_values: Vec<CaptureValue>,
    pub in_plane: Vec<InPlaneCurve>,
    pub texture: Option<TextureSummary>,
    pub figures: Vec<FigureRef>,
}

/// `report.json`: the data behind every figure of the page.
#[derive(Clone, Debug, Serialize)]
pub struct ReportFile {
    pub format: &'static str,
    pub inputs: Vec<ReportInput>,
}

impl ReportFile {
    /// The file of `sections`, each with the figures drawn for it.
    pub fn of(sections: &[(Section, Vec<FigureRef>)]) -> ReportFile {
        ReportFile {
            format: FORMAT,
            inputs: sections
                .iter()
                .map(|(s, figures)| ReportInput {
                    name: s.name.clone(),
                    kind: s.kind,
                    sigma: s.sigma,
                    k: s.k,
                    capture_values: s.values.clone(),
                    in_plane: s.curves.clone(),
                    texture: s.texture.as_ref().map(TextureSummary::of),
                    figures: figures.clone(),
                })
                .collect(),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report serializes") + "\n"
    }
}
