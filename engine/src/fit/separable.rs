//! The separable solver (variable projection): in the scaled form, y ≈ a_s·S(σ) + a_d·D(σ) with
//! a_s = a·k and a_d = a·(1 − k) both ≥ 0, so for fixed σ the linear parameters have a closed-form
//! non-negative least-squares solution (`nnls`). What is left is a 1-D problem in σ, solved by
//! Levenberg–Marquardt with Kaufman's Jacobian: J = (I − P)·(a_s S′ + a_d D′), P the weighted
//! projection onto the free columns. Every quantity comes from 15 weighted sums over the
//! observations, one pass per iteration (the GPU kernel runs the same passes).
//!
//! Oren–Nayar is the same with the single column D; Lambert has no σ and is solved directly.

use super::nnls::nnls2;
use super::sigma::{lm_sigma, SigmaPoint};
use super::sums::Sums;
use super::{Data, Design, FitConfig, FitModel, FitResult, Status, StdErrors};

/// `tson`: both columns; otherwise only D.
/// The projected problem at σ from its sums: (a_s, a_d) by NNLS, the cost, ∂cost/∂σ and Kaufman's
/// curvature.
pub fn project(t: &Sums, sigma: f64, tson: bool) -> SigmaPoint<[f64; 2]> {
    let (x, free) = if tson {
        let s = nnls2([t.ss, t.sd, t.dd], [t.sy, t.dy]);
        (s.x, s.free)
    } else {
        let xd = if t.dd > 0.0 { (t.dy / t.dd).max(0.0) } else { 0.0 };
        ([0.0, xd], [false, xd > 0.0])
    };
    let [xs, xd] = x;
    // ½‖Bx − y‖² = ½(yy − 2 bᵀx + xᵀAx), clamped at 0 against rounding.
    let quad = xs * xs * t.ss + 2.0 * xs * xd * t.sd + xd * xd * t.dd;
    let cost = (0.5 * (t.yy - 2.0 * (xs * t.sy + xd * t.dy) + quad)).max(0.0);
    // u = xs S′ + xd D′; gradient = Σ w u r (envelope theorem: x is optimal).
    let gradient = xs * (xs * t.s1s + xd * t.s1d - t.s1y) + xd * (xs * t.d1s + xd * t.d1d - t.d1y);
    let uu = xs * xs * t.s1s1 + 2.0 * xs * xd * t.s1d1 + xd * xd * t.d1d1;
    // Kaufman: uᵀ(I − P)u = uu − cᵀ A_free⁻¹ c, c = B_freeᵀ W u.
    let (cs, cd) = (xs * t.s1s + xd * t.d1s, xs * t.s1d + xd * t.d1d);
    let proj = match free {
        [true, true] => {
            let det = t.ss * t.dd - t.sd * t.sd;
            if det > 0.0 {
                (t.dd * cs * cs - 2.0 * t.sd * cs * cd + t.ss * cd * cd) / det
            } else {
                0.0
            }
        }
        [true, false] if t.ss > 0.0 => cs * cs / t.ss,
        [false, true] if t.dd > 0.0 => cd * cd / t.dd,
        _ => 0.0,
    };
    // Rounding can leave the difference at or below 0 where u lies in the columns' span.
    let curvature = if uu - proj > 1e-12 * uu { uu - proj } else { 1e-12 * uu };
    SigmaPoint { sigma, x, cost, gradient, curvature }
}

/// `project` with the cost and gradient recomputed from the residuals: the sums give them as small
/// differences of large terms, which caps their precision near a good fit at about √ε of the data's
/// scale; the residual pass keeps f64 accuracy down to the exact solution.
pub fn project_exact(design: &Design, data: Data<'_>, sigma: f64, tson: bool) -> SigmaPoint<[f64; 2]> {
    let mut p = project(&Sums::at(design, data, sigma, true), sigma, tson);
    let [xs, xd] = p.x;
    let ir = design.interreflection;
    let (mut cost, mut gradient) = (0.0, 0.0);
    for (j, g) in design.geometry.iter().enumerate() {
        let w = data.weight(j);
        if w <= 0.0 {
            continue;
        }
        let f = design.factor[j];
        let r = f * (xs * g.ts.value(sigma) + xd * g.on.value(sigma, ir)) - data.values[j];
        let u = f * (xs * g.ts.dsigma(sigma) + xd * g.on.dsigma(sigma, ir));
        cost += 0.5 * w * r * r;
        gradient += w * u * r;
    }
    p.cost = cost;
    p.gradient = gradient;
    p
}

/// `lm_sigma` on one channel's projected problem.
pub fn minimize_sigma(
    design: &Design,
    data: Data<'_>,
    tson: bool,
    config: &FitConfig,
    start: f64,
) -> (SigmaPoint<[f64; 2]>, u32, Status) {
    lm_sigma(|s| project_exact(design, data, s, tson), config, start)
}

/// The separable solver for TSON and Oren–Nayar: σ-LM from every start, lowest cost kept.
pub fn fit_separable(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> FitResult {
    let tson = model == FitModel::Tson;
    let mut best: Option<(SigmaPoint<[f64; 2]>, u32, Status)> = None;
    let starts = config
        .refine
        .select(config.sigma_starts.iter().copied(), |&s| project(&Sums::at(design, data, s, false), s, tson).cost);
    for start in starts {
        let r = minimize_sigma(design, data, tson, config, start);
        if best.as_ref().is_none_or(|b| r.0.cost < b.0.cost) {
            best = Some(r);
        }
    }
    let (p, iterations, status) = best.expect("at least one σ start");
    let a = p.x[0] + p.x[1];
    FitResult {
        model,
        sigma: p.sigma,
        k: if tson && a > 0.0 { p.x[0] / a } else { 0.0 },
        scale: a,
        cost: p.cost,
        rms: 0.0,
        iterations,
        status,
        stderr: StdErrors::default(),
        at_bound: Vec::new(),
        covariance: None,
        n_valid: 0,
        bic: 0.0,
    }
}

/// Lambert: a = max(0, Σ w f L y / Σ w (f L)²), exactly.
pub fn fit_lambert(design: &Design, data: Data<'_>) -> FitResult {
    debug_assert_eq!(FitModel::Lambert.fitted_params(design.form), &["scale"]);
    let (mut num, mut den) = (0.0, 0.0);
    for (j, g) in design.geometry.iter().enumerate() {
        let w = data.weight(j);
        if w > 0.0 {
            let l = design.factor[j] * g.lambert();
            num += w * l * data.values[j];
            den += w * l * l;
        }
    }
    let scale = if den > 0.0 { (num / den).max(0.0) } else { 0.0 };
    let status = if den > 0.0 { Status::Converged } else { Status::Singular };
    FitResult {
        model: FitModel::Lambert,
        sigma: 0.0,
        k: 0.0,
        scale,
        cost: 0.0,
        rms: 0.0,
        iterations: 1,
        status,
        stderr: StdErrors::default(),
        at_bound: Vec::new(),
        covariance: None,
        n_valid: 0,
        bic: 0.0,
    }
}
