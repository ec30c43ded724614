//! Model selection ("model only what a scene needs"): Lambert, Oren–Nayar and TSON are fitted and
//! the lowest Bayesian information criterion, n ln(2·cost/n) + p ln n, is kept. BIC penalizes each
//! extra parameter by ln n, so the specular lobe is kept only where it explains the data.

use super::{fit_model, Data, Design, FitConfig, FitModel, FitResult};

pub fn fit_auto(design: &Design, data: Data<'_>, config: &FitConfig) -> FitResult {
    let mut best: Option<FitResult> = None;
    for model in FitModel::ALL {
        let r = fit_model(design, data, model, config);
        if best.as_ref().is_none_or(|b| r.bic < b.bic) {
            best = Some(r);
        }
    }
    best.expect("three models")
}
