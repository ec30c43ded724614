//! The single-channel fit kernel (`shaders/fit.wgsl`): its generated passes and module, and the
//! batch run that checks the input, tiles it, and turns each fit's output (parameters, cost, JᵀJ
//! at the solution) into a `FitResult` — standard errors, bounds and BIC in f64.
//!
//! The passes a batch calls are unrolled over its design's observations with their constants as
//! literals (`codegen`); passes it never calls, and every pass of a design with more than
//! `UNROLL_MAX` observations, are loops over the observation buffer, to bound the module's size.

use std::fmt::Write as _;

use rayon::prelude::*;

use super::batch::{fits_per_tile, CompiledFit, KernelOf, TileKernels, Weighting};
use super::codegen::{
    acc, add_to, batch_constants, call, hot_code, let_, lit, lit_expr, neg, oren_nayar_dsigma_factors,
    oren_nayar_factors, oren_nayar_of, oren_nayar_scaled, quad_loads, quads, torrance_sparrow_dsigma_of,
    torrance_sparrow_exponent_scale, torrance_sparrow_of, v, write_all, Expr, Loads, ObservationCode, Ops, Pass,
    PassOps, Stmt,
};
use super::layout::{
    check_fits, fit_in_mask_pieces, fit_scales, upload_designs, upload_masked, upload_plain, upload_tile,
    upload_weights, FitDesigns, Order, Source,
};
use super::{gpu_config, Batch};
use crate::fit::stats::{self, smallest_unit_pivot, F32_PIVOT_MIN};
use crate::fit::StdErrors;
use crate::fit::{finish_from_stats, Data, Design, FitConfig, FitModel, FitResult, Form, ModelChoice, Solver, Status};
use crate::gpu::{shaders, GpuContext};
use crate::model::oren_nayar::OnTerms;
use crate::{Error, Result};

/// Floats per fit in the kernel's output (`RESULT_STRIDE` in fit.wgsl).
pub(crate) const RESULT_STRIDE: usize = 16;
/// Where a fit's result holds its count of valid observations (σ, k, a, cost, Σw, n, …: shaders/fit.wgsl `write_result`).
const N_VALID_AT: usize = 5;

/// Which generated passes a batch calls (those are unrolled).
pub(crate) struct PassUse {
    sums_full_tson: bool,
    sums_full_on: bool,
    normal_tson: bool,
    normal_on: bool,
    normal_lambert: bool,
    /// The auto model's lobe probe (`probe_sums`).
    probe_sums: bool,
}

impl PassUse {
    pub(crate) fn of(config: &FitConfig) -> PassUse {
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

/// The Torrance–Sparrow terms of the current observation.
fn ts() -> Expr {
    v("ts")
}

/// Its Oren–Nayar terms.
fn on() -> Expr {
    v("on")
}

/// The observation's root weight √w (the kernel loads √w and √w·y, `codegen::quad_loads`): the
/// passes scale S and D by it, once per observation, and every sum of products of scaled rows is
/// then the weighted sum. 1, and left out, in a batch without weights.
fn w() -> Expr {
    Expr::Weight(1)
}

/// The accumulation of a normal-equation pass at one observation, its rows scaled by the root
/// weight (`w`): the residual, ½Σw·r² (halved after the pass), and JᵀJ, Jᵀr over (σ, k, a) from
/// the prediction `pred` and the columns j0, j1, j2.
fn normal_accumulate() -> Vec<Stmt> {
    let mut s = vec![let_("r", v("pred") - v("y")), acc("cost", v("r") * v("r"))];
    for (a, b) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)] {
        s.push(acc(&format!("j{a}{b}"), v(&format!("j{a}")) * v(&format!("j{b}"))));
    }
    for a in 0..3 {
        s.push(acc(&format!("g{a}"), v(&format!("j{a}")) * v("r")));
    }
    s
}

