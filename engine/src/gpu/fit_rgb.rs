//! Host side of `shaders/fit_rgb.wgsl`: batched colour fits on the GPU (σ and the specular weight
//! shared by the channels, the albedo per channel; `fit::rgb` is the f64 twin). The kernel is
//! generated per design as in `gpu::fit`, whose pieces (observation passes, tiling, upload and
//! readback) it shares.

use std::fmt::Write as _;

use rayon::prelude::*;

use super::fit::{
    batch_constants, gpu_config, hash_source, hot_code, observation_buffer, pass, quad_loads, quads, run_tile,
    unit_weights, upload_designs, upload_tile, FitDesigns, ObservationCode,
};
use super::{shaders, Binding, GpuContext};
use crate::fit::rgb::{finish_rgb, invalid, n_params, RgbFitResult, RgbStdErrors, CHANNELS};
use crate::fit::{Design, FitConfig, FitModel, Form, ModelChoice, Status};
use crate::{Error, Result};

/// Floats per texel in the kernel's output (`RESULT_STRIDE` in fit_rgb.wgsl).
const RESULT_STRIDE: usize = 32;

/// A batch of colour texels: value of channel c, observation j, texel i at
/// `(c·m + j)·n_fits + i` (each channel's observation-major block in turn); weights likewise.
#[derive(Clone, Copy, Debug)]
pub struct RgbBatch<'a> {
    pub n_fits: usize,
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
}

const RGB_SUMS: &str = "        var s = 0.0;
        if (specular) { s = torrance_sparrow(ts, sigma); }
        let d = oren_nayar(on, sigma, INTERREFLECTION);
        t.ss += w * s * s; t.sd += w * s * d; t.dd += w * d * d;
        t.sy += w * s * y; t.dy += w * d * y; t.yy += w * y * y;
";
const RGB_NORMAL: &str = "        let s = torrance_sparrow(ts, sigma);
        let s1 = torrance_sparrow_dsigma(ts, sigma);
        let d = oren_nayar(on, sigma, INTERREFLECTION);
        let d1 = oren_nayar_dsigma(on, sigma, INTERREFLECTION);
        let r = x.x * s + x.yzw * d - y;
        let j0 = x.x * s1 + x.yzw * d1;
        let wr = w * r;
        t.cost += 0.5 * dot(wr, r); t.wsum += w.x + w.y + w.z;
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.pp00 += dot(w * j0, j0); t.pp01 += s * dot(w, j0); t.pp11 += s * s * (w.x + w.y + w.z);
        t.pa0 += w * j0 * d; t.pa1 += w * s * d; t.aa += w * d * d;
        t.gp0 += dot(wr, j0); t.gp1 += s * (wr.x + wr.y + wr.z); t.ga += wr * d;
";
const RGB_LAMBERT_NORMAL: &str = "        let l = on.c;
        let r = a * l - y;
        let wr = w * r;
        t.cost += 0.5 * dot(wr, r); t.wsum += w.x + w.y + w.z;
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.aa += w * l * l; t.ga += wr * l;
";

