//! The colour fit kernel (`shaders/fit_rgb.wgsl`): σ and the specular weight shared by the
//! channels, the albedo per channel (`fit::rgb` is the f64 twin). Its passes are described and
//! generated as the single-channel kernel's (`codegen`), over vec3 weights and values, and its
//! batches run through the same compiled kernel, upload layout and tiles (`batch`, `layout`).

use std::fmt::Write as _;

use rayon::prelude::*;

use super::batch::{fits_per_tile, CompiledFit, KernelOf, TileKernels, Weighting};
use super::codegen::{
    acc, acc3, batch_constants, call, dot3, hot_code, lane_sum, let_, lit_expr, oren_nayar_dsigma_factors,
    oren_nayar_factors, oren_nayar_of, quad_loads, quads, torrance_sparrow_dsigma_of, torrance_sparrow_exponent_scale,
    torrance_sparrow_of, v, v3, Expr, Loads, ObservationCode, Ops, Pass, Stmt,
};
use super::gpu_config;
use super::layout::{
    fit_in_mask_pieces, upload_designs, upload_masked_channels, upload_masks_as_weights, upload_plain, upload_tile,
    upload_weights, FitDesigns, MaskCounts, Order, Source,
};
use crate::fit::rgb::{finish_rgb, invalid, n_params, RgbFitResult, RgbStdErrors, CHANNELS};
use crate::fit::{Design, FitConfig, FitModel, Form, ModelChoice, Status};
use crate::gpu::{shaders, GpuContext};
use crate::{Error, Result};

/// Floats per texel in the kernel's output (`RESULT_STRIDE` in fit_rgb.wgsl).
const RESULT_STRIDE: usize = 32;
/// Where a fit's result holds its count of valid observations (σ, a_s, a_R, a_G, a_B, cost, Σw, n, …: shaders/fit_rgb.wgsl `write_result`).
const N_VALID_AT: usize = 7;

/// A batch of colour texels: value of channel c, observation j, texel i at
/// `(c·m + j)·n_fits + i` (each channel's observation-major block in turn); weights likewise.
#[derive(Clone, Copy, Debug)]
pub struct RgbBatch<'a> {
    pub n_fits: usize,
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
}

fn w() -> Expr {
    Expr::Weight(3)
}

/// Σw and the count of valid (observation, channel) pairs with weights; without, both 3·N_OBS,
/// set after the pass.
fn counts() -> Stmt {
    let valid = call(
        "select",
        vec![v3("vec3<f32>(0.0)"), v3("vec3<f32>(1.0)"), w().greater(v3("vec3<f32>(0.0)"))],
        Ops::default(),
        3,
    );
    Stmt::Weighted(vec![acc("wsum", Expr::WeightSum), acc("n", dot3(valid, v3("vec3<f32>(1.0)")))])
}

fn counts_unweighted() -> Vec<Stmt> {
    vec![Stmt::Unweighted(vec![
        Stmt::Assign("t.wsum".into(), v("f32(3u * N_OBS)")),
        Stmt::Assign("t.n".into(), v("f32(3u * N_OBS)")),
    ])]
}

/// Per-channel value sums at σ (S only where `specular`).
fn rgb_sums_pass(interreflection: bool) -> Pass {
    let (s, d, y) = (|| v("s"), || v("d"), || v3("y"));
    Pass {
        signature: "rgb_sums(sigma: f32, specular: bool)".into(),
        returns: "RgbSums",
        per_pass: vec![
            let_("ts_scale", torrance_sparrow_exponent_scale(v("sigma"))),
            let_("d_factors", oren_nayar_factors(v("sigma"), interreflection)),
        ],
        body: vec![
            Stmt::Var("s".into(), lit_expr(0.0)),
            Stmt::If("specular", vec![Stmt::Assign("s".into(), torrance_sparrow_of(v("ts"), v("ts_scale")))]),
            let_("d", oren_nayar_of(v("on"), v("d_factors"), interreflection)),
            acc3("ss", w() * s() * s()),
            acc3("sd", w() * s() * d()),
            acc3("dd", w() * d() * d()),
            acc3("sy", w() * s() * y()),
            acc3("dy", w() * d() * y()),
            acc3("yy", w() * y() * y()),
        ],
        finish: vec![],
    }
}

