//! The separable solver (variable projection): in the scaled form, y ≈ a_s·S(σ) + a_d·D(σ) with
//! a_s = a·k and a_d = a·(1 − k) both ≥ 0, so for fixed σ the linear parameters have a closed-form
//! non-negative least-squares solution (`nnls`). What is left is a 1-D problem in σ, solved by
//! Levenberg–Marquardt with Kaufman's Jacobian: J = (I − P)·(a_s S′ + a_d D′), P the weighted
//! projection onto the free columns. Every quantity comes from 15 weighted sums over the
//! observations, one pass per iteration (the GPU kernel runs the same passes).
//!
//! Oren–Nayar is the same with the single column D; Lambert has no σ and is solved directly.

use super::lm::fitted_params;
use super::nnls::nnls2;
use super::{Data, Design, FitConfig, FitModel, FitResult, Status, StdErrors, SIGMA_MAX};

/// Weighted sums over the valid observations at one σ (S and D include the BRDF factor).
#[derive(Clone, Copy, Debug, Default)]
pub struct Sums {
    pub ss: f64,
    pub sd: f64,
    pub dd: f64,
    pub sy: f64,
    pub dy: f64,
    pub yy: f64,
    // With derivatives (′ = ∂/∂σ):
    pub s1s: f64,
    pub s1d: f64,
    pub d1s: f64,
    pub d1d: f64,
    pub s1s1: f64,
    pub s1d1: f64,
    pub d1d1: f64,
    pub s1y: f64,
    pub d1y: f64,
}

impl Sums {
    pub fn at(design: &Design, data: Data<'_>, sigma: f64, derivatives: bool) -> Sums {
        Sums::at_pair(design, data, sigma, sigma, derivatives)
    }

    /// With S at `sigma_s` and D at `sigma_d` (the auto model's lobe probe holds D's σ fixed).
    pub fn at_pair(design: &Design, data: Data<'_>, sigma_s: f64, sigma_d: f64, derivatives: bool) -> Sums {
        let sigma = sigma_s;
        let ir = design.interreflection;
        let mut t = Sums::default();
        for (j, g) in design.geometry.iter().enumerate() {
            let w = data.weight(j);
            if w <= 0.0 {
                continue;
            }
            let f = design.factor[j];
            let y = data.values[j];
            let (s, d) = (f * g.ts.value(sigma), f * g.on.value(sigma_d, ir));
            t.ss += w * s * s;
            t.sd += w * s * d;
            t.dd += w * d * d;
            t.sy += w * s * y;
            t.dy += w * d * y;
            t.yy += w * y * y;
            if derivatives {
                let (s1, d1) = (f * g.ts.dsigma(sigma), f * g.on.dsigma(sigma_d, ir));
                t.s1s += w * s1 * s;
                t.s1d += w * s1 * d;
                t.d1s += w * d1 * s;
                t.d1d += w * d1 * d;
                t.s1s1 += w * s1 * s1;
                t.s1d1 += w * s1 * d1;
                t.d1d1 += w * d1 * d1;
                t.s1y += w * s1 * y;
                t.d1y += w * d1 * y;
            }
        }
        t
    }
}

/// The projected problem at one σ: optimal linear parameters, cost, ∂cost/∂σ and the Gauss–Newton
/// curvature JᵀJ in σ.
#[derive(Clone, Copy, Debug)]
pub struct Projected {
    pub sigma: f64,
    /// (a_s, a_d).
    pub x: [f64; 2],
    pub cost: f64,
    pub gradient: f64,
    pub curvature: f64,
}

/// `tson`: both columns; otherwise only D.
pub fn project(t: &Sums, sigma: f64, tson: bool) -> Projected {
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
    Projected { sigma, x, cost, gradient, curvature }
}

/// `project` with the cost and gradient recomputed from the residuals: the sums give them as small
/// differences of large terms, which caps their precision near a good fit at about √ε of the data's
/// scale; the residual pass keeps f64 accuracy down to the exact solution.
pub fn project_exact(design: &Design, data: Data<'_>, sigma: f64, tson: bool) -> Projected {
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

/// A point of a 1-D problem in σ with the linear parameters projected out.
pub trait SigmaPoint {
    fn sigma(&self) -> f64;
    fn cost(&self) -> f64;
    fn gradient(&self) -> f64;
    /// Gauss–Newton curvature in σ.
    fn curvature(&self) -> f64;
}

impl SigmaPoint for Projected {
    fn sigma(&self) -> f64 {
        self.sigma
    }
    fn cost(&self) -> f64 {
        self.cost
    }
    fn gradient(&self) -> f64 {
        self.gradient
    }
    fn curvature(&self) -> f64 {
        self.curvature
    }
}

/// 1-D Levenberg–Marquardt over σ from `start`, `eval` giving the projected problem at a σ
/// (damping and tests as in `lm`).
pub fn lm_sigma<P: SigmaPoint>(eval: impl Fn(f64) -> P, config: &FitConfig, start: f64) -> (P, u32, Status) {
    let (lo, hi) = (config.sigma_min, SIGMA_MAX);
    let mut p = eval(start.clamp(lo, hi));
    let mut lambda = 1e-3;
    for iteration in 1..=config.max_iterations {
        let (sigma, gradient) = (p.sigma(), p.gradient());
        let held = (sigma <= lo && gradient > 0.0) || (sigma >= hi && gradient < 0.0);
        if p.cost() == 0.0 || held || (gradient * sigma).abs() <= config.gtol * p.cost() {
            return (p, iteration - 1, Status::Converged);
        }
        loop {
            let step = if p.curvature() > 0.0 { -gradient / (p.curvature() * (1.0 + lambda)) } else { 0.0 };
            let sn = (sigma + step).clamp(lo, hi);
            let pn = eval(sn);
            if pn.cost() < p.cost() {
                let rel = (p.cost() - pn.cost()) / p.cost();
                let moved = (sn - sigma).abs() <= config.xtol * (sigma + config.xtol);
                p = pn;
                lambda = (lambda / 10.0).max(1e-15);
                if rel < config.ftol || moved {
                    return (p, iteration, Status::Converged);
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e20 || step == 0.0 {
                return (p, iteration, Status::Converged);
            }
        }
    }
    (p, config.max_iterations, Status::IterationLimit)
}

/// `lm_sigma` on one channel's projected problem.
pub fn minimize_sigma(
    design: &Design,
    data: Data<'_>,
    tson: bool,
    config: &FitConfig,
    start: f64,
) -> (Projected, u32, Status) {
    lm_sigma(|s| project_exact(design, data, s, tson), config, start)
}

/// The separable solver for TSON and Oren–Nayar: σ-LM from every start, lowest cost kept.
pub fn fit_separable(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> FitResult {
    let tson = model == FitModel::Tson;
    let mut best: Option<(Projected, u32, Status)> = None;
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
        n_valid: 0,
        bic: 0.0,
    }
}

/// Lambert: a = max(0, Σ w f L y / Σ w (f L)²), exactly.
pub fn fit_lambert(design: &Design, data: Data<'_>) -> FitResult {
    debug_assert_eq!(fitted_params(FitModel::Lambert, design.form), &["scale"]);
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
        n_valid: 0,
        bic: 0.0,
    }
}
