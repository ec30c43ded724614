//! Host side of `shaders/fit.wgsl`: batched fits of the scaled form on the GPU.
//!
//! The kernel is generated per design: a prelude of constants (the batch's model, solver, starts,
//! bounds and tolerances) and the observation passes, with every observation's direction-only
//! constants (computed in f64 by `Design`) folded in as literals and the loop unrolled, which is
//! what makes the passes cheap (../shared/notes/fit-kernel.md: ~5× over reading them from a
//! buffer). Designs with more than `UNROLL_MAX` observations, and passes the batch never calls,
//! are generated as loops over an observation buffer instead, to bound the shader's size.
//!
//! The host checks the input (NaN, infinite, negative weights, too few observations), tiles the
//! batch under the binding and dispatch limits, and turns the kernel's per-fit output (parameters,
//! cost, JᵀJ at the solution) into `FitResult`s: standard errors, bounds and BIC in f64.

use std::fmt::Write as _;
use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;

use super::{shaders, Binding, GpuContext, Kernel};
use crate::fit::{
    finish_from_stats, stats, Data, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Refine, Solver, Status,
    StdErrors, SIGMA_MAX,
};
use crate::model::oren_nayar::OnTerms;
use crate::{Error, Result};

/// Above this many observations the passes are loops over a buffer.
pub const UNROLL_MAX: usize = 256;
/// Floats per fit in the kernel's output (`RESULT_STRIDE` in fit.wgsl).
pub(crate) const RESULT_STRIDE: usize = 16;

/// The GPU's default solver: in f32 the plain one is both faster (1.5× the fits a second on
/// lavapipe) and more accurate than the separable one (`tson bench fit`, README).
pub const DEFAULT_SOLVER: Solver = Solver::Plain;

/// Iteration cap and step tolerance for f32: below a relative step of 1e-6 σ the passes' rounding
/// dominates, and the LM steps converge well within 30 iterations from the best start.
pub const GPU_MAX_ITERATIONS: u32 = 30;
pub const GPU_XTOL: f64 = 1e-6;
pub const GPU_FTOL: f64 = 1e-7;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FitParams {
    n_fits: u32,
    row_stride: u32,
    _pad: [u32; 2],
}

/// Which generated passes a batch calls (those are unrolled).
struct PassUse {
    sums_full_tson: bool,
    sums_full_on: bool,
    normal_tson: bool,
    normal_on: bool,
    normal_lambert: bool,
    /// The auto model's lobe probe (`probe_sums`).
    probe_sums: bool,
}

impl PassUse {
    fn of(config: &FitConfig) -> PassUse {
        let (tson, on, lambert) = match config.model {
            ModelChoice::Auto => (true, true, true),
            ModelChoice::Fixed(m) => (m == FitModel::Tson, m == FitModel::OrenNayar, m == FitModel::Lambert),
        };
        let separable = config.solver == Solver::Separable;
        PassUse {
            sums_full_tson: tson && separable,
            sums_full_on: on && separable,
            normal_tson: tson,
            normal_on: on,
            normal_lambert: lambert,
            probe_sums: config.model == ModelChoice::Auto && config.lobe_probe,
        }
    }
}

pub(crate) fn lit(x: f64) -> String {
    format!("{:e}", x as f32)
}

/// How a pass gets each observation's constants. (A loop over a module-scope constant array was
/// also measured: 100× slower on lavapipe, which copies the array per invocation.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObservationCode {
    /// One block per observation with its constants as literals (5× the buffer loop's speed).
    Unrolled,
    /// A loop over the observation storage buffer.
    Buffer,
}

/// The per-observation prelude (w, y, ts, on) and the loop or block around `body`. The design's
/// factor (1/cos θi for BRDF data) is folded into the terms: S and D are linear in them.
pub(crate) fn pass(out: &mut String, design: &Design, code: ObservationCode, body: &str) {
    let prelude_loop = "let w = weight(j);\n        let y = YS[j];\n        \
        let o0 = observation(j, 0u);\n        let o1 = observation(j, 1u);\n        \
        let ts = TsTerms(o0.x, o0.y);\n        let on = OnTerms(o0.z, o0.w, o1.x);\n";
    if code != ObservationCode::Unrolled {
        let _ = write!(out, "    for (var j = 0u; j < N_OBS; j++) {{\n        {prelude_loop}{body}    }}\n");
        return;
    }
    for (j, g) in design.geometry.iter().enumerate() {
        let f = design.factor[j];
        let _ = write!(
            out,
            "    {{\n        let w = weight({j}u);\n        let y = YS[{j}u];\n        \
             let ts = TsTerms({}, {});\n        let on = OnTerms({}, {}, {});\n{body}    }}\n",
            lit(f * g.ts.gain),
            lit(g.ts.theta_a2),
            lit(f * g.on.c),
            lit(f * g.on.e),
            lit(f * g.on.ir),
        );
    }
}

/// The value pass's S: by a branch where the batch fits both kinds of model (auto), else fixed, so
/// that the unrolled code has no branch per observation.
const SUMS_S_EITHER: &str = "        var s = 0.0;
        if (specular) { s = torrance_sparrow(ts, sigma_s); }
";
const SUMS_S_TSON: &str = "        let s = torrance_sparrow(ts, sigma_s);
";
const SUMS_S_NONE: &str = "        let s = 0.0;
";
const SUMS_VALUE: &str = "        let d = oren_nayar(on, sigma_d, INTERREFLECTION);
        t.ss += w * s * s; t.sd += w * s * d; t.dd += w * d * d;
        t.sy += w * s * y; t.dy += w * d * y; t.yy += w * y * y;
";

const SUMS_FULL_TERMS_TSON: &str = "        let s = torrance_sparrow(ts, sigma);
        let s1 = torrance_sparrow_dsigma(ts, sigma);
";
const SUMS_FULL_TERMS_ON: &str = "        let s = 0.0;
        let s1 = 0.0;
";
const SUMS_FULL: &str = "        let d = oren_nayar(on, sigma, INTERREFLECTION);
        let d1 = oren_nayar_dsigma(on, sigma, INTERREFLECTION);
        let r = xhat.x * s + xhat.y * d - y;
        t.ss += w * s * s; t.sd += w * s * d; t.dd += w * d * d;
        t.sy += w * s * y; t.dy += w * d * y; t.yy += w * y * y;
        t.s1s += w * s1 * s; t.s1d += w * s1 * d; t.d1s += w * d1 * s; t.d1d += w * d1 * d;
        t.s1s1 += w * s1 * s1; t.s1d1 += w * s1 * d1; t.d1d1 += w * d1 * d1;
        t.rr += w * r * r; t.sr += w * s * r; t.dr += w * d * r; t.s1r += w * s1 * r; t.d1r += w * d1 * r;