/// Halves the cost; Σw and the count of valid observations: taken at the load with weights,
/// both N_OBS without.
fn normal_finish() -> Vec<Stmt> {
    vec![
        Stmt::Assign("t.cost".into(), lit_expr(0.5) * v("t.cost")),
        Stmt::Weighted(vec![Stmt::Assign("t.wsum".into(), v("FIT_WSUM")), Stmt::Assign("t.n".into(), v("FIT_N"))]),
        Stmt::Unweighted(vec![
            Stmt::Assign("t.wsum".into(), v("f32(N_OBS)")),
            Stmt::Assign("t.n".into(), v("f32(N_OBS)")),
        ]),
    ]
}

/// A normal-equation pass of `model`: per observation the prediction and the Jacobian's columns
/// over (σ, k, a), j0 … j2 (the k column is S − D scaled, also for models without k; the host
/// picks the parameters each model fits). What depends on the parameters only is computed once per
/// pass: S's exponent scale, D's σ-only factors, and ∂/∂σ's factors already scaled by the
/// parameters in front of them.
pub(crate) fn normal_pass(model: FitModel, interreflection: bool) -> Pass {
    let ir = interreflection;
    let (signature, per_pass, terms) = match model {
        FitModel::Tson => (
            "normal_tson(base: u32, sigma: f32, k: f32, a: f32)",
            vec![
                let_("m", lit_expr(1.0) - v("k")),
                let_("ak_per_sigma3", v("a") * v("k") / (v("sigma") * v("sigma") * v("sigma"))),
                let_("am_dd", oren_nayar_scaled(oren_nayar_dsigma_factors(v("sigma"), ir), v("a") * v("m"))),
                let_("ts_scale", torrance_sparrow_exponent_scale(v("sigma"))),
                let_("d_factors", oren_nayar_factors(v("sigma"), ir)),
            ],
            vec![
                let_("s", w() * torrance_sparrow_of(ts(), v("ts_scale"))),
                let_("d", w() * oren_nayar_of(on(), v("d_factors"), ir)),
                let_("l", v("k") * v("s") + v("m") * v("d")),
                let_("pred", v("a") * v("l")),
                // ∂pred/∂σ = a·k·S′ + a·(1−k)·D′, each from its σ-only factor scaled once per pass
                // (S′ from the scaled S is scaled already).
                let_(
                    "j0",
                    torrance_sparrow_dsigma_of(v("s"), ts(), v("ak_per_sigma3"))
                        + w() * oren_nayar_of(on(), v("am_dd"), ir),
                ),
                let_("j1", v("a") * (v("s") - v("d"))),
                let_("j2", v("l")),
            ],
        ),
        FitModel::OrenNayar => (
            "normal_on(base: u32, sigma: f32, a: f32)",
            vec![
                let_("a_dd", oren_nayar_scaled(oren_nayar_dsigma_factors(v("sigma"), ir), v("a"))),
                let_("d_factors", oren_nayar_factors(v("sigma"), ir)),
            ],
            vec![
                let_("d", w() * oren_nayar_of(on(), v("d_factors"), ir)),
                let_("pred", v("a") * v("d")),
                let_("j0", w() * oren_nayar_of(on(), v("a_dd"), ir)),
                let_("j1", neg(v("pred"))),
                let_("j2", v("d")),
            ],
        ),
        FitModel::Lambert => (
            "normal_lambert(base: u32, a: f32)",
            vec![],
            vec![
                let_("c", w() * v("on.c")),
                let_("pred", v("a") * v("c")),
                let_("j0", lit_expr(0.0)),
                let_("j1", lit_expr(0.0)),
                let_("j2", v("c")),
            ],
        ),
    };
    Pass {
        signature: signature.into(),
        returns: "Normal",
        per_pass,
        body: [terms, normal_accumulate()].concat(),
        finish: normal_finish(),
    }
}

/// The six value sums of S and D at one observation (S, D and y scaled by the root weight).
fn value_sums() -> Vec<Stmt> {
    let (s, d, y) = (|| v("s"), || v("d"), || v("y"));
    vec![
        acc("ss", s() * s()),
        acc("sd", s() * d()),
        acc("dd", d() * d()),
        acc("sy", s() * y()),
        acc("dy", d() * y()),
        acc("yy", y() * y()),
    ]
}

