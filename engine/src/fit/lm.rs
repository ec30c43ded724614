//! The plain solver: Levenberg–Marquardt over all of a model's parameters, with box constraints,
//! analytic Jacobians, and the statistics every fit reports (cost, JᵀJ, standard errors).
//!
//! Damping (Marquardt): solve (JᵀJ + λ·diag JᵀJ) δ = −Jᵀr over the free parameters; λ starts at
//! 1e-3, is divided by 10 after an accepted step and multiplied by 10 after a rejected one.
//! Constraints: each step is projected onto the box; a parameter on a bound whose gradient points
//! out of the box is held there (active set). Convergence, any of: an accepted step lowered the cost
//! by less than `ftol` relative; a step, accepted or not, moved the parameters by less than `xtol`
//! relative; the projected gradient is below `gtol` (relative to the cost); no damping finds a
//! lower cost.

use super::nnls::nnls2;
use super::{Data, Design, FitConfig, FitModel, FitResult, Form, Status, StdErrors, SIGMA_MAX};
use crate::model::ObservationGeometry;

/// The parameters a model fits in a form, in the order of the Jacobian's columns.
pub fn fitted_params(model: FitModel, form: Form) -> &'static [&'static str] {
    match (model, form == Form::Normalized) {
        (FitModel::Tson, false) => &["sigma", "k", "scale"],
        (FitModel::OrenNayar, false) => &["sigma", "scale"],
        (FitModel::Lambert, false) => &["scale"],
        (FitModel::Tson, true) => &["sigma", "k"],
        (FitModel::OrenNayar, true) => &["sigma"],
        (FitModel::Lambert, true) => &[],
    }
}

/// Cost and normal equations at one point: jtj and jtr over `fitted_params` (up to 3).
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    pub cost: f64,
    pub weight_sum: f64,
    pub jtj: [[f64; 3]; 3],
    pub jtr: [f64; 3],
}

/// Radiance terms of one observation at σ: (S, D, ∂S/∂σ, ∂D/∂σ).
fn terms(g: &ObservationGeometry, sigma: f64, ir: bool) -> [f64; 4] {
    [g.ts.value(sigma), g.on.value(sigma, ir), g.ts.dsigma(sigma), g.on.dsigma(sigma, ir)]
}

/// The prediction and its Jacobian row (over `fitted_params`) at observation j.
pub fn predict_with_jacobian(
    design: &Design,
    j: usize,
    model: FitModel,
    sigma: f64,
    k: f64,
    scale: f64,
) -> (f64, [f64; 3]) {
    let g = &design.geometry[j];
    let ir = design.interreflection;
    let [s, d, ds, dd] = terms(g, sigma, ir);
    match design.form {
        Form::Normalized => {
            let [s0, d0, ds0, dd0] = terms(&design.normal_geometry[j], sigma, ir);
            match model {
                FitModel::Tson => {
                    let (n, q) = (k * s + (1.0 - k) * d, (k * s0 + (1.0 - k) * d0).max(1e-300));
                    let (n_s, q_s) = (k * ds + (1.0 - k) * dd, k * ds0 + (1.0 - k) * dd0);
                    let (n_k, q_k) = (s - d, s0 - d0);
                    (n / q, [(n_s * q - n * q_s) / (q * q), (n_k * q - n * q_k) / (q * q), 0.0])
                }
                FitModel::OrenNayar => {
                    let q = d0.max(1e-300);
                    (d / q, [(dd * q - d * dd0) / (q * q), 0.0, 0.0])
                }
                FitModel::Lambert => (1.0, [0.0; 3]),
            }
        }
        _ => {
            let f = design.factor[j];
            match model {
                FitModel::Tson => {
                    let l = k * s + (1.0 - k) * d;
                    (scale * f * l, [scale * f * (k * ds + (1.0 - k) * dd), scale * f * (s - d), f * l])
                }
                FitModel::OrenNayar => (scale * f * d, [scale * f * dd, f * d, 0.0]),
                FitModel::Lambert => {
                    let l = g.lambert();
                    (scale * f * l, [f * l, 0.0, 0.0])
                }
            }
        }
    }
}

pub fn jacobian_stats(design: &Design, data: Data<'_>, model: FitModel, sigma: f64, k: f64, scale: f64) -> Stats {
    let p = fitted_params(model, design.form).len();
    let mut st = Stats::default();
    for j in 0..design.len() {
        let w = data.weight(j);
        if w <= 0.0 {
            continue;
        }
        let (pred, jac) = predict_with_jacobian(design, j, model, sigma, k, scale);
        let r = pred - data.values[j];
        st.cost += 0.5 * w * r * r;
        st.weight_sum += w;
        for a in 0..p {
            st.jtr[a] += w * jac[a] * r;
            for b in 0..p {
                st.jtj[a][b] += w * jac[a] * jac[b];
            }
        }
    }
    st
}

/// A pivot of the unit-diagonal (correlation) form of a JᵀJ accumulated in f32 below this is a
/// rank deficiency to f32 precision: its sums are good to some 1e-7 relative, so columns that are
/// parallel in exact arithmetic leave pivots of that size (seen: −3e-7 to 1e-7, where the
/// smallest of the well-posed fits in the GPU tests is 9e-4).
pub const F32_PIVOT_MIN: f64 = 1e-5;