";

/// Multiplies and adds per observation of the plain TSON fit's normal-equation pass as generated
/// without weights (NORMAL_TSON and NORMAL_ACCUMULATE, weight 1 folded away, σ-only factors
/// computed once per pass), besides its one exp: S 2, D 3, L 3, the prediction 1, ∂/∂σ 6 (S′ from
/// S, D′ through its σ-only factors, each scaled once per pass by the parameter in front of it),
/// ∂/∂k 2, the residual 1, the cost 2, nine sums of 2. lavapipe fuses no multiply-add (its NIR
/// lowers fma to a multiply and an add), so each counts as one instruction.
pub const NORMAL_TSON_FLOPS: f64 = 38.0;

/// A normal-equation pass: its signature, what it computes once per pass (`per_pass`), and per
/// observation the prediction `pred` and the Jacobian's columns over (σ, k, a), j0 … j2 (the k
/// column is S − D scaled, also for models without k; the host picks the parameters each model
/// fits).
struct NormalPass {
    signature: &'static str,
    per_pass: &'static str,
    terms: &'static str,
}

const NORMAL_TSON: NormalPass = NormalPass {
    signature: "normal_tson(base: u32, sigma: f32, k: f32, a: f32)",
    // ∂pred/∂σ = a·k·S′ + a·(1−k)·D′: both factors in front scaled into σ-only factors.
    per_pass: "    let m = 1.0 - k;
    let ak_per_sigma3 = a * k / (sigma * sigma * sigma);
    let am_dd = oren_nayar_scaled(oren_nayar_dsigma_factors(sigma, INTERREFLECTION), a * m);
",
    terms: "        let s = torrance_sparrow(ts, sigma);
        let d = oren_nayar(on, sigma, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + oren_nayar_of(on, am_dd, INTERREFLECTION);
        let j1 = a * (s - d);
        let j2 = l;
",
};
const NORMAL_ON: NormalPass = NormalPass {
    signature: "normal_on(base: u32, sigma: f32, a: f32)",
    per_pass: "    let a_dd = oren_nayar_scaled(oren_nayar_dsigma_factors(sigma, INTERREFLECTION), a);
",
    terms: "        let d = oren_nayar(on, sigma, INTERREFLECTION);
        let pred = a * d;
        let j0 = oren_nayar_of(on, a_dd, INTERREFLECTION);
        let j1 = -pred;
        let j2 = d;
",
};
const NORMAL_LAMBERT: NormalPass = NormalPass {
    signature: "normal_lambert(base: u32, a: f32)",
    per_pass: "",
    terms: "        let pred = a * on.c;
        let j0 = 0.0;
        let j1 = 0.0;
        let j2 = on.c;
",
};
/// Without weights Σw and the count are N_OBS, set after the pass; the cost is halved there too.
const NORMAL_ACCUMULATE: &str = "        let r = pred - y;
        t.cost += w * r * r;
        if (HAS_WEIGHTS) { t.wsum += w; t.n += select(0.0, 1.0, w > 0.0); }
        t.j00 += w * j0 * j0; t.j01 += w * j0 * j1; t.j02 += w * j0 * j2;
        t.j11 += w * j1 * j1; t.j12 += w * j1 * j2; t.j22 += w * j2 * j2;
        t.g0 += w * j0 * r; t.g1 += w * j1 * r; t.g2 += w * j2 * r;
";
const NORMAL_FINISH: &str = "    t.cost *= 0.5;
    if (!HAS_WEIGHTS) { t.wsum = f32(N_OBS); t.n = f32(N_OBS); }
    return t;
";

/// The constants of a batch that both fit kernels read.
pub(crate) fn batch_constants(
    design: &Design,
    config: &FitConfig,
    has_weights: bool,
    per_fit: bool,
    by: &str,
) -> String {
    let model = match config.model {
        ModelChoice::Auto => crate::constants::FIT_MODEL_AUTO,
        ModelChoice::Fixed(f) => f.code(),
    };
    let starts: Vec<String> = config.sigma_starts.iter().map(|&s| lit(s)).collect();
    format!(
        "// ---- generated by {by} for this batch\n\
         const N_OBS: u32 = {}u;\nconst HAS_WEIGHTS: bool = {has_weights};\nconst GEOMETRY_PER_FIT: bool = {per_fit};\n\
         const INTERREFLECTION: bool = {};\nconst SIGMA_MIN: f32 = {};\nconst SIGMA_MAX: f32 = {};\n\
         const N_STARTS: u32 = {}u;\nconst STARTS = array<f32, {}>({});\nconst REFINE_ALL: bool = {};\n\
         const MAX_ITERATIONS: u32 = {}u;\nconst XTOL: f32 = {};\nconst FTOL: f32 = {};\n\
         const FIT_MODEL: u32 = {model}u;\nconst SOLVER_PLAIN: bool = {};\nconst LOBE_PROBE: bool = {};\n\n",
        design.len(),
        design.interreflection,
        lit(config.sigma_min),
        lit(SIGMA_MAX),
        starts.len(),
        starts.len(),
        starts.join(", "),
        config.refine == Refine::AllStarts,
        config.max_iterations,
        lit(config.xtol),
        lit(config.ftol),
        config.solver == Solver::Plain,
        config.lobe_probe,
    )
}

/// The observation code of the passes a batch calls: unrolled with the shared design's constants,
/// unless the design is too long or every fit has its own (near field).
pub(crate) fn hot_code(design: &Design, per_fit: bool) -> ObservationCode {
    if design.len() <= UNROLL_MAX && !per_fit {
        ObservationCode::Unrolled
    } else {
        ObservationCode::Buffer
    }
}

/// The complete WGSL module of a batch: the model, the generated prelude and passes, fit.wgsl.
/// `per_fit`: each fit reads its own observation constants (near-field geometry).
pub fn kernel_source(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> String {
    kernel_source_with(design, config, has_weights, per_fit, hot_code(design, per_fit))
}

/// `kernel_source` with the observation code of the passes the batch calls (`hot`); the others
/// are loops over the buffer.
pub fn kernel_source_with(
    design: &Design,
    config: &FitConfig,
    has_weights: bool,
    per_fit: bool,
    hot: ObservationCode,
) -> String {
    let used = PassUse::of(config);
    let code = |used: bool| if used { hot } else { ObservationCode::Buffer };
    let mut out = String::new();
    out.push_str(&batch_constants(design, config, has_weights, per_fit, "engine/src/gpu/fit.rs"));
    let _ = write!(
        out,
        "fn solve(base: u32) -> Chosen {{\n    return {}(base);\n}}\n\n",
        if config.model == ModelChoice::Auto { "fit_auto" } else { "fit_fixed" }
    );
    quad_loads(&mut out, "load_fit", design.len(), design.len(), has_weights, &|row, j| row(j));
    out.push_str(&start_sigma(config));
    // The value pass at any σ, a loop: the start scan where the design is not shared or too long
    // to unroll, and the auto model's lobe probe in batches that do not run it.
    out.push_str(
        "fn sums(base: u32, sigma_s: f32, sigma_d: f32, specular: bool) -> ValueSums {\n    var t: ValueSums;\n",
    );
    let s_code = match config.model {
        ModelChoice::Auto => SUMS_S_EITHER,
        ModelChoice::Fixed(FitModel::Tson) => SUMS_S_TSON,
        ModelChoice::Fixed(_) => SUMS_S_NONE,
    };
    pass(&mut out, design, ObservationCode::Buffer, &format!("{s_code}{SUMS_VALUE}"));
    out.push_str("    return t;\n}\n\n");
    start_passes(&mut out, design, config, has_weights, hot, used.probe_sums);
    for (name, terms, use_it) in [
        ("sums_full_tson", SUMS_FULL_TERMS_TSON, used.sums_full_tson),
        ("sums_full_on", SUMS_FULL_TERMS_ON, used.sums_full_on),
    ] {
        let _ = writeln!(out, "fn {name}(base: u32, sigma: f32, xhat: vec2<f32>) -> Sums {{\n    var t: Sums;");
        pass(&mut out, design, code(use_it), &format!("{terms}{SUMS_FULL}"));
        out.push_str("    return t;\n}\n\n");
    }
    for (p, use_it) in
        [(NORMAL_TSON, used.normal_tson), (NORMAL_ON, used.normal_on), (NORMAL_LAMBERT, used.normal_lambert)]
    {
        let _ = writeln!(out, "fn {} -> Normal {{\n    var t: Normal;\n{}", p.signature, p.per_pass);
        pass(&mut out, design, code(use_it), &format!("{}{NORMAL_ACCUMULATE}", p.terms));
        let _ = writeln!(out, "{NORMAL_FINISH}}}\n");
    }
    shaders::with_model(&(out + shaders::FIT_COMMON + shaders::FIT_KERNEL))
}

/// `start_sigma(i)`: start i's σ as a chain of selects (indexing the constant array STARTS at run
/// time makes lavapipe copy the array, lane by lane, at every use).
fn start_sigma(config: &FitConfig) -> String {
    let mut out = String::from("fn start_sigma(i: u32) -> f32 {\n    var sigma = STARTS[0];\n");
    for k in 1..config.sigma_starts.len() {
        let _ = writeln!(out, "    sigma = select(sigma, STARTS[{k}], i == {k}u);");
    }
    out.push_str("    return sigma;\n}\n\n");
    out
}

/// A start's σ as the kernel holds it (an f32 literal).
fn start_at(config: &FitConfig, i: usize) -> f64 {
    config.sigma_starts[i] as f32 as f64
}

/// A literal that is 0 where the value is below f32's normal range (as the device's f32 exp
/// would have it), so that the term can be left out.
fn normal_f32(x: f64) -> f64 {
    if (x as f32).abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}

/// The start scan's passes, `start_sums(base, specular)` (S and D at every start's σ) and
/// `probe_sums(base, sigma_d)` (S at every start's σ, D at `sigma_d`), each one pass over the
/// observations for all starts. With the design's constants folded in (`hot` unrolled), S and D at
/// a start's σ are literals computed in f64 here: per observation that leaves a multiply-add per
/// start for Σw·S·y, one per Oren–Nayar term for all the starts' Σw·D·y, and no exp; without
/// weights ΣS², ΣSD and ΣD² at the starts are literals too.
/// Otherwise both run the loop pass `sums` at each start. Returns the multiplies and adds that the
/// unrolled `start_sums` runs per fit with `specular` (None for the loop).
fn start_passes(
    out: &mut String,
    design: &Design,
    config: &FitConfig,
    has_weights: bool,
    hot: ObservationCode,
    probe: bool,
) -> Option<usize> {
    let n = config.sigma_starts.len();
    let loop_version = |out: &mut String, name: &str, sigma_d: &str, specular: &str| {
        let _ = write!(
            out,
            "fn {name} -> array<ValueSums, N_STARTS> {{\n    var all: array<ValueSums, N_STARTS>;\n    \
             for (var i = 0u; i < N_STARTS; i++) {{\n        let sigma = start_sigma(i);\n        \
             all[i] = sums(base, sigma, {sigma_d}, {specular});\n    }}\n    return all;\n}}\n\n"
        );
    };
    if hot != ObservationCode::Unrolled {
        loop_version(out, "start_sums(base: u32, specular: bool)", "sigma", "specular");
        loop_version(out, "probe_sums(base: u32, sigma_d: f32)", "sigma_d", "true");
        return None;
    }
    // Each `x += a * b` a multiply and an add (this adapter fuses none), w·y one more with weights.
    let mut flops = 0;
    let m = design.len();
    let s_at = |i: usize, j: usize| normal_f32(design.factor[j] * design.geometry[j].ts.value(start_at(config, i)));
    let d_at = |i: usize, j: usize| {
        normal_f32(design.factor[j] * design.geometry[j].on.value(start_at(config, i), design.interreflection))
    };
    // Per start, the sums that are literals without weights (or variables with them).
    let fixed_sum = |f: &dyn Fn(usize) -> f64| lit((0..m).map(f).sum::<f64>());

    // start_sums: S and D at each start. D is linear in an observation's terms: D_ij = Σ_k t_k(j)
    // u_k(i), with t = f·(c, e[, ir]) the observation's and u_k(i) the σ-only factors at start i
    // (Oren–Nayar's value for a unit term), so Σw·D·y at every start comes from one sum Σw·t_k·y
    // per term, and with weights Σw·D² from the sums of their products.
    let unit =
        [OnTerms { c: 1.0, e: 0.0, ir: 0.0 }, OnTerms { c: 0.0, e: 1.0, ir: 0.0 }, OnTerms { c: 0.0, e: 0.0, ir: 1.0 }];
    let n_terms = if design.interreflection { 3 } else { 2 };
    let t_at = |k: usize, j: usize| {
        let on = &design.geometry[j].on;
        normal_f32(design.factor[j] * [on.c, on.e, on.ir][k])
    };
    let u_at = |k: usize, i: usize| unit[k].value(start_at(config, i), design.interreflection);
    let pairs: Vec<(usize, usize)> = (0..n_terms).flat_map(|k| (k..n_terms).map(move |l| (k, l))).collect();
    out.push_str("fn start_sums(base: u32, specular: bool) -> array<ValueSums, N_STARTS> {\n    var yy = 0.0;\n");
    for k in 0..n_terms {
        let _ = writeln!(out, "    var ty{k} = 0.0;");
    }
    if has_weights {
        for &(k, l) in &pairs {
            let _ = writeln!(out, "    var tt{k}{l} = 0.0;");
        }
    }
    for i in 0..n {
        let _ = writeln!(out, "    var sy{i} = 0.0;");
        if has_weights {
            let _ = writeln!(out, "    var ss{i} = 0.0; var sd{i} = 0.0;");
        }
    }
    for j in 0..m {
        let _ = write!(
            out,
            "    {{\n        let w = weight({j}u);\n        let wy = w * YS[{j}u];\n        yy += wy * YS[{j}u];\n"
        );
        flops += 2 + usize::from(has_weights);
        for k in (0..n_terms).filter(|&k| t_at(k, j) != 0.0) {
            let _ = writeln!(out, "        ty{k} += {} * wy;", lit(t_at(k, j)));
            flops += 2;
        }
        if has_weights {
            for &(k, l) in pairs.iter().filter(|&&(k, l)| t_at(k, j) * t_at(l, j) != 0.0) {
                let _ = writeln!(out, "        tt{k}{l} += {} * w;", lit(t_at(k, j) * t_at(l, j)));
                flops += 2;
            }
        }
        for i in 0..n {
            let (sv, dv) = (s_at(i, j), d_at(i, j));
            if sv != 0.0 {
                let _ = writeln!(out, "        if (specular) {{ sy{i} += {} * wy; }}", lit(sv));
                flops += 2;
                if has_weights {
                    let _ = writeln!(
                        out,
                        "        if (specular) {{ ss{i} += {} * w; sd{i} += {} * w; }}",
                        lit(sv * sv),
                        lit(sv * dv)
                    );
                    flops += 4;
                }
            }
        }
        out.push_str("    }\n");
    }
    out.push_str("    return array<ValueSums, N_STARTS>(\n");
    for i in 0..n {
        // Σw·D·y = Σ_k u_k·(Σw·t_k·y); with weights Σw·D² = Σ_kl u_k·u_l·(Σw·t_k·t_l).
        let dy: Vec<String> = (0..n_terms).map(|k| format!("{} * ty{k}", lit(u_at(k, i)))).collect();
        flops += 2 * n_terms - 1;
        let (ss, sd, dd) = if has_weights {
            let dd: Vec<String> = pairs
                .iter()
                .map(|&(k, l)| format!("{} * tt{k}{l}", lit(if k == l { 1.0 } else { 2.0 } * u_at(k, i) * u_at(l, i))))
                .collect();
            flops += 2 * pairs.len() - 1;
            (format!("ss{i}"), format!("sd{i}"), dd.join(" + "))
        } else {
            (
                fixed_sum(&|j| s_at(i, j) * s_at(i, j)),
                fixed_sum(&|j| s_at(i, j) * d_at(i, j)),
                fixed_sum(&|j| d_at(i, j) * d_at(i, j)),
            )
        };
        let _ = writeln!(out, "        ValueSums({ss}, {sd}, {dd}, sy{i}, {}, yy),", dy.join(" + "));
    }
    out.push_str("    );\n}\n\n");

    // probe_sums: S at each start, D at sigma_d (shared by the starts).
    if !probe {
        loop_version(out, "probe_sums(base: u32, sigma_d: f32)", "sigma_d", "true");
        return Some(flops);
    }
    out.push_str("fn probe_sums(base: u32, sigma_d: f32) -> array<ValueSums, N_STARTS> {\n    var yy = 0.0; var dd = 0.0; var dy = 0.0;\n");
    for i in 0..n {
        let _ = writeln!(out, "    var sy{i} = 0.0; var sd{i} = 0.0;");
        if has_weights {
            let _ = writeln!(out, "    var ss{i} = 0.0;");
        }
    }
    for (j, g) in design.geometry.iter().enumerate() {
        let _ = write!(
            out,
            "    {{\n        let w = weight({j}u);\n        let y = YS[{j}u];\n        \
             let d = oren_nayar(OnTerms({}, {}, {}), sigma_d, INTERREFLECTION);\n        \
             let wd = w * d;\n        let wy = w * y;\n        yy += wy * y;\n        dd += wd * d;\n        dy += wd * y;\n",
            lit(design.factor[j] * g.on.c),
            lit(design.factor[j] * g.on.e),
            lit(design.factor[j] * g.on.ir),
        );
        for i in 0..n {
            let sv = s_at(i, j);
            if sv != 0.0 {
                let _ = writeln!(out, "        sy{i} += {} * wy; sd{i} += {} * wd;", lit(sv), lit(sv));
                if has_weights {
                    let _ = writeln!(out, "        ss{i} += {} * w;", lit(sv * sv));
                }
            }
        }
        out.push_str("    }\n");
    }
    out.push_str("    return array<ValueSums, N_STARTS>(\n");
    for i in 0..n {
        let ss = if has_weights { format!("ss{i}") } else { fixed_sum(&|j| s_at(i, j) * s_at(i, j)) };
        let _ = writeln!(out, "        ValueSums({ss}, sd{i}, dd, sy{i}, dy, yy),");
    }
    out.push_str("    );\n}\n\n");
    Some(flops)
}

/// Multiplies and adds per fit of the start scan of the kernel `kernel_source` generates for this
/// batch (`tson bench`'s operation count), or None where its passes are loops.
pub fn start_scan_flops(design: &Design, config: &FitConfig, has_weights: bool) -> Option<usize> {
    start_passes(
        &mut String::new(),
        design,
        config,
        has_weights,
        hot_code(design, false),
        PassUse::of(config).probe_sums,
    )
}

/// Observation constants for the loop passes, the design's factor f folded in (as `pass` does):
/// [f·gain, θa², f·c, f·e] and [f·ir, 0, 0, 0].
pub(crate) fn observation_buffer(design: &Design) -> Vec<[f32; 4]> {
    design
        .geometry
        .iter()
        .zip(&design.factor)
        .flat_map(|(g, &f)| {
            [
                [f * g.ts.gain, g.ts.theta_a2, f * g.on.c, f * g.on.e].map(|x| x as f32),
                [(f * g.on.ir) as f32, 0.0, 0.0, 0.0],
            ]
        })
        .collect()
}

/// The configuration's GPU form: f32 tolerances and the GPU iteration cap (`GPU_*`).
pub fn gpu_config(config: &FitConfig) -> FitConfig {
    FitConfig {
        max_iterations: config.max_iterations.min(GPU_MAX_ITERATIONS),
        xtol: config.xtol.max(GPU_XTOL),
        ftol: config.ftol.max(GPU_FTOL),
        ..config.clone()
    }
}

/// A batch of fits in observation-major order: value j of fit i at `j * n_fits + i` (an image of
/// a capture set is one observation of every texel), weights in the same layout.
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    pub n_fits: usize,
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
}

/// Fit-major values (fit i at `[i·m, (i+1)·m)`) in observation-major order.
pub fn observation_major(values: &[f32], m: usize) -> Vec<f32> {
    let n = values.len() / m.max(1);
    let mut out = vec![0f32; values.len()];
    out.par_chunks_mut(n.max(1)).enumerate().for_each(|(j, row)| {
        for (i, v) in row.iter_mut().enumerate() {
            *v = values[i * m + j];
        }
    });
    out
}

/// Per fit of `first .. first + count`: the number of valid observations, or None if a value or
/// weight is invalid (as `fit::Data::n_valid`).
fn check_fits(batch: &Batch<'_>, m: usize, first: usize, count: usize) -> Vec<Option<usize>> {
    let n = batch.n_fits;
    let mut checks = vec![Some(0usize); count];
    checks.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        let first = first + c * 4096;
        for j in 0..m {
            for (o, check) in chunk.iter_mut().enumerate() {
                let idx = j * n + first + o;
                let w = batch.weights.map_or(1.0, |w| w[idx]);
                let y = batch.values[idx];
                *check = match *check {
                    Some(_) if !w.is_finite() || w < 0.0 || (w > 0.0 && !y.is_finite()) => None,
                    Some(k) if w > 0.0 => Some(k + 1),
                    other => other,
                };
            }
        }
    });
    checks
}