/// Cost and normal equations at (σ, a_s, a): over p = (σ, a_s) the 2×2 block, over p and the
/// albedos the 2×3 block, the albedo block's diagonal, and the gradient (fit_rgb.wgsl, RgbNormal).
fn rgb_normal_pass(interreflection: bool) -> Pass {
    let ir = interreflection;
    let (s, d, j0, wr) = (|| v("s"), || v("d"), || v3("j0"), || v3("wr"));
    Pass {
        signature: "rgb_normal(sigma: f32, x: vec4<f32>)".into(),
        returns: "RgbNormal",
        per_pass: vec![
            let_("ts_scale", torrance_sparrow_exponent_scale(v("sigma"))),
            let_("inv_sigma3", lit_expr(1.0) / (v("sigma") * v("sigma") * v("sigma"))),
            let_("d_factors", oren_nayar_factors(v("sigma"), ir)),
            let_("dd_factors", oren_nayar_dsigma_factors(v("sigma"), ir)),
        ],
        body: vec![
            let_("s", torrance_sparrow_of(v("ts"), v("ts_scale"))),
            let_("s1", torrance_sparrow_dsigma_of(s(), v("ts"), v("inv_sigma3"))),
            let_("d", oren_nayar_of(v("on"), v("d_factors"), ir)),
            let_("d1", oren_nayar_of(v("on"), v("dd_factors"), ir)),
            let_("r", v("x.x") * s() + v3("x.yzw") * d() - v3("y")),
            let_("j0", v("x.x") * v("s1") + v3("x.yzw") * v("d1")),
            let_("wr", w() * v3("r")),
            acc("cost", lit_expr(0.5) * dot3(wr(), v3("r"))),
            counts(),
            acc("pp00", dot3(w() * j0(), j0())),
            acc("pp01", s() * dot3(w(), j0())),
            acc("pp11", s() * s() * Expr::WeightSum),
            acc3("pa0", w() * j0() * d()),
            acc3("pa1", w() * s() * d()),
            acc3("aa", w() * d() * d()),
            acc("gp0", dot3(wr(), j0())),
            acc("gp1", s() * lane_sum("wr")),
            acc3("ga", wr() * d()),
        ],
        finish: counts_unweighted(),
    }
}

/// Lambert's cost and normal equations at the albedos a (f·L is D's weight c).
fn rgb_lambert_normal_pass() -> Pass {
    Pass {
        signature: "rgb_lambert_normal(a: vec3<f32>)".into(),
        returns: "RgbNormal",
        per_pass: vec![],
        body: vec![
            let_("l", v("on.c")),
            let_("r", v3("a") * v("l") - v3("y")),
            let_("wr", w() * v3("r")),
            acc("cost", lit_expr(0.5) * dot3(v3("wr"), v3("r"))),
            counts(),
            acc3("aa", w() * v("l") * v("l")),
            acc3("ga", v3("wr") * v("l")),
        ],
        finish: counts_unweighted(),
    }
}

