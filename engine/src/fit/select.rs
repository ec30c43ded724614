//! Model selection ("model only what a scene needs"): Lambert, Oren–Nayar and TSON, the lowest
//! Bayesian information criterion n ln(2·cost/n) + p ln n kept. BIC charges each extra parameter
//! ln n, so the specular lobe stays only where it explains the data.
//!
//! TSON, the costly fit, is skipped where a cheap probe shows that no lobe can pay for its
//! parameter: with D held at the Oren–Nayar optimum, S is added at each σ start (one NNLS per
//! start, no iteration); if none of these lowers the cost below BIC's break-even for its two
//! extra parameters, cost_on · n^(−2/n), the texel keeps Oren–Nayar or Lambert. Otherwise the probe's best σ is
//! TSON's start (under `Refine::BestStart`), so the probe replaces TSON's own scan of the starts.
//! The GPU kernel applies the same rule.

use super::nnls::nnls2;
use super::sums::Sums;
use super::{fit_model, Data, Design, FitConfig, FitModel, FitResult, Form, Refine};

/// What the lobe probe says: None where no specular term can pay for itself, else the σ start
/// at which the lobe lowers the cost most (None for every start means skip TSON).
pub fn lobe_probe(design: &Design, data: Data<'_>, on: &FitResult, config: &FitConfig) -> Option<f64> {
    let n = on.n_valid.max(1) as f64;
    // The probe has two parameters more than Oren–Nayar (the lobe's σ and amplitude), so it must
    // pay for both: BIC's break-even for two parameters, cost_on · n^(−2/n).
    let break_even = on.cost * n.powf(-2.0 / n);
    let cost = |s: f64| {
        let t = Sums::at_pair(design, data, s, on.sigma.max(config.sigma_min), false);
        0.5 * t.yy + nnls2([t.ss, t.sd, t.dd], [t.sy, t.dy]).objective
    };
    let (best, best_cost) = config.sigma_starts.iter().map(|&s| (s, cost(s))).min_by(|a, b| a.1.total_cmp(&b.1))?;
    (best_cost < break_even).then_some(best)
}

pub fn fit_auto(design: &Design, data: Data<'_>, config: &FitConfig) -> FitResult {
    let lambert = fit_model(design, data, FitModel::Lambert, config);
    let on = fit_model(design, data, FitModel::OrenNayar, config);
    let mut best = if on.bic < lambert.bic { on.clone() } else { lambert };
    let probe = if config.lobe_probe && design.form != Form::Normalized {
        Some(lobe_probe(design, data, &on, config))
    } else {
        None
    };
    if probe != Some(None) {
        // The probe's best lobe width is TSON's start where only the best start is refined.
        let tson = match (probe, config.refine) {
            (Some(Some(sigma)), Refine::BestStart) => {
                let from_probe = FitConfig { sigma_starts: vec![sigma], ..config.clone() };
                fit_model(design, data, FitModel::Tson, &from_probe)
            }
            _ => fit_model(design, data, FitModel::Tson, config),
        };
        if tson.bic < best.bic {
            best = tson;
        }
    }
    best
}