/// Each fit's own design, for batches whose fits see different directions (near-field capture
/// sets): fit i's design (same length, form and interreflection as the batch's).
pub type FitDesigns<'a> = &'a (dyn Fn(usize) -> Design + Sync);

/// The per-fit observation constants of fits `first .. first + count`, in the kernel's layout
/// (observation-major: vector `2·(j·count + i) + half`).
pub(crate) fn upload_designs(
    ctx: &GpuContext,
    designs: FitDesigns<'_>,
    m: usize,
    first: usize,
    count: usize,
) -> wgpu::Buffer {
    let per_fit: Vec<Vec<[f32; 4]>> =
        (first..first + count).into_par_iter().map(|i| observation_buffer(&designs(i))).collect();
    ctx.buffer_filled("fit observations per fit", (count * m * 2 * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        let mut row = vec![[0f32; 4]; 2 * count];
        for j in 0..m {
            for (i, obs) in per_fit.iter().enumerate() {
                row[2 * i] = obs[2 * j];
                row[2 * i + 1] = obs[2 * j + 1];
            }
            let at = j * count * 32..(j + 1) * count * 32;
            view.slice(at).copy_from_slice(bytemuck::cast_slice(&row));
        }
    })
}

/// Fits a batch on the GPU. `config` is used through `gpu_config`. The scaled forms only: the
/// normalized form is a handful of points and runs on the CPU.
pub fn fit_batch(ctx: &GpuContext, design: &Design, batch: Batch<'_>, config: &FitConfig) -> Result<Vec<FitResult>> {
    fit_batch_with(ctx, design, batch, None, config)
}