/// The colour kernel's observation passes, by name.
#[cfg(test)]
pub(crate) fn passes(interreflection: bool) -> [(&'static str, Pass); 3] {
    [
        ("rgb_sums", rgb_sums_pass(interreflection)),
        ("rgb_normal", rgb_normal_pass(interreflection)),
        ("rgb_lambert_normal", rgb_lambert_normal_pass()),
    ]
}

/// The complete WGSL module of a colour batch (with its weights given where `has_weights`).
pub fn kernel_source(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> String {
    kernel_source_with(design, config, Weighting::of(has_weights), per_fit)
}

/// `kernel_source` with its weighting.
pub fn kernel_source_with(design: &Design, config: &FitConfig, weighting: Weighting, per_fit: bool) -> String {
    let has_weights = weighting != Weighting::Unweighted;
    let unroll = hot_code(design, per_fit);
    let (uses_lambert, uses_lm) = match config.model {
        ModelChoice::Auto => (true, true),
        ModelChoice::Fixed(m) => (m == FitModel::Lambert, m != FitModel::Lambert),
    };
    let mut out = batch_constants(design, config, has_weights, per_fit);
    let _ = writeln!(out, "const WEIGHTS_BOUND: bool = {};\n", weighting == Weighting::Given);
    let _ = write!(
        out,
        "fn solve() -> RgbChosen {{\n    return {};\n}}\n\n",
        if config.model == ModelChoice::Auto { "rgb_fit_auto()" } else { "rgb_fit_model(FIT_MODEL)" }
    );
    let m = design.len();
    let loads = match weighting {
        Weighting::Unweighted => Loads::Values,
        Weighting::Given => Loads::Weights,
        Weighting::Masked => Loads::MaskedChannels,
    };
    quad_loads(&mut out, "load_texel", m, 3 * m, loads, &|row, j| {
        format!("vec3<f32>({}, {}, {})", row(j), row(m + j), row(2 * m + j))
    });
    let code = |used: bool| if used { unroll } else { ObservationCode::Buffer };
    let ir = design.interreflection;
    rgb_sums_pass(ir).write(&mut out, design, code(uses_lm), has_weights);
    rgb_normal_pass(ir).write(&mut out, design, code(uses_lm), has_weights);
    rgb_lambert_normal_pass().write(&mut out, design, code(uses_lambert), has_weights);
    shaders::with_model(&(out + shaders::FIT_COMMON + shaders::FIT_RGB_KERNEL))
}

/// Per texel: the valid (observation, channel) pairs and the captures with all three channels
/// valid, or None if a value or weight is invalid or a channel has no valid observation (as
/// `fit::rgb::fit_rgb_model`), for the texels `first .. first + count`.
fn check_texels(source: &Source<'_>, m: usize, first: usize, count: usize) -> Vec<Option<(usize, usize)>> {
    (first..first + count)
        .into_par_iter()
        .map(|k| {
            let i = source.column(k);
            let mut total = 0;
            for c in 0..CHANNELS {
                let mut valid = 0;
                for j in 0..m {
                    let idx = source.at(c * m + j, i);
                    let w = source.weight(idx);
                    let y = source.values[idx];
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
            let captures =
                (0..m).filter(|&j| (0..CHANNELS).all(|c| source.weight(source.at(c * m + j, i)) > 0.0)).count();
            Some((total, captures))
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
    let m = design.len();
    let n = batch.n_fits;
    let len = CHANNELS * m * n;
    if m == 0 || batch.values.len() != len || batch.weights.is_some_and(|w| w.len() != len) {
        return Err(Error::invalid(
            "values",
            format!("expected 3 channels × {m} observations × n_fits values (and weights)"),
        ));
    }
    let source = Source {
        values: batch.values,
        weights: batch.weights,
        n,
        order: Order::ObservationMajor,
        subset: None,
        masked_nonfinite: false,
    };
    fit_rgb_source(ctx, design, &source, designs, config, &|r| r)
}

/// Compiles the colour kernels that a capture set's colour fit runs for this design (as
/// `gpu::fit::prepare`).
pub fn prepare_rgb(
    ctx: &GpuContext,
    design: &Design,
    config: &FitConfig,
    per_fit: bool,
    has_weights: bool,
) -> Result<()> {
    let config = gpu_config(config);
    for &weighting in Weighting::of_capture_set(has_weights) {
        let name = format!("colour fit ({weighting:?})");
        compile(ctx, design, &config, weighting, per_fit)?.warm_up(ctx, quads(3 * design.len()), N_VALID_AT, &name)?;
    }
    Ok(())
}

fn compile(
    ctx: &GpuContext,
    design: &Design,
    config: &FitConfig,
    weighting: Weighting,
    per_fit: bool,
) -> Result<CompiledFit> {
    let of = KernelOf {
        name: match weighting {
            Weighting::Unweighted | Weighting::Given => "fit-rgb",
            Weighting::Masked => "fit-rgb-masked",
        },
        entry_point: "fit_rgb_batch",
        result_stride: RESULT_STRIDE,
        design,
        config,
        has_weights: weighting != Weighting::Unweighted,
        per_fit,
    };
    CompiledFit::new(ctx, &of, || kernel_source_with(design, config, weighting, per_fit))
}

/// Fits colour texels in which a value that is not finite is a masked observation (as
/// `gpu::fit::fit_batch_masked`): the texels with every value valid run in the kernel without
/// weights, the others in the kernel with 0/1 weights carried by the values
/// (`Weighting::Masked`); each result is kept as `keep` makes it.
#[allow(clippy::too_many_arguments)]
pub fn fit_rgb_batch_masked<R: Send>(
    ctx: &GpuContext,
    design: &Design,
    n_fits: usize,
    values: &[f32],
    order: Order,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
    keep: &(dyn Fn(RgbFitResult) -> R + Sync),
) -> Result<Vec<R>> {
    let m = design.len();
    if m == 0 || values.len() != CHANNELS * m * n_fits {
        return Err(Error::invalid("values", format!("expected 3 channels × {m} observations × n_fits values")));
    }
    order.check(m, CHANNELS)?;
    fit_in_mask_pieces(ctx, values, n_fits, CHANNELS * m, order, designs, |source, designs| {
        fit_rgb_source(ctx, design, source, designs, config, keep)
    })
}

fn fit_rgb_source<R: Send>(
    ctx: &GpuContext,
    design: &Design,
    source: &Source<'_>,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
    keep: &(dyn Fn(RgbFitResult) -> R + Sync),
) -> Result<Vec<R>> {
    if design.form == Form::Normalized {
        return Err(Error::invalid("--form", "colour fits are of the scaled form"));
    }
    let m = design.len();
    let n = source.fits();
    let config = gpu_config(config);
    let per_fit = designs.is_some();
    let weighting = Weighting::of_source(source);
    let mut kernels = TileKernels::new(weighting, |weighting| compile(ctx, design, &config, weighting, per_fit))?;
    let rows = CHANNELS * m;
    // Each tile's upload buffers filled again by the next tile.
    let _recycling = ctx.recycling();
    let per_tile = fits_per_tile(ctx, if per_fit { (16 * quads(rows)).max(32 * m) } else { 16 * quads(rows) });
    let mut results = Vec::with_capacity(n);
    for first in (0..n).step_by(per_tile) {
        let count = per_tile.min(n - first);
        let upload_started = std::time::Instant::now();
        // Without weights, copied as it is and checked on the way (every texel then has every
        // value valid); masked by its values that are not finite, likewise, masked values written
        // as `codegen::MASKED` and counted in one pass, or, where a valid value is above 2²⁰
        // (it could be taken for the mask), with their 0/1 weights in the weights' buffer. Where the plain copy finds a
        // value not finite or far from unit magnitude, or with weights given, each texel is
        // checked and the tile uploaded again, invalid texels as zeros.
        let fused = match weighting {
            Weighting::Unweighted => upload_plain(ctx, "fit values", source, rows, first, count)
                .map(|values| (values, None, vec![Some((rows, m)); count])),
            Weighting::Masked => {
                let (v, w, counts) = match upload_masked_channels(ctx, source, m, CHANNELS, first, count) {
                    Some((v, counts)) => (v, None, counts),
                    None => {
                        let (v, w, counts) = upload_masks_as_weights(ctx, source, m, CHANNELS, first, count);
                        (v, Some(w), counts)
                    }
                };
                Some((v, w, counts.iter().map(mask_check).collect()))
            }
            Weighting::Given => None,
        };
        let (values, weights, checks) = match fused {
            Some(uploaded) => uploaded,
            None => {
                let checks = check_texels(source, m, first, count);
                // The uploads need only which texels are valid.
                let valid: Vec<Option<usize>> = checks.iter().map(|c| c.map(|(pairs, _)| pairs)).collect();
                let values = upload_tile(ctx, "fit values", source, rows, first, &valid, None);
                let weights =
                    (weighting != Weighting::Unweighted).then(|| upload_weights(ctx, source, rows, first, &valid));
                (values, weights, checks)
            }
        };
        let own = designs.map(|d| upload_designs(ctx, &|k| d(first + k), m, 0, count));
        crate::stages::add("fit: check and upload", upload_started.elapsed().as_secs_f64());
        let kernel = kernels.for_tile(weights.is_some())?;
        let kernel_started = std::time::Instant::now();
        let mut results_s = 0.0;
        kernel.run_tile(ctx, &values, weights.as_deref(), own.as_deref(), count, |raw| {
            let results_started = std::time::Instant::now();
            results.par_extend(
                raw.par_chunks(RESULT_STRIDE).zip(&checks).map(|(r, check)| keep(to_result(r, *check, &config))),
            );
            results_s = results_started.elapsed().as_secs_f64();
        })?;
        crate::stages::add("fit: kernel and readback", kernel_started.elapsed().as_secs_f64() - results_s);
        crate::stages::add("fit: statistics", results_s);
    }
    Ok(results)
}

/// A masked texel's check from its counts: its valid (observation, channel) pairs and complete
/// captures, or None where a channel has no valid observation.
fn mask_check(n: &MaskCounts) -> Option<(usize, usize)> {
    n.per_channel.iter().all(|&c| c > 0).then(|| (n.per_channel.iter().map(|&c| c as usize).sum(), n.complete as usize))
}

fn to_result(r: &[f32], check: Option<(usize, usize)>, config: &FitConfig) -> RgbFitResult {
    let model = FitModel::from_code(r[10] as u32);
    let (n_valid, n_valid_captures) = match check {
        Some((n, captures)) if n >= n_params(model) => (n, captures),
        Some((n, captures)) => return invalid(model, n, captures),
        None => return invalid(model, 0, 0),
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
        n_valid_captures,
        bic: 0.0,
    };
    finish_rgb(result, f(6), &jtj, config)
}