/// The smallest pivot of the block `idx` of `m` scaled to unit diagonal (1 − ρ² for two columns,
/// ρ their correlation): a measure of rank that does not depend on the columns' scales. 0 where
/// a diagonal entry is not positive.
pub fn smallest_unit_pivot<const N: usize>(m: &[[f64; N]; N], idx: &[usize]) -> f64 {
    let n = idx.len();
    let mut a = [[0.0; N]; N];
    for (r, &i) in idx.iter().enumerate() {
        for (c, &j) in idx.iter().enumerate() {
            let d = m[i][i] * m[j][j];
            if !(d > 0.0) || !d.is_finite() {
                return 0.0;
            }
            a[r][c] = m[i][j] / d.sqrt();
        }
    }
    let mut smallest = f64::INFINITY;
    for c in 0..n {
        let p = a[c][c];
        smallest = smallest.min(p);
        if !(p > 0.0) {
            return smallest.min(0.0);
        }
        for r in c + 1..n {
            let f = a[r][c] / p;
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
        }
    }
    smallest
}

/// The inverse of the sub-matrix of `m` on `idx` (Gauss–Jordan with pivoting; entry [a][b] of the
/// result belongs to idx[a], idx[b]), or None when it is singular to working precision (a pivot
/// below 1e-12 of the largest diagonal). Fixed-size: it runs once per fit of a batch of millions.
pub fn invert_sub<const N: usize>(m: &[[f64; N]; N], idx: &[usize]) -> Option<[[f64; N]; N]> {
    let n = idx.len();
    let mut a = [[0.0; N]; N];
    let mut inv = [[0.0; N]; N];
    for (r, &i) in idx.iter().enumerate() {
        for (c, &j) in idx.iter().enumerate() {
            a[r][c] = m[i][j];
        }
        inv[r][r] = 1.0;
    }
    if n == 0 {
        return Some(inv);
    }
    let scale = idx.iter().map(|&i| m[i][i].abs()).fold(0.0, f64::max);
    if !(scale > 0.0) || !scale.is_finite() {
        return None;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        if a[p][c].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap(c, p);
        inv.swap(c, p);
        let d = a[c][c];
        for j in 0..n {
            a[c][j] /= d;
            inv[c][j] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = a[r][c];
                for j in 0..n {
                    a[r][j] -= f * a[c][j];
                    inv[r][j] -= f * inv[c][j];
                }
            }
        }
    }
    Some(inv)
}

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
    let names = fitted_params(model, design.form);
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
    let mut lambda = 1e-3;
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
                m[a][a] += lambda * st.jtj[a][a].max(1e-30);
            }
            let step = invert_sub(&m, &free).map(|inv| {
                let mut d = [0.0; 3];
                for (r, &a) in free.iter().enumerate() {
                    d[a] = -free.iter().enumerate().map(|(c, &b)| inv[r][c] * st.jtr[b]).sum::<f64>();
                }
                d
            });
            if let Some(d) = step {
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
                if sn.cost >= st.cost && moved {
                    // A step within xtol that does not lower the cost: more damping only shortens
                    // it, so the cost has reached its working precision here.
                    return (x, iteration, Status::Converged);
                }
                if sn.cost < st.cost {
                    let rel = (st.cost - sn.cost) / st.cost;
                    x = xn;
                    st = sn;
                    lambda = (lambda / 10.0).max(1e-15);
                    if rel < config.ftol || moved {
                        return (x, iteration, Status::Converged);
                    }
                    break;
                }
            }
            lambda *= 10.0;
            if lambda > 1e20 {
                // No damping lowers the cost: a minimum to working precision.
                return (x, iteration, Status::Converged);
            }
        }
    }
    (x, config.max_iterations, Status::IterationLimit)
}

/// The linear start of the scaled form at σ: NNLS of (a·k, a·(1−k)) for TSON, a for the others.
pub fn linear_start(design: &Design, data: Data<'_>, model: FitModel, sigma: f64) -> [f64; 3] {
    let sums = super::separable::Sums::at(design, data, sigma, false);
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

#[cfg(test)]
mod tests {
    use super::{smallest_unit_pivot, F32_PIVOT_MIN};

    #[test]
    fn the_unit_pivot_finds_parallel_columns_at_any_scale() {
        // Two parallel columns summed in f32: JᵀJ of rows (u, c·u).
        let sum = |f: &dyn Fn(f32) -> f32| (1..=20).map(|k| f(0.1 * k as f32)).fold(0f32, |a, b| a + b) as f64;
        let c = 3.7e4f32;
        let parallel = [[sum(&|u| u * u), sum(&|u| u * (c * u))], [sum(&|u| u * (c * u)), sum(&|u| (c * u) * (c * u))]];
        assert!(smallest_unit_pivot(&parallel, &[0, 1]) < F32_PIVOT_MIN, "{parallel:?}");
        // Independent columns of very different scales: well posed whatever the scales.
        let posed = [[sum(&|u| u * u), sum(&|u| u * 1e-4)], [sum(&|u| u * 1e-4), sum(&|_| 1e-8)]];
        let p = smallest_unit_pivot(&posed, &[0, 1]);
        assert!(p > 0.1, "{p}");
        // One column alone, and a column of zeros.
        assert_eq!(smallest_unit_pivot(&posed, &[1]), 1.0);
        assert_eq!(smallest_unit_pivot(&[[0.0, 0.0], [0.0, 1.0]], &[0, 1]), 0.0);
    }
}