/// `fit_batch`, each fit with its own design where `designs` is given (`design` then only gives
/// the batch's length, form and interreflection).
pub fn fit_batch_with(
    ctx: &GpuContext,
    design: &Design,
    batch: Batch<'_>,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
) -> Result<Vec<FitResult>> {
    if design.form == Form::Normalized {
        return Err(Error::invalid("--form", "the normalized form is fitted on the CPU (use --backend cpu)"));
    }
    let m = design.len();
    let n = batch.n_fits;
    if m == 0 || batch.values.len() != n * m || batch.weights.is_some_and(|w| w.len() != n * m) {
        return Err(Error::invalid("values", format!("expected n_fits × {m} values (and weights)")));
    }
    let config = gpu_config(&config.clone());

    let per_fit = designs.is_some();
    let name = format!("fit-{:016x}", hash_source(design, &config, batch.weights.is_some(), per_fit));
    let source = || kernel_source(design, &config, batch.weights.is_some(), per_fit);
    use Binding::*;
    let kernel = ctx.kernel(&name, source, "fit_batch", &[Uniform, Read, Read, Read, ReadWrite])?;
    let observations = ctx.buffer_with(
        "fit observations",
        bytemuck::cast_slice(&observation_buffer(design)),
        wgpu::BufferUsages::STORAGE,
    );
    let unit_weights = unit_weights(ctx);

    // Tiles: a tile's values (and weights, and per-fit constants) within one binding, its fits
    // within one 2-D dispatch.
    let per_fit_bytes = if per_fit { 32 * m } else { 16 * quads(m) } as u64;
    let per_tile = ((ctx.max_binding_bytes() / per_fit_bytes) as usize).clamp(1, 1 << 22);
    let mut results = Vec::with_capacity(n);
    for first in (0..n).step_by(per_tile) {
        let count = per_tile.min(n - first);
        // The tile's own block in quads, written straight into the mapped upload buffer.
        // Without weights, copied as it is and checked on the way (one pass over the data); where
        // that finds a value not finite or far from unit magnitude, or with weights, each fit is
        // checked and the tile uploaded again: invalid fits as zeros (reported as invalid), NaN
        // under weight 0 as 0, fits far from unit magnitude divided by their power of two.
        let plain = if batch.weights.is_none() {
            upload_plain(ctx, "fit values", batch.values, n, m, first, count)
        } else {
            None
        };
        let (values, tile_checks, tile_scales) = match plain {
            Some(values) => (values, vec![Some(m); count], None),
            None => {
                let checks = check_fits(&batch, m, first, count);
                let scales = fit_scales(&batch, m, first, count);
                let scales = scales.iter().any(|&s| s != 1.0).then_some(scales);
                (upload_tile(ctx, "fit values", batch.values, n, m, first, &checks, scales.as_deref()), checks, scales)
            }
        };
        let tile_scales = tile_scales.as_deref();
        let weights = batch.weights.map(|w| upload_tile(ctx, "fit weights", w, n, m, first, &tile_checks, None));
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
                let tile = raw.par_chunks(RESULT_STRIDE).zip(&tile_checks).enumerate().map(|(i, (r, check))| {
                    let (mut result, rank_deficient) = to_result(r, *check, design.form, &config);
                    if let Some(s) = tile_scales {
                        crate::fit::rescale(&mut result, s[i]);
                    }
                    if rank_deficient {
                        // Columns parallel in exact arithmetic leave pivots of f32 rounding size in
                        // the kernel's JᵀJ, and so do columns f64 still tells apart (directions at
                        // 89.9°): the final statistics are taken again in f64 at the GPU's
                        // parameters, as the CPU takes them (rare: 2 fits of some 1,800 in the GPU
                        // tests: duplicated directions, directions at 89.9°).
                        let fit = first + i;
                        let own = designs.map(|d| d(fit));
                        let values: Vec<f64> = (0..m).map(|j| f64::from(batch.values[j * n + fit])).collect();
                        let weights: Option<Vec<f64>> =
                            batch.weights.map(|w| (0..m).map(|j| f64::from(w[j * n + fit])).collect());
                        crate::fit::finish(
                            own.as_ref().unwrap_or(design),
                            Data { values: &values, weights: weights.as_deref() },
                            &mut result,
                            &config,
                        );
                    }
                    result
                });
                results.par_extend(tile)
            },
        )?;
    }

    Ok(results)
}

