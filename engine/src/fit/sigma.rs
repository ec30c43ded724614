//! The 1-D problem in σ that is left once the linear parameters are projected out (variable
//! projection): the separable solver's (`separable`, one or two columns) and the colour fit's
//! (`rgb`, a specular weight shared by the channels and an albedo per channel) both refine σ by
//! this Levenberg–Marquardt, with the damping and tests of `damping`.

use super::damping::{Damping, Verdict};
use super::{FitConfig, Status, SIGMA_MAX};

/// The projected problem at one σ: the optimal linear parameters `x` there, the cost, ∂cost/∂σ
/// and the Gauss–Newton curvature in σ (Kaufman's).
#[derive(Clone, Copy, Debug)]
pub struct SigmaPoint<X> {
    pub sigma: f64,
    pub x: X,
    pub cost: f64,
    pub gradient: f64,
    pub curvature: f64,
}

/// 1-D Levenberg–Marquardt over σ from `start`, `eval` giving the projected problem at a σ.
pub fn lm_sigma<X>(
    eval: impl Fn(f64) -> SigmaPoint<X>,
    config: &FitConfig,
    start: f64,
) -> (SigmaPoint<X>, u32, Status) {
    let (lo, hi) = (config.sigma_min, SIGMA_MAX);
    let mut p = eval(start.clamp(lo, hi));
    let mut damping = Damping::default();
    for iteration in 1..=config.max_iterations {
        let (sigma, gradient) = (p.sigma, p.gradient);
        let held = (sigma <= lo && gradient > 0.0) || (sigma >= hi && gradient < 0.0);
        if p.cost == 0.0 || held || (gradient * sigma).abs() <= config.gtol * p.cost {
            return (p, iteration - 1, Status::Converged);
        }
        loop {
            let step = if p.curvature > 0.0 { -gradient / (p.curvature * (1.0 + damping.lambda())) } else { 0.0 };
            let sn = (sigma + step).clamp(lo, hi);
            let pn = eval(sn);
            let moved = (sn - sigma).abs() <= config.xtol * (sigma + config.xtol);
            match damping.judge(p.cost, pn.cost, moved, config.ftol) {
                Verdict::Accept => {
                    p = pn;
                    break;
                }
                Verdict::AcceptConverged => return (pn, iteration, Status::Converged),
                Verdict::Converged => return (p, iteration, Status::Converged),
                Verdict::Reject if step == 0.0 => return (p, iteration, Status::Converged),
                Verdict::Reject => {}
            }
        }
    }
    (p, config.max_iterations, Status::IterationLimit)
}