/// The value pass at any σ (S at `sigma_s`, D at `sigma_d`), a loop: the start scan where the
/// design is not shared or too long to unroll, and the auto model's lobe probe in batches that do
/// not run it. S by a branch where the batch fits both kinds of model (auto), else fixed.
fn sums_pass(model: ModelChoice, interreflection: bool) -> Pass {
    let s = match model {
        ModelChoice::Auto => vec![
            Stmt::Var("s".into(), lit_expr(0.0)),
            Stmt::If("specular", vec![Stmt::Assign("s".into(), w() * torrance_sparrow_of(ts(), v("ts_scale")))]),
        ],
        ModelChoice::Fixed(FitModel::Tson) => vec![let_("s", w() * torrance_sparrow_of(ts(), v("ts_scale")))],
        ModelChoice::Fixed(_) => vec![let_("s", lit_expr(0.0))],
    };
    Pass {
        signature: "sums(base: u32, sigma_s: f32, sigma_d: f32, specular: bool)".into(),
        returns: "ValueSums",
        per_pass: vec![
            let_("ts_scale", torrance_sparrow_exponent_scale(v("sigma_s"))),
            let_("d_factors", oren_nayar_factors(v("sigma_d"), interreflection)),
        ],
        body: [s, vec![let_("d", w() * oren_nayar_of(on(), v("d_factors"), interreflection))], value_sums()].concat(),
        finish: vec![],
    }
}

/// The separable solver's full pass at σ (`sums_full_tson`, or `sums_full_on` with S = 0): the
/// value sums, those with ∂/∂σ, and the residual sums at the last accepted linear parameters x̂,
/// from which cost and gradient follow accurately in f32 (shaders/fit.wgsl, `Sums`).
pub(crate) fn sums_full_pass(tson: bool, interreflection: bool) -> Pass {
    let ir = interreflection;
    let s = if tson {
        vec![
            let_("s", w() * torrance_sparrow_of(ts(), v("ts_scale"))),
            let_("s1", torrance_sparrow_dsigma_of(v("s"), ts(), v("inv_sigma3"))),
        ]
    } else {
        vec![let_("s", lit_expr(0.0)), let_("s1", lit_expr(0.0))]
    };
    let terms = vec![
        let_("d", w() * oren_nayar_of(on(), v("d_factors"), ir)),
        let_("d1", w() * oren_nayar_of(on(), v("dd_factors"), ir)),
        let_("r", v("xhat.x") * v("s") + v("xhat.y") * v("d") - v("y")),
    ];
    let mut sums = value_sums();
    for (name, a, b) in [
        ("s1s", "s1", "s"),
        ("s1d", "s1", "d"),
        ("d1s", "d1", "s"),
        ("d1d", "d1", "d"),
        ("s1s1", "s1", "s1"),
        ("s1d1", "s1", "d1"),
        ("d1d1", "d1", "d1"),
        ("rr", "r", "r"),
        ("sr", "s", "r"),
        ("dr", "d", "r"),
        ("s1r", "s1", "r"),
        ("d1r", "d1", "r"),
    ] {
        sums.push(acc(name, v(a) * v(b)));
    }
    Pass {
        signature: format!(
            "{}(base: u32, sigma: f32, xhat: vec2<f32>)",
            if tson { "sums_full_tson" } else { "sums_full_on" }
        ),
        returns: "Sums",
        per_pass: vec![
            let_("ts_scale", torrance_sparrow_exponent_scale(v("sigma"))),
            let_("inv_sigma3", lit_expr(1.0) / (v("sigma") * v("sigma") * v("sigma"))),
            let_("d_factors", oren_nayar_factors(v("sigma"), ir)),
            let_("dd_factors", oren_nayar_dsigma_factors(v("sigma"), ir)),
        ],
        body: [s, terms, sums].concat(),
        finish: vec![],
    }
}