/// Per fit of `first .. first + count`, the power of two its values are divided by
/// (`fit::data_scale`).
fn fit_scales(batch: &Batch<'_>, m: usize, first: usize, count: usize) -> Vec<f64> {
    let n = batch.n_fits;
    let mut largest = vec![0f64; count];
    largest.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        let first = first + c * 4096;
        for j in 0..m {
            for (o, l) in chunk.iter_mut().enumerate() {
                let idx = j * n + first + o;
                let (y, w) = (batch.values[idx], batch.weights.map_or(1.0, |w| w[idx]));
                if w > 0.0 && y.is_finite() {
                    *l = l.max(y.abs() as f64);
                }
            }
        }
    });
    largest.into_iter().map(crate::fit::scale_for).collect()
}

/// The magnitudes of `values` as two integers, on the bits of |v| (which order as the values
/// do): the largest, and the smallest nonzero one less one (zero wraps to u32::MAX, out of the
/// minimum's way). Two reductions the compiler vectorizes, where a test per value does not.
fn magnitudes(values: &[f32]) -> (u32, u32) {
    values.iter().fold((0u32, u32::MAX), |(largest, smallest), v| {
        let bits = v.to_bits() & 0x7fff_ffff;
        (largest.max(bits), smallest.min(bits.wrapping_sub(1)))
    })
}

