//! The plain solver: Levenberg–Marquardt over all of a model's parameters, with box constraints
//! and analytic Jacobians (`stats`).
//!
//! Damping (Marquardt, `damping`): solve (JᵀJ + λ·diag JᵀJ) δ = −Jᵀr over the free parameters.
//! Constraints: each step is projected onto the box; a parameter on a bound whose gradient points
//! out of the box is held there (active set). Convergence, any of: an accepted step lowered the cost
//! by less than `ftol` relative; a step, accepted or not, moved the parameters by less than `xtol`
//! relative; the projected gradient is below `gtol` (relative to the cost); no damping finds a
//! lower cost.

use super::damping::{Damping, Verdict};
use super::nnls::nnls2;
use super::stats::{invert_sub, jacobian_stats};
use super::sums::Sums;
use super::{Data, Design, FitConfig, FitModel, FitResult, Form, Status, StdErrors, SIGMA_MAX};

/// Box of each fitted parameter.
fn bounds(name: &str, config: &FitConfig) -> (f64, f64) {
    match name {
        "sigma" => (config.sigma_min, SIGMA_MAX),
        "k" => (0.0, 1.0),
        _ => (0.0, f64::INFINITY),
    }
}

/// Levenberg–Marquardt from `start` = [σ, k, scale]; returns the parameters, iterations and status.
pub fn minimize(
    design: &Design,
    data: Data<'_>,
    model: FitModel,
    config: &FitConfig,
    start: [f64; 3],
) -> ([f64; 3], u32, Status) {
    let names = model.fitted_params(design.form);
    let slot = |name: &str| match name {
        "sigma" => 0,
        "k" => 1,
        _ => 2,
    };
    let mut x = start;
    for name in names {
        let (lo, hi) = bounds(name, config);
        x[slot(name)] = x[slot(name)].clamp(lo, hi);
    }
    let eval = |x: &[f64; 3]| jacobian_stats(design, data, model, x[0], x[1], x[2]);
    let mut st = eval(&x);
    let mut damping = Damping::default();
    for iteration in 1..=config.max_iterations {
        if st.cost == 0.0 {
            return (x, iteration - 1, Status::Converged);
        }
        // Active set: parameters held on a bound by a gradient pointing outward.
        let free: Vec<usize> = (0..names.len())
            .filter(|&a| {
                let (lo, hi) = bounds(names[a], config);
                let v = x[slot(names[a])];
                !((v <= lo && st.jtr[a] > 0.0) || (v >= hi && st.jtr[a] < 0.0))
            })
            .collect();
        let gmax = free.iter().map(|&a| (st.jtr[a] * x[slot(names[a])].abs().max(1e-3)).abs()).fold(0.0, f64::max);
        if free.is_empty() || gmax <= config.gtol * st.cost {
            return (x, iteration - 1, Status::Converged);
        }
        loop {
            let mut m = st.jtj;
            for &a in &free {
                m[a][a] += damping.lambda() * st.jtj[a][a].max(1e-30);
            }
            let step = invert_sub(&m, &free).map(|inv| {
                let mut d = [0.0; 3];
                for (r, &a) in free.iter().enumerate() {
                    d[a] = -free.iter().enumerate().map(|(c, &b)| inv[r][c] * st.jtr[b]).sum::<f64>();
                }
                d
            });
            let Some(d) = step else {
                if damping.reject() {
                    return (x, iteration, Status::Converged);
                }
                continue;
            };
            let mut xn = x;
            for (a, name) in names.iter().enumerate() {
                let (lo, hi) = bounds(name, config);
                xn[slot(name)] = (x[slot(name)] + d[a]).clamp(lo, hi);
            }
            let sn = eval(&xn);
            let moved = names.iter().all(|n| {
                let i = slot(n);
                (xn[i] - x[i]).abs() <= config.xtol * (x[i].abs() + config.xtol)
            });
            match damping.judge(st.cost, sn.cost, moved, config.ftol) {
                Verdict::Accept => {
                    (x, st) = (xn, sn);
                    break;
                }
                Verdict::AcceptConverged => return (xn, iteration, Status::Converged),
                Verdict::Converged => return (x, iteration, Status::Converged),
                Verdict::Reject => {}
            }
        }
    }
    (x, config.max_iterations, Status::IterationLimit)
}

/// The linear start of the scaled form at σ: NNLS of (a·k, a·(1−k)) for TSON, a for the others.
pub fn linear_start(design: &Design, data: Data<'_>, model: FitModel, sigma: f64) -> [f64; 3] {
    let sums = Sums::at(design, data, sigma, false);
    match model {
        FitModel::Tson => {
            let s = nnls2([sums.ss, sums.sd, sums.dd], [sums.sy, sums.dy]);
            let a = s.x[0] + s.x[1];
            [sigma, if a > 0.0 { s.x[0] / a } else { 0.5 }, a]
        }
        FitModel::OrenNayar => [sigma, 0.0, if sums.dd > 0.0 { (sums.dy / sums.dd).max(0.0) } else { 0.0 }],
        FitModel::Lambert => [sigma, 0.0, 0.0],
    }
}

/// Keeps the lowest-cost result of several starts.
fn best_of(
    design: &Design,
    data: Data<'_>,
    model: FitModel,
    config: &FitConfig,
    starts: impl Iterator<Item = [f64; 3]>,
) -> FitResult {
    let mut best: Option<(f64, [f64; 3], u32, Status)> = None;
    for start in starts {
        let (x, it, status) = minimize(design, data, model, config, start);
        let cost = jacobian_stats(design, data, model, x[0], x[1], x[2]).cost;
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, x, it, status));
        }
    }
    let (cost, x, iterations, status) = best.expect("at least one start");
    FitResult {
        model,
        sigma: if model == FitModel::Lambert { 0.0 } else { x[0] },
        k: if model == FitModel::Tson { x[1] } else { 0.0 },
        scale: if design.form == Form::Normalized { 1.0 } else { x[2] },
        cost,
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

/// The plain solver in the scaled form: LM over (σ, k, a) from each σ start, with the linear
/// parameters of each start from NNLS at that σ.
pub fn fit_plain(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> FitResult {
    best_of(design, data, model, config, refined_starts(design, data, model, config).into_iter())
}

/// `starts`, or only the one of lowest cost under `Refine::BestStart`.
fn refined_starts(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> Vec<[f64; 3]> {
    let all = starts(design, data, model, config);
    config.refine.select(all, |x| jacobian_stats(design, data, model, x[0], x[1], x[2]).cost)
}

/// The full starts [σ, k, scale] of the plain solver (and of any peer that should start where it
/// does): each σ start with the linear parameters of NNLS at that σ; in the normalized form, each
/// σ start × each of `NORMALIZED_K_STARTS`.
pub fn starts(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> Vec<[f64; 3]> {
    if design.form == Form::Normalized {
        let ks: &[f64] = if model == FitModel::Tson { &NORMALIZED_K_STARTS } else { &[0.0] };
        return config.sigma_starts.iter().flat_map(|&s| ks.iter().map(move |&k| [s, k, 1.0])).collect();
    }
    config.sigma_starts.iter().map(|&s| linear_start(design, data, model, s)).collect()
}

/// Default k starts of the normalized form (which has no linear parameter to solve for).
pub const NORMALIZED_K_STARTS: [f64; 3] = [0.02, 0.2, 0.6];

/// The normalized form: LM over (σ, k) from every σ start × k start.
pub fn fit_normalized(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> FitResult {
    best_of(design, data, model, config, refined_starts(design, data, model, config).into_iter())
}