/// The complete WGSL module of a batch (with its weights given where `has_weights`): the model,
/// the generated prelude and passes, fit.wgsl. `per_fit`: each fit reads its own observation
/// constants (near-field geometry).
pub fn kernel_source(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> String {
    kernel_source_with(design, config, Weighting::of(has_weights), per_fit, hot_code(design, per_fit))
}

/// `kernel_source` with its weighting, and the observation code of the passes the batch calls
/// (`hot`); the others are loops over the buffer.
pub fn kernel_source_with(
    design: &Design,
    config: &FitConfig,
    weighting: Weighting,
    per_fit: bool,
    hot: ObservationCode,
) -> String {
    let used = PassUse::of(config);
    let code = |used: bool| if used { hot } else { ObservationCode::Buffer };
    let ir = design.interreflection;
    let has_weights = weighting != Weighting::Unweighted;
    let mut out = batch_constants(design, config, has_weights, per_fit);
    let _ = writeln!(out, "const WEIGHTS_BOUND: bool = {};\n", weighting == Weighting::Given);
    let _ = write!(
        out,
        "fn solve(base: u32) -> Chosen {{\n    return {}(base);\n}}\n\n",
        if config.model == ModelChoice::Auto { "fit_auto" } else { "fit_fixed" }
    );
    // The solver is named here, not chosen by a constant in the kernel: the driver inlines every
    // call before it drops a branch that a constant rules out, and the other solver's copy of the
    // unrolled start scan was as much compiling again.
    let _ = write!(
        out,
        "fn solver(base: u32, model: u32, only_start: u32) -> Chosen {{\n    return {};\n}}\n\n",
        match config.solver {
            Solver::Plain => "plain(base, model, REFINE_ALL, only_start)",
            Solver::Separable => "separable(base, model == FIT_MODEL_TSON, REFINE_ALL, only_start)",
        }
    );
    let loads = match weighting {
        Weighting::Unweighted => Loads::Values,
        Weighting::Given => Loads::RootWeights,
        Weighting::Masked => Loads::MaskedValues,
    };
    quad_loads(&mut out, "load_fit", design.len(), design.len(), loads, &|row, j| row(j));
    out.push_str(&start_sigma(config));
    sums_pass(config.model, ir).write(&mut out, design, ObservationCode::Buffer, has_weights);
    start_passes(&mut out, design, config, has_weights, hot, used.probe_sums);
    sums_full_pass(true, ir).write(&mut out, design, code(used.sums_full_tson), has_weights);
    sums_full_pass(false, ir).write(&mut out, design, code(used.sums_full_on), has_weights);
    for (model, use_it) in [
        (FitModel::Tson, used.normal_tson),
        (FitModel::OrenNayar, used.normal_on),
        (FitModel::Lambert, used.normal_lambert),
    ] {
        normal_pass(model, ir).write(&mut out, design, code(use_it), has_weights);
    }
    shaders::with_model(&(out + shaders::FIT_COMMON + shaders::FIT_KERNEL))
}

/// What the kernel of a batch runs per fit, as generated: its start scan's operations (None where
/// the scan is a loop of value passes), and one normal-equation pass of each model it fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelOps {
    pub start_scan: Option<Ops>,
    pub normal_tson: PassOps,
    pub normal_on: PassOps,
}