/// Whether values of these `magnitudes` can be fitted as they are: every one finite, and zero or
/// within [2⁻²⁰, 2²⁰] (`fit::data_scale` leaves them unscaled).
fn plain_magnitudes((largest, smallest): (u32, u32)) -> bool {
    let (low, high) = ((1.0f32 / 1_048_576.0).to_bits(), 1_048_576f32.to_bits());
    largest <= high && (smallest == u32::MAX || smallest + 1 >= low)
}

/// A tile's rows (observations, or channels × observations) on the device are in quads: four
/// rows interleaved, row r of fit i at 4·((r / 4)·count + i) + r % 4 (the last quad's missing
/// rows 0), so that an invocation reads four values of its fit in one vector load. lavapipe
/// reads a storage buffer lane by lane, a branch per lane and per component: four values a read
/// halved the fit kernel's copy of its values (23 % of its time → 12 %, sampled with perf).
pub(crate) fn quads(rows: usize) -> usize {
    rows.div_ceil(4)
}

/// The generated `fn {name}(i: u32)` that copies fit i's values (and weights) from their quads
/// into the private arrays YS (and WS): `element(row, j)` is the WGSL of entry j's value, `row(r)`
/// the WGSL of row r, for kernels whose entries gather several rows (a colour's channels).
/// Unrolled up to `UNROLL_MAX` observations; beyond, a loop of scalar reads over j, in which
/// `element` is called for entry 0 and its row r stands for row r + j.
pub(crate) fn quad_loads(
    out: &mut String,
    name: &str,
    m: usize,
    rows: usize,
    has_weights: bool,
    element: &dyn Fn(&dyn Fn(usize) -> String, usize) -> String,
) {
    let _ = writeln!(out, "const N_QUADS: u32 = {}u;\n\nfn {name}(i: u32) {{\n    let n = params.n_fits;", quads(rows));
    let arrays: &[(&str, &str)] =
        if has_weights { &[("values", "YS"), ("weights", "WS")] } else { &[("values", "YS")] };
    for &(buffer, array) in arrays {
        if m <= UNROLL_MAX {
            let prefix = &buffer[..1];
            for q in 0..quads(rows) {
                let _ = writeln!(out, "    let {prefix}{q} = {buffer}[{q}u * n + i];");
            }
            let row = |r: usize| format!("{prefix}{}.{}", r / 4, ["x", "y", "z", "w"][r % 4]);
            for j in 0..m {
                let _ = writeln!(out, "    {array}[{j}u] = {};", element(&row, j));
            }
        } else {
            // Entry j's rows at run time: the element's row r stands for row r + j.
            let row = |r: usize| format!("{buffer}[({r}u + j) / 4u * n + i][({r}u + j) % 4u]");
            let _ = writeln!(
                out,
                "    for (var j = 0u; j < N_OBS; j++) {{\n        {array}[j] = {};\n    }}",
                element(&row, 0)
            );
        }
    }
    out.push_str("}\n\n");
}

