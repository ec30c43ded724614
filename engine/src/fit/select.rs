//! Model selection ("model only what a scene needs"): Lambert, Oren–Nayar and TSON, the lowest
//! Bayesian information criterion n ln(2·cost/n) + p ln n kept. BIC charges each extra parameter
//! ln n, so the specular lobe stays only where it explains the data.
//!
//! TSON, the costly fit, is skipped where a cheap probe shows that no lobe can pay for its
//! parameter: with D held at the Oren–Nayar optimum, S is added at each σ start (one NNLS per
//! start, no iteration); if none of these lowers the cost below the BIC break-even
//! cost_on · n^(−1/n), the texel keeps Oren–Nayar or Lambert. The GPU kernel applies the same rule.

use super::nnls::nnls2;
use super::separable::Sums;
use super::{fit_model, Data, Design, FitConfig, FitModel, FitResult, Form};

/// Whether the lobe probe says a specular term may pay for itself.
pub fn lobe_may_pay(design: &Design, data: Data<'_>, on: &FitResult, config: &FitConfig) -> bool {
    if design.form == Form::Normalized || on.n_valid == 0 {
        return true;
    }
    let n = on.n_valid as f64;
    let break_even = on.cost * n.powf(-1.0 / n);
    config.sigma_starts.iter().any(|&s| {
        let t = Sums::at_pair(design, data, s, on.sigma.max(config.sigma_min), false);
        let best = nnls2([t.ss, t.sd, t.dd], [t.sy, t.dy]);
        let cost = 0.5 * t.yy + best.objective;
        cost < break_even
    })
}

pub fn fit_auto(design: &Design, data: Data<'_>, config: &FitConfig) -> FitResult {
    let lambert = fit_model(design, data, FitModel::Lambert, config);
    let on = fit_model(design, data, FitModel::OrenNayar, config);
    let mut best = if on.bic < lambert.bic { on.clone() } else { lambert };
    if lobe_may_pay(design, data, &on, config) {
        let tson = fit_model(design, data, FitModel::Tson, config);
        if tson.bic < best.bic {
            best = tson;
        }
    }
    best
}
