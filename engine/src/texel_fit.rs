//! From a capture set's pixels to per-texel maps: every texel fitted at once (GPU batch or CPU
//! threads) with the capture set's directions shared by all texels.
//!
//! Layers: `sigma`, `k`, `albedo` (the diffuse albedo a·(1−k); with colour, `albedo.R/G/B` and
//! the shared `specular` weight), `rms`, `status` and `model` (the codes of `fit::Status` and
//! `fit::FitModel`), `sigma_stderr` and `k_stderr` (−1 where undefined: a parameter on a bound,
//! not fitted, or not determined), `n_valid`.

use rayon::prelude::*;
use serde::Serialize;

use crate::capture::Pixels;
use crate::eval::Backend;
use crate::fit::rgb::{fit_rgb, RgbFitResult};
use crate::fit::{self, Data, Design, FitConfig, FitModel, FitResult, Status};
use crate::gpu::fit::{fit_batch, Batch};
use crate::gpu::fit_rgb::{fit_rgb_batch, RgbBatch};
use crate::maps::Maps;
use crate::Result;

/// Counts and medians of a fit, for `summary.json`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MapStats {
    pub texels: usize,
    pub status: std::collections::BTreeMap<String, usize>,
    pub model: std::collections::BTreeMap<String, usize>,
    pub median_sigma: f64,
    pub median_k: f64,
    pub median_albedo: f64,
    pub median_rms: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn status_name(s: Status) -> String {
    serde_json::to_value(s).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}

fn se(v: Option<f64>) -> f32 {
    v.map_or(-1.0, |x| x as f32)
}

/// Fits every texel; `rgb` fits the three channels (σ and specular shared), else the luminance.
pub fn fit_texels(design: &Design, pixels: &Pixels, backend: Backend<'_>, config: &FitConfig, rgb: bool) -> Result<(Maps, MapStats)> {
    let n = pixels.texels();
    let m = pixels.captures;
    let mut maps = Maps::new(pixels.width, pixels.height);
    let mut stats = MapStats { texels: n, ..Default::default() };
    let count = |stats: &mut MapStats, status: Status, model: FitModel| {
        *stats.status.entry(status_name(status)).or_default() += 1;
        *stats.model.entry(model.name().to_string()).or_default() += 1;
    };
    if rgb && pixels.channels == 3 {
        let results: Vec<RgbFitResult> = match backend {
            Backend::Gpu(ctx) => {
                let weights = pixels.weights.iter().any(|&w| w != 1.0).then_some(pixels.weights.as_slice());
                fit_rgb_batch(ctx, design, RgbBatch { n_fits: n, values: &pixels.values, weights }, config)?
            }
            Backend::Cpu => (0..n)
                .into_par_iter()
                .map(|i| {
                    let column = |src: &[f32], c: usize| -> Vec<f64> { (0..m).map(|j| src[(c * m + j) * n + i] as f64).collect() };
                    let y = [0, 1, 2].map(|c| column(&pixels.values, c));
                    let w = [0, 1, 2].map(|c| column(&pixels.weights, c));
                    let data = [0, 1, 2].map(|c| Data { values: &y[c], weights: Some(&w[c]) });
                    fit_rgb(design, &data, config)
                })
                .collect(),
        };
        for r in &results {
            count(&mut stats, r.status, r.model);
        }
        let lum = |r: &RgbFitResult| 0.2126 * r.albedo[0] + 0.7152 * r.albedo[1] + 0.0722 * r.albedo[2];
        maps.push("sigma", results.iter().map(|r| r.sigma as f32).collect());
        maps.push("k", results.iter().map(|r| { let a = lum(r); if r.specular + a > 0.0 { (r.specular / (r.specular + a)) as f32 } else { 0.0 } }).collect());
        for (c, name) in ["albedo.R", "albedo.G", "albedo.B"].iter().enumerate() {
            maps.push(name, results.iter().map(|r| r.albedo[c] as f32).collect());
        }
        maps.push("specular", results.iter().map(|r| r.specular as f32).collect());
        maps.push("rms", results.iter().map(|r| r.rms as f32).collect());
        maps.push("status", results.iter().map(|r| r.status.code() as f32).collect());
        maps.push("model", results.iter().map(|r| r.model.code() as f32).collect());
        maps.push("sigma_stderr", results.iter().map(|r| se(r.stderr.sigma)).collect());
        maps.push("k_stderr", vec![-1.0; n]);
        maps.push("n_valid", results.iter().map(|r| r.n_valid as f32).collect());
        stats.median_sigma = median(results.iter().map(|r| r.sigma).collect());
        stats.median_albedo = median(results.iter().map(lum).collect());
        stats.median_rms = median(results.iter().map(|r| r.rms).collect());
    } else {
        let (y, w) = pixels.luminance();
        let weights = w.iter().any(|&x| x != 1.0).then_some(w.as_slice());
        let results: Vec<FitResult> = match backend {
            Backend::Gpu(ctx) => fit_batch(ctx, design, Batch { n_fits: n, values: &y, weights }, config)?,
            Backend::Cpu => (0..n)
                .into_par_iter()
                .map(|i| {
                    let yi: Vec<f64> = (0..m).map(|j| y[j * n + i] as f64).collect();
                    let wi: Vec<f64> = (0..m).map(|j| w[j * n + i] as f64).collect();
                    fit::fit(design, Data { values: &yi, weights: Some(&wi) }, config)
                })
                .collect(),
        };
        for r in &results {
            count(&mut stats, r.status, r.model);
        }
        maps.push("sigma", results.iter().map(|r| r.sigma as f32).collect());
        maps.push("k", results.iter().map(|r| r.k as f32).collect());
        maps.push("albedo", results.iter().map(|r| (r.scale * (1.0 - r.k)) as f32).collect());
        maps.push("rms", results.iter().map(|r| r.rms as f32).collect());
        maps.push("status", results.iter().map(|r| r.status.code() as f32).collect());
        maps.push("model", results.iter().map(|r| r.model.code() as f32).collect());
        maps.push("sigma_stderr", results.iter().map(|r| se(r.stderr.sigma)).collect());
        maps.push("k_stderr", results.iter().map(|r| se(r.stderr.k)).collect());
        maps.push("n_valid", results.iter().map(|r| r.n_valid as f32).collect());
        stats.median_sigma = median(results.iter().map(|r| r.sigma).collect());
        stats.median_k = median(results.iter().map(|r| r.k).collect());
        stats.median_albedo = median(results.iter().map(|r| r.scale * (1.0 - r.k)).collect());
        stats.median_rms = median(results.iter().map(|r| r.rms).collect());
    }
    if stats.median_k == 0.0 {
        stats.median_k = median(maps.get("k").unwrap_or(&[]).iter().map(|&v| v as f64).collect());
    }
    Ok((maps, stats))
}