/// Bound as the weights where a batch has none (the kernel then reads none): one quad.
pub(crate) fn unit_weights(ctx: &GpuContext) -> wgpu::Buffer {
    ctx.buffer_with("fit unit weights", bytemuck::cast_slice(&[1f32; 4]), wgpu::BufferUsages::STORAGE)
}

/// Fits per piece of a quad that one thread interleaves (4 rows of it fit in L1).
const PIECE: usize = 1024;

/// Fills a tile's mapped buffer (`count` fits, `rows` rows) in quads on all cores, a piece of a
/// quad at a time: `row(r, fits, out)` writes row r's values of the tile's fits `fits` to `out`
/// and returns a T; the T are combined by `fold`, from `identity`.
fn write_quads<T: Send>(
    view: &mut wgpu::BufferViewMut,
    count: usize,
    rows: usize,
    row: impl Fn(usize, std::ops::Range<usize>, &mut [f32]) -> T + Sync,
    identity: impl Fn() -> T + Sync + Send,
    fold: impl Fn(T, T) -> T + Sync + Send,
) -> T {
    let mut pieces = Vec::new();
    for (q, super::MappedRow(mut rest)) in super::write_rows(view, count * 16, quads(rows)).into_iter().enumerate() {
        for start in (0..count).step_by(PIECE) {
            let len = PIECE.min(count - start);
            let (piece, tail) = rest.split_at(len * 16);
            pieces.push((q, start, super::MappedRow(piece)));
            rest = tail;
        }
    }
    pieces
        .into_par_iter()
        .map(|(q, start, super::MappedRow(mut out))| {
            let len = out.len() / 16;
            let mut four = [[0f32; PIECE]; 4];
            let mut acc = identity();
            for (r, values) in four.iter_mut().enumerate().filter(|(r, _)| 4 * q + r < rows) {
                acc = fold(acc, row(4 * q + r, start..start + len, &mut values[..len]));
            }
            let mut quad = [[0f32; 4]; PIECE];
            for (i, v) in quad[..len].iter_mut().enumerate() {
                *v = [four[0][i], four[1][i], four[2][i], four[3][i]];
            }
            out.copy_from_slice(bytemuck::cast_slice(&quad[..len]));
            acc
        })
        .reduce(&identity, &fold)
}

/// The fits `first .. first + count` of an observation-major array with `rows` rows of `n`
/// values, uploaded as they are (in quads) on all cores, each piece checked as it is copied:
/// the buffer if every value is plain (`plain_magnitudes`), else None.
fn upload_plain(
    ctx: &GpuContext,
    label: &str,
    src: &[f32],
    n: usize,
    rows: usize,
    first: usize,
    count: usize,
) -> Option<wgpu::Buffer> {
    let mut range = (0u32, u32::MAX);
    let buffer = ctx.buffer_filled(label, (count * quads(rows) * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        range = write_quads(
            view,
            count,
            rows,
            |r, fits, out| {
                let piece = &src[r * n + first + fits.start..r * n + first + fits.end];
                out.copy_from_slice(piece);
                magnitudes(piece)
            },
            || (0u32, u32::MAX),
            |a, b| (a.0.max(b.0), a.1.min(b.1)),
        );
    });
    plain_magnitudes(range).then_some(buffer)
}