/// The operations of the kernel `kernel_source` generates for this batch (what `tson bench`
/// counts the kernel's work by).
pub fn kernel_ops(design: &Design, config: &FitConfig, has_weights: bool) -> KernelOps {
    let hot = hot_code(design, false);
    let ir = design.interreflection;
    KernelOps {
        start_scan: start_passes(&mut String::new(), design, config, has_weights, hot, PassUse::of(config).probe_sums),
        normal_tson: normal_pass(FitModel::Tson, ir).ops(has_weights),
        normal_on: normal_pass(FitModel::OrenNayar, ir).ops(has_weights),
    }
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
/// weights ΣS², ΣSD and ΣD² at the starts are literals too. Otherwise both run the loop pass
/// `sums` at each start. Returns what the unrolled `start_sums` runs per fit with `specular`
/// (None for the loop).
fn start_passes(
    out: &mut String,
    design: &Design,
    config: &FitConfig,
    has_weights: bool,
    hot: ObservationCode,
    probe: bool,
) -> Option<Ops> {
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
    let m = design.len();
    let s_at = |i: usize, j: usize| normal_f32(design.factor[j] * design.geometry[j].ts.value(start_at(config, i)));
    let d_at = |i: usize, j: usize| {
        normal_f32(design.factor[j] * design.geometry[j].on.value(start_at(config, i), design.interreflection))
    };
    // Per start, the sums that are literals without weights (or variables with them).
    let fixed_sum = |f: &dyn Fn(usize) -> f64| lit_expr((0..m).map(f).sum::<f64>());
    // The root weight w and the weight w2 = w·w; the values are loaded scaled by w.
    let weight_of = |j: usize| {
        Stmt::Weighted(vec![
            let_("w", call("weight", vec![v(&format!("{j}u"))], Ops::default(), 1)),
            let_("w2", v("w") * v("w")),
        ])
    };
    let w2 = || v("w2");
    let value_of = |j: usize| v(&format!("YS[{j}u]"));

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
    let mut declared = vec!["yy".to_string()];
    declared.extend((0..n_terms).map(|k| format!("ty{k}")));
    if has_weights {
        declared.extend(pairs.iter().map(|&(k, l)| format!("tt{k}{l}")));
    }
    for i in 0..n {
        declared.push(format!("sy{i}"));
        if has_weights {
            declared.extend([format!("ss{i}"), format!("sd{i}")]);
        }
    }
    let mut scan = Vec::new();
    let mut ops = Ops::default();
    out.push_str("fn start_sums(base: u32, specular: bool) -> array<ValueSums, N_STARTS> {\n");
    for name in &declared {
        let _ = writeln!(out, "    var {name} = 0.0;");
    }
    for j in 0..m {
        let mut body = vec![weight_of(j), let_("wy", w() * value_of(j)), add_to("yy", value_of(j) * value_of(j))];
        for k in (0..n_terms).filter(|&k| t_at(k, j) != 0.0) {
            body.push(add_to(&format!("ty{k}"), lit_expr(t_at(k, j)) * v("wy")));
        }
        body.push(Stmt::Weighted(
            pairs
                .iter()
                .filter(|&&(k, l)| t_at(k, j) * t_at(l, j) != 0.0)
                .map(|&(k, l)| add_to(&format!("tt{k}{l}"), lit_expr(t_at(k, j) * t_at(l, j)) * w2()))
                .collect(),
        ));
        // The starts' specular sums in one branch per observation: the driver's passes take
        // longer over many small blocks than over few large ones.
        let mut specular = Vec::new();
        for i in (0..n).filter(|&i| s_at(i, j) != 0.0) {
            let (sv, dv) = (s_at(i, j), d_at(i, j));
            specular.push(add_to(&format!("sy{i}"), lit_expr(sv) * v("wy")));
            specular.push(Stmt::Weighted(vec![
                add_to(&format!("ss{i}"), lit_expr(sv * sv) * w2()),
                add_to(&format!("sd{i}"), lit_expr(sv * dv) * w2()),
            ]));
        }
        if !specular.is_empty() {
            body.push(Stmt::If("specular", specular));
        }
        scan.push(body);
    }
    for body in &scan {
        out.push_str("    {\n");
        write_all(out, body, "        ", has_weights, "w");
        out.push_str("    }\n");
        ops += super::codegen::cost_of(body, has_weights);
    }
    out.push_str("    return array<ValueSums, N_STARTS>(\n");
    for i in 0..n {
        // Σw·D·y = Σ_k u_k·(Σw·t_k·y); with weights Σw·D² = Σ_kl u_k·u_l·(Σw·t_k·t_l).
        let sum = |terms: Vec<Expr>| terms.into_iter().reduce(|a, b| a + b).expect("a term");
        let dy = sum((0..n_terms).map(|k| lit_expr(u_at(k, i)) * v(&format!("ty{k}"))).collect());
        let (ss, sd, dd) = if has_weights {
            let scale = |k: usize, l: usize| if k == l { 1.0 } else { 2.0 } * u_at(k, i) * u_at(l, i);
            let dd = sum(pairs.iter().map(|&(k, l)| lit_expr(scale(k, l)) * v(&format!("tt{k}{l}"))).collect());
            (v(&format!("ss{i}")), v(&format!("sd{i}")), dd)
        } else {
            (
                fixed_sum(&|j| s_at(i, j) * s_at(i, j)),
                fixed_sum(&|j| s_at(i, j) * d_at(i, j)),
                fixed_sum(&|j| d_at(i, j) * d_at(i, j)),
            )
        };
        let fields = [ss, sd, dd, v(&format!("sy{i}")), dy, v("yy")].map(|e| e.wgsl(has_weights));
        for (_, cost) in &fields {
            ops += *cost;
        }
        let text: Vec<&str> = fields.iter().map(|(t, _)| t.as_str()).collect();
        let _ = writeln!(out, "        ValueSums({}),", text.join(", "));
    }
    out.push_str("    );\n}\n\n");

    // probe_sums: S at each start, D at sigma_d (shared by the starts).
    if !probe {
        loop_version(out, "probe_sums(base: u32, sigma_d: f32)", "sigma_d", "true");
        return Some(ops);
    }
    out.push_str("fn probe_sums(base: u32, sigma_d: f32) -> array<ValueSums, N_STARTS> {\n");
    out.push_str("    let d_factors = oren_nayar_factors(sigma_d, INTERREFLECTION);\n    var yy = 0.0;\n    var dd = 0.0;\n    var dy = 0.0;\n");
    for i in 0..n {
        let _ = writeln!(out, "    var sy{i} = 0.0;\n    var sd{i} = 0.0;");
        if has_weights {
            let _ = writeln!(out, "    var ss{i} = 0.0;");
        }
    }
    for (j, g) in design.geometry.iter().enumerate() {
        let f = design.factor[j];
        let terms = v(&format!("OnTerms({}, {}, {})", lit(f * g.on.c), lit(f * g.on.e), lit(f * g.on.ir)));
        let mut body = vec![
            weight_of(j),
            let_("y", value_of(j)),
            // D scaled by the root weight, as y is; wy and wd are w2·y and w2·D.
            let_("d", w() * oren_nayar_of(terms, v("d_factors"), design.interreflection)),
            let_("wd", w() * v("d")),
            let_("wy", w() * v("y")),
            add_to("yy", v("y") * v("y")),
            add_to("dd", v("d") * v("d")),
            add_to("dy", v("d") * v("y")),
        ];
        for i in (0..n).filter(|&i| s_at(i, j) != 0.0) {
            let sv = s_at(i, j);
            body.push(add_to(&format!("sy{i}"), lit_expr(sv) * v("wy")));
            body.push(add_to(&format!("sd{i}"), lit_expr(sv) * v("wd")));
            body.push(Stmt::Weighted(vec![add_to(&format!("ss{i}"), lit_expr(sv * sv) * w2())]));
        }
        out.push_str("    {\n");
        write_all(out, &body, "        ", has_weights, "w");
        out.push_str("    }\n");
    }
    out.push_str("    return array<ValueSums, N_STARTS>(\n");
    for i in 0..n {
        let ss = if has_weights { format!("ss{i}") } else { fixed_sum(&|j| s_at(i, j) * s_at(i, j)).wgsl(false).0 };
        let _ = writeln!(out, "        ValueSums({ss}, sd{i}, dd, sy{i}, dy, yy),");
    }
    out.push_str("    );\n}\n\n");
    Some(ops)
}

/// Fits a batch on the GPU. `config` is used through `gpu_config`. The scaled forms only: the
/// normalized form is a handful of points and runs on the CPU.
pub fn fit_batch(ctx: &GpuContext, design: &Design, batch: Batch<'_>, config: &FitConfig) -> Result<Vec<FitResult>> {
    fit_batch_with(ctx, design, batch, None, config)
}

/// The compiled kernel of a batch.
pub(crate) fn compile(
    ctx: &GpuContext,
    design: &Design,
    config: &FitConfig,
    weighting: Weighting,
    per_fit: bool,
) -> Result<CompiledFit> {
    let of = KernelOf {
        name: match weighting {
            Weighting::Unweighted | Weighting::Given => "fit",
            Weighting::Masked => "fit-masked",
        },
        entry_point: "fit_batch",
        result_stride: RESULT_STRIDE,
        design,
        config,
        has_weights: weighting != Weighting::Unweighted,
        per_fit,
    };
    CompiledFit::new(ctx, &of, || kernel_source_with(design, config, weighting, per_fit, hot_code(design, per_fit)))
}

/// Compiles the kernels that a capture set's fit runs for this design (each fit with its own
/// design if `per_fit`), so that the fit finds them ready: for a set with weights the one that
/// reads them; otherwise `fit_batch_masked`'s, the one for fits with every observation valid and
/// the one for fits with masked observations. A caller compiles them while it still loads the data.
pub fn prepare(ctx: &GpuContext, design: &Design, config: &FitConfig, per_fit: bool, has_weights: bool) -> Result<()> {
    let config = gpu_config(config);
    for &weighting in Weighting::of_capture_set(has_weights) {
        let name = format!("fit ({weighting:?})");
        compile(ctx, design, &config, weighting, per_fit)?.warm_up(ctx, quads(design.len()), N_VALID_AT, &name)?;
    }
    Ok(())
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
    let m = design.len();
    let n = batch.n_fits;
    if m == 0 || batch.values.len() != n * m || batch.weights.is_some_and(|w| w.len() != n * m) {
        return Err(Error::invalid("values", format!("expected n_fits × {m} values (and weights)")));
    }
    fit_source(ctx, design, &Source::of(&batch), designs, config, &|r| r)
}

/// Fits `n_fits` fits of `values` (laid out in `order`) in which a value that is not finite is a
/// masked observation (a capture set's saturated, black or missing pixel): the fits with every
/// observation valid run in the kernel without weights (its start scan and passes the cheap,
/// literal ones), the others in the kernel with 0/1 weights carried by the values
/// (`Weighting::Masked`), and the results come back in order, each kept as `keep` makes it
/// (`&|r| r` for the whole result; the maps hold a few numbers of a million fits, taken as each
/// tile's results come back).
#[allow(clippy::too_many_arguments)]
pub fn fit_batch_masked<R: Send>(
    ctx: &GpuContext,
    design: &Design,
    n_fits: usize,
    values: &[f32],
    order: Order,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
    keep: &(dyn Fn(FitResult) -> R + Sync),
) -> Result<Vec<R>> {
    let m = design.len();
    if m == 0 || values.len() != n_fits * m {
        return Err(Error::invalid("values", format!("expected n_fits × {m} values")));
    }
    order.check(m, 1)?;
    fit_in_mask_pieces(ctx, values, n_fits, m, order, designs, |source, designs| {
        fit_source(ctx, design, source, designs, config, keep)
    })
}

/// The batch run: the fits of `source`, tile by tile, each result kept as `keep` makes it.
fn fit_source<R: Send>(
    ctx: &GpuContext,
    design: &Design,
    source: &Source<'_>,
    designs: Option<FitDesigns<'_>>,
    config: &FitConfig,
    keep: &(dyn Fn(FitResult) -> R + Sync),
) -> Result<Vec<R>> {
    if design.form == Form::Normalized {
        return Err(Error::invalid("--form", "the normalized form is fitted on the CPU (use --backend cpu)"));
    }
    let m = design.len();
    let n = source.fits();
    let config = gpu_config(config);
    let per_fit = designs.is_some();
    let weighting = Weighting::of_source(source);
    let mut kernels = TileKernels::new(weighting, |weighting| compile(ctx, design, &config, weighting, per_fit))?;
    let has_weights = weighting != Weighting::Unweighted;
    // Each tile's upload buffers filled again by the next tile.
    let _recycling = ctx.recycling();

    // Tiles: a tile's values (and weights, and per-fit constants) within `tile_bytes` (one
    // binding on a GPU), its fits within one 2-D dispatch.
    let per_tile = fits_per_tile(ctx, if per_fit { 32 * m } else { 16 * quads(m) });
    let mut results = Vec::with_capacity(n);
    for first in (0..n).step_by(per_tile) {
        let count = per_tile.min(n - first);
        // The tile's own block in quads, written straight into the mapped upload buffer.
        // Without weights, copied as it is and checked on the way (one pass over the data); masked
        // by its values that are not finite, likewise, masked values written as `codegen::MASKED`
        // (no weights' buffer). Where that finds a value far from unit magnitude (or not finite, without
        // masks), or with weights given, each fit is checked and the tile uploaded again: invalid
        // fits as zeros (reported as invalid), masked values as 0, fits far from unit magnitude
        // divided by their power of two.
        let upload_started = std::time::Instant::now();
        let fused = match weighting {
            Weighting::Unweighted => {
                upload_plain(ctx, "fit values", source, m, first, count).map(|values| (values, vec![Some(m); count]))
            }
            Weighting::Masked => upload_masked(ctx, source, m, first, count),
            Weighting::Given => None,
        };
        let (values, weights, tile_checks, tile_scales) = match fused {
            Some((values, checks)) => (values, None, checks, None),
            None => {
                let checks = check_fits(source, m, first, count);
                let scales = fit_scales(source, m, first, count);
                let scales = scales.iter().any(|&s| s != 1.0).then_some(scales);
                let values = upload_tile(ctx, "fit values", source, m, first, &checks, scales.as_deref());
                let weights = has_weights.then(|| upload_weights(ctx, source, m, first, &checks));
                (values, weights, checks, scales)
            }
        };
        let tile_scales = tile_scales.as_deref();
        let own = designs.map(|d| upload_designs(ctx, &|k| d(first + k), m, 0, count));
        crate::stages::add("fit: check and upload", upload_started.elapsed().as_secs_f64());
        let kernel = kernels.for_tile(weights.is_some())?;
        let kernel_started = std::time::Instant::now();
        let mut results_s = 0.0;
        kernel.run_tile(ctx, &values, weights.as_deref(), own.as_deref(), count, |raw| {
            let results_started = std::time::Instant::now();
            let tile = raw.par_chunks(RESULT_STRIDE).zip(&tile_checks).enumerate().map(|(i, (r, check))| {
                let (mut result, rank_deficient) = to_result(r, *check, design.form, &config);
                if let Some(s) = tile_scales {
                    crate::fit::rescale(&mut result, s[i]);
                }
                if rank_deficient {
                    // Columns parallel in exact arithmetic leave pivots of f32 rounding size in
                    // the kernel's JᵀJ, and so do columns f64 still tells apart (directions at
                    // 89.9°): the final statistics are taken again in f64 at the GPU's
                    // parameters, as the CPU takes them (rare: duplicated directions, directions
                    // at 89.9°).
                    let fit = first + i;
                    let col = source.column(fit);
                    let own = designs.map(|d| d(fit));
                    let at = |j: usize| source.at(j, col);
                    let values: Vec<f64> = (0..m)
                        .map(|j| if source.weight(at(j)) > 0.0 { f64::from(source.values[at(j)]) } else { 0.0 })
                        .collect();
                    let weights: Vec<f64> = (0..m).map(|j| f64::from(source.weight(at(j)))).collect();
                    let weights = has_weights.then_some(weights.as_slice());
                    crate::fit::finish(
                        own.as_ref().unwrap_or(design),
                        Data { values: &values, weights },
                        &mut result,
                        &config,
                    );
                }
                keep(result)
            });
            results.par_extend(tile);
            results_s = results_started.elapsed().as_secs_f64();
        })?;
        crate::stages::add("fit: kernel and readback", kernel_started.elapsed().as_secs_f64() - results_s);
        crate::stages::add("fit: statistics", results_s);
    }
    Ok(results)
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
        covariance: None,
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
    // The parameters off their bounds, without an allocation per fit.
    let (mut free, mut n_free) = ([0usize; 3], 0);
    for i in (0..fitted.len()).filter(|&i| !result.at_bound.contains(&fitted[i])) {
        free[n_free] = i;
        n_free += 1;
    }
    let free = &free[..n_free];
    // (Where the f64 test already found it singular, as for all-zero texels, there is nothing to redo.)
    let rank_deficient =
        result.status != Status::Singular && !free.is_empty() && smallest_unit_pivot(&stats.jtj, free) < F32_PIVOT_MIN;
    (result, rank_deficient)
}