/// The complete WGSL module of a colour batch.
pub fn kernel_source(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> String {
    let unroll = hot_code(design, per_fit);
    let (uses_lambert, uses_lm) = match config.model {
        ModelChoice::Auto => (true, true),
        ModelChoice::Fixed(m) => (m == FitModel::Lambert, m != FitModel::Lambert),
    };
    let mut out = batch_constants(design, config, has_weights, per_fit, "engine/src/gpu/fit_rgb.rs");
    let _ = write!(
        out,
        "fn solve() -> RgbChosen {{\n    return {};\n}}\n\n",
        if config.model == ModelChoice::Auto { "rgb_fit_auto()" } else { "rgb_fit_model(FIT_MODEL)" }
    );
    let m = design.len();
    quad_loads(&mut out, "load_texel", m, 3 * m, has_weights, &|row, j| {
        format!("vec3<f32>({}, {}, {})", row(j), row(m + j), row(2 * m + j))
    });
    let code = |used: bool| if used { unroll } else { ObservationCode::Buffer };
    out.push_str("fn rgb_sums(sigma: f32, specular: bool) -> RgbSums {\n    var t: RgbSums;\n");
    pass(&mut out, design, code(uses_lm), RGB_SUMS);
    out.push_str("    return t;\n}\n\nfn rgb_normal(sigma: f32, x: vec4<f32>) -> RgbNormal {\n    var t: RgbNormal;\n");
    pass(&mut out, design, code(uses_lm), RGB_NORMAL);
    out.push_str("    return t;\n}\n\nfn rgb_lambert_normal(a: vec3<f32>) -> RgbNormal {\n    var t: RgbNormal;\n");
    pass(&mut out, design, code(uses_lambert), RGB_LAMBERT_NORMAL);
    out.push_str("    return t;\n}\n\n");
    shaders::with_model(&(out + shaders::FIT_COMMON + shaders::FIT_RGB_KERNEL))
}

/// Per texel: the valid (observation, channel) pairs, or None if a value or weight is invalid or
/// a channel has no valid observation (as `fit::rgb::fit_rgb_model`).
fn check_texels(batch: &RgbBatch<'_>, m: usize) -> Vec<Option<usize>> {
    let n = batch.n_fits;
    (0..n)
        .into_par_iter()
        .map(|i| {
            let mut total = 0;
            for c in 0..CHANNELS {
                let mut valid = 0;
                for j in 0..m {
                    let idx = (c * m + j) * n + i;
                    let w = batch.weights.map_or(1.0, |w| w[idx]);
                    let y = batch.values[idx];
                    if !w.is_finite() || w < 0.0 || (w > 0.0 && !y.is_finite()) {
                        return None;
                    }
                    valid += usize::from(w > 0.0);
                }
                if valid == 0 {
                    return None;
                }
                total += valid;
            }
            Some(total)
        })
        .collect()
}

/// Fits a colour batch on the GPU (scaled forms; `config` through `gpu_config`). The solver is
/// LM over (σ, a_s, a_R, a_G, a_B), the GPU's default (`gpu::fit::DEFAULT_SOLVER`).
pub fn fit_rgb_batch(
    ctx: &GpuContext,
    design: &Design,
    batch: RgbBatch<'_>,
    config: &FitConfig,
) -> Result<Vec<RgbFitResult>> {
    fit_rgb_batch_with(ctx, design, batch, None, config)
}

/// `fit_rgb_batch`, each texel with its own design where `designs` is given (as
/// `gpu::fit::fit_batch_with`).
pub fn fit_rgb_batch_with(
    ctx: &GpuContext,
    design: &Design,
    batch: RgbBatch<'_>,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
) -> Result<Vec<RgbFitResult>> {
    if design.form == Form::Normalized {
        return Err(Error::invalid("--form", "colour fits are of the scaled form"));
    }
    let m = design.len();
    let n = batch.n_fits;
    let len = CHANNELS * m * n;
    if m == 0 || batch.values.len() != len || batch.weights.is_some_and(|w| w.len() != len) {
        return Err(Error::invalid(
            "values",
            format!("expected 3 channels × {m} observations × n_fits values (and weights)"),
        ));
    }
    let config = gpu_config(config);
    let checks = check_texels(&batch, m);
    let per_fit = designs.is_some();
    let name = format!("fit-rgb-{:016x}", hash_source(design, &config, batch.weights.is_some(), per_fit));
    use Binding::*;
    let kernel = ctx.kernel(
        &name,
        || kernel_source(design, &config, batch.weights.is_some(), per_fit),
        "fit_rgb_batch",
        &[Uniform, Read, Read, Read, ReadWrite],
    )?;
    let observations = ctx.buffer_with(
        "fit observations",
        bytemuck::cast_slice(&observation_buffer(design)),
        wgpu::BufferUsages::STORAGE,
    );
    // Bound where a batch has no weights (the kernel then reads none).
    let unit_weights = unit_weights(ctx);

    let rows = CHANNELS * m;
    let per_fit_bytes = if per_fit { (16 * quads(rows)).max(32 * m) } else { 16 * quads(rows) } as u64;
    let per_tile = ((ctx.max_binding_bytes() / per_fit_bytes) as usize).clamp(1, 1 << 22);
    let mut results = Vec::with_capacity(n);
    for first in (0..n).step_by(per_tile) {
        let count = per_tile.min(n - first);
        let tile_checks = &checks[first..first + count];
        let values = upload_tile(ctx, "fit values", batch.values, n, rows, first, tile_checks, None);
        let weights = batch.weights.map(|w| upload_tile(ctx, "fit weights", w, n, rows, first, tile_checks, None));
        let own = designs.map(|d| upload_designs(ctx, d, m, first, count));
        // Straight from the mapped readback into the results.
        run_tile(
            ctx,
            &kernel,
            &values,
            weights.as_ref(),
            own.as_ref().unwrap_or(&observations),
            &unit_weights,
            count,
            RESULT_STRIDE,
            |raw| {
                results.par_extend(
                    raw.par_chunks(RESULT_STRIDE).zip(tile_checks).map(|(r, check)| to_result(r, *check, &config)),
                )
            },
        )?;
    }
    Ok(results)
}

fn to_result(r: &[f32], check: Option<usize>, config: &FitConfig) -> RgbFitResult {
    let model = FitModel::from_code(r[10] as u32);
    let n_valid = match check {
        Some(n) if n >= n_params(model) => n,
        Some(n) => return invalid(model, n),
        None => return invalid(model, 0),
    };
    let f = |i: usize| r[i] as f64;
    // JᵀJ over (σ, a_s, a_R, a_G, a_B) from its blocks; the albedos are uncoupled to each other.
    let mut jtj = [[0.0; 5]; 5];
    jtj[0][0] = f(11);
    jtj[0][1] = f(12);
    jtj[1][0] = f(12);
    jtj[1][1] = f(13);
    for c in 0..CHANNELS {
        jtj[0][2 + c] = f(14 + c);
        jtj[2 + c][0] = f(14 + c);
        jtj[1][2 + c] = f(17 + c);
        jtj[2 + c][1] = f(17 + c);
        jtj[2 + c][2 + c] = f(20 + c);
    }
    let result = RgbFitResult {
        model,
        sigma: if model == FitModel::Lambert { 0.0 } else { f(0) },
        specular: if model == FitModel::Tson { f(1) } else { 0.0 },
        albedo: [f(2), f(3), f(4)],
        k: [0.0; CHANNELS],
        cost: f(5),
        rms: 0.0,
        iterations: r[8] as u32,
        status: if r[9] as u32 == crate::constants::FIT_STATUS_ITERATION_LIMIT {
            Status::IterationLimit
        } else {
            Status::Converged
        },
        stderr: RgbStdErrors::default(),
        at_bound: Vec::new(),
        n_valid,
        bic: 0.0,
    };
    finish_rgb(result, f(6), &jtj, config)
}