/// Uploads the fits `first .. first + checks.len()` of an observation-major array with `rows`
/// rows of `n` values (observations, or channels × observations) as the tile's own block in
/// quads, written straight into the mapped buffer, each fit divided by its `scales` entry where
/// given. Invalid fits (`checks` None) are uploaded as zeros (and reported as invalid), NaN under
/// weight 0 becomes 0.
#[allow(clippy::too_many_arguments)]
pub(crate) fn upload_tile(
    ctx: &GpuContext,
    label: &str,
    src: &[f32],
    n: usize,
    rows: usize,
    first: usize,
    checks: &[Option<usize>],
    scales: Option<&[f64]>,
) -> wgpu::Buffer {
    let count = checks.len();
    let any_invalid = checks.iter().any(Option::is_none);
    ctx.buffer_filled(label, (count * quads(rows) * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        write_quads(
            view,
            count,
            rows,
            |r, fits, out| {
                let row = &src[r * n + first + fits.start..r * n + first + fits.end];
                let checks = &checks[fits.clone()];
                let valid = |v: f32, c: &Option<usize>| v.is_finite() && c.is_some();
                if let Some(s) = scales {
                    for (((o, &v), c), &s) in out.iter_mut().zip(row).zip(checks).zip(&s[fits]) {
                        *o = if valid(v, c) { (v as f64 / s) as f32 } else { 0.0 };
                    }
                } else if any_invalid || row.iter().any(|v| !v.is_finite()) {
                    for ((o, &v), c) in out.iter_mut().zip(row).zip(checks) {
                        *o = if valid(v, c) { v } else { 0.0 };
                    }
                } else {
                    out.copy_from_slice(row);
                }
            },
            || (),
            |(), ()| (),
        );
    })
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn run_tile<R>(
    ctx: &GpuContext,
    kernel: &Arc<Kernel>,
    values: &wgpu::Buffer,
    weights: Option<&wgpu::Buffer>,
    observations: &wgpu::Buffer,
    unit_weights: &wgpu::Buffer,
    count: usize,
    stride: usize,
    consume: impl FnOnce(&[f32]) -> R,
) -> Result<R> {
    let (x, y, row_stride) = ctx.dispatch_2d(count as u32);
    let params = FitParams { n_fits: count as u32, row_stride, _pad: [0; 2] };
    let params_buf = ctx.buffer_with("fit params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
    let size = (count * stride * 4) as u64;
    let results = ctx.output_buffer("fit results", size);
    let encoder = kernel.dispatch(
        ctx,
        &[&params_buf, values, weights.unwrap_or(unit_weights), observations, &results],
        (x, y, 1),
    );
    ctx.read_output(encoder, &results, size, |bytes| consume(bytemuck::cast_slice(bytes)))
}

/// The kernel's output of one fit as a `FitResult`, and whether its JᵀJ is rank-deficient to f32
/// precision (see `fit_batch_with`).
fn to_result(r: &[f32], check: Option<usize>, form: Form, config: &FitConfig) -> (FitResult, bool) {
    let model = FitModel::from_code(r[8] as u32);
    let p = model.n_params(form);
    let n_valid = match check {
        Some(n) if n >= p.max(1) => n,
        Some(n) => return (FitResult::invalid(model, n), false),
        None => return (FitResult::invalid(model, 0), false),
    };
    let mut result = FitResult {
        model,
        sigma: if model == FitModel::Lambert { 0.0 } else { r[0] as f64 },
        k: if model == FitModel::Tson { r[1] as f64 } else { 0.0 },
        scale: r[2] as f64,
        cost: 0.0,
        rms: 0.0,
        iterations: r[6] as u32,
        status: if r[7] as u32 == crate::constants::FIT_STATUS_ITERATION_LIMIT {
            Status::IterationLimit
        } else {
            Status::Converged
        },
        stderr: StdErrors::default(),
        at_bound: Vec::new(),
        n_valid,
        bic: 0.0,
    };
    // JᵀJ over (σ, k, a), reordered to the model's fitted parameters.
    let full = [[r[9], r[10], r[11]], [r[10], r[12], r[13]], [r[11], r[13], r[14]]];
    let columns: &[usize] = match model {
        FitModel::Tson => &[0, 1, 2],
        FitModel::OrenNayar => &[0, 2],
        FitModel::Lambert => &[2],
    };
    let mut stats = stats::Stats { cost: r[3] as f64, weight_sum: r[4] as f64, ..Default::default() };
    for (a, &i) in columns.iter().enumerate() {
        for (b, &j) in columns.iter().enumerate() {
            stats.jtj[a][b] = full[i][j] as f64;
        }
    }
    finish_from_stats(&mut result, &stats, form, config);
    let fitted = model.fitted_params(form);
    let free: Vec<usize> = (0..fitted.len()).filter(|&i| !result.at_bound.contains(&fitted[i])).collect();
    // (Where the f64 test already found it singular, as for all-zero texels, there is nothing to redo.)
    let rank_deficient = result.status != Status::Singular
        && !free.is_empty()
        && stats::smallest_unit_pivot(&stats.jtj, &free) < stats::F32_PIVOT_MIN;
    (result, rank_deficient)
}

/// A key for the kernel cache: everything `kernel_source` depends on.
pub(crate) fn hash_source(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for (g, f) in design.geometry.iter().zip(&design.factor) {
        for x in [g.ts.gain, g.ts.theta_a2, g.on.c, g.on.e, g.on.ir, *f] {
            (x as f32).to_bits().hash(&mut h);
        }
    }
    design.interreflection.hash(&mut h);
    format!("{:?}", config).hash(&mut h);
    has_weights.hash(&mut h);
    per_fit.hash(&mut h);
    h.finish()
}

/// The fit kernel alone on one tile of a batch (`time_kernel`).
pub struct KernelTiming {
    /// Best of the repeats, the data already on the device, nothing read back.
    pub seconds: f64,
    /// Per fit of the tile, in order: the normal-equation passes the kernel ran for it (LM trial
    /// points, accepted or not, and final passes).
    pub normal_passes: Vec<u32>,
}

/// Times the fit kernel alone on one tile of a batch: what a kernel-level throughput figure is
/// measured on (`tson bench`).
pub fn time_kernel(
    ctx: &GpuContext,
    design: &Design,
    batch: Batch<'_>,
    config: &FitConfig,
    repeats: usize,
) -> Result<KernelTiming> {
    let m = design.len();
    let config = gpu_config(config);
    let name = format!("fit-{:016x}", hash_source(design, &config, batch.weights.is_some(), false));
    use Binding::*;
    let kernel = ctx.kernel(
        &name,
        || kernel_source(design, &config, batch.weights.is_some(), false),
        "fit_batch",
        &[Uniform, Read, Read, Read, ReadWrite],
    )?;
    let per_tile = ((ctx.max_binding_bytes() / (16 * quads(m) as u64)) as usize).clamp(1, 1 << 22);
    let count = per_tile.min(batch.n_fits);
    let checks = vec![Some(m); count];
    let values = upload_tile(ctx, "fit values", batch.values, batch.n_fits, m, 0, &checks, None);
    let observations = ctx.buffer_with(
        "fit observations",
        bytemuck::cast_slice(&observation_buffer(design)),
        wgpu::BufferUsages::STORAGE,
    );
    let unit = unit_weights(ctx);
    let (x, y, row_stride) = ctx.dispatch_2d(count as u32);
    let params = FitParams { n_fits: count as u32, row_stride, _pad: [0; 2] };
    let params_buf = ctx.buffer_with("fit params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
    let size = (count * RESULT_STRIDE * 4) as u64;
    let results = ctx.output_buffer("fit results", size);
    let buffers = [&params_buf, &values, &unit, &observations, &results];
    let mut best = f64::INFINITY;
    for r in 0..=repeats {
        let started = std::time::Instant::now();
        let encoder = kernel.dispatch(ctx, &buffers, (x, y, 1));
        ctx.queue.submit([encoder.finish()]);
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        if r > 0 {
            best = best.min(started.elapsed().as_secs_f64());
        }
    }
    let encoder = kernel.dispatch(ctx, &buffers, (x, y, 1));
    let normal_passes = ctx.read_output(encoder, &results, size, |bytes| {
        bytemuck::cast_slice::<u8, f32>(bytes).chunks(RESULT_STRIDE).map(|r| r[15] as u32).collect()
    })?;
    Ok(KernelTiming { seconds: best, normal_passes })
}

#[cfg(test)]
mod tests {
    use super::{magnitudes, plain_magnitudes};

    fn plain(values: &[f32]) -> bool {
        plain_magnitudes(magnitudes(values))
    }

    #[test]
    fn values_are_uploaded_as_they_are_only_when_finite_and_near_unit_magnitude() {
        let ordinary = [1.0f32, -3.5, 0.0, -0.0, 1_048_576.0, 1.0 / 1_048_576.0, 0.25];
        assert!(plain(&ordinary));
        for odd in [
            1e-30f32,
            -1e30,
            2_000_000.0,
            f32::MIN_POSITIVE / 4.0,
            1.0 / 2_000_000.0,
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            let mut v = ordinary.to_vec();
            v.insert(3, odd);
            assert!(!plain(&v), "{odd:e}");
        }
        // Pieces combine as the whole does.
        let (a, b) = (magnitudes(&[0.5, 2.0]), magnitudes(&[1e-25, 0.0]));
        assert!(!plain_magnitudes((a.0.max(b.0), a.1.min(b.1))));
        assert!(plain(&[]));
        assert!(plain(&[0.0; 9]));
    }
}
