//! Marquardt's damping and the accept/reject rule of a Levenberg–Marquardt step, shared by the
//! plain solver (`lm`, over all parameters) and the 1-D solver in σ (`sigma`, with the linear
//! parameters projected out). The GPU kernels' twin is `lm_judge` in shaders/fit_common.wgsl.
//!
//! λ starts at 1e-3 and is divided by 10 after an accepted step (down to 1e-15) and multiplied by
//! 10 after a rejected one. A trial point is judged against the current one:
//! - not lower, but the step moved every parameter by less than xtol: converged (more damping only
//!   shortens the step, so the cost has reached its working precision here);
//! - lower: accepted, and converged if it lowered the cost by less than ftol relative or moved
//!   less than xtol;
//! - otherwise rejected, and converged once λ passes 1e20 (no damping lowers the cost).

/// λ, the damping of the normal equations: (JᵀJ + λ·diag JᵀJ) δ = −Jᵀr.
#[derive(Clone, Copy, Debug)]
pub struct Damping {
    lambda: f64,
}

/// What to do with a trial point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Take the trial point and go on.
    Accept,
    /// Take the trial point; the fit has converged.
    AcceptConverged,
    /// Keep the current point and try a shorter step.
    Reject,
    /// Keep the current point; the fit has converged.
    Converged,
}

impl Default for Damping {
    fn default() -> Self {
        Damping { lambda: 1e-3 }
    }
}

impl Damping {
    pub fn lambda(self) -> f64 {
        self.lambda
    }

    /// Judges a trial point of cost `trial` against the current `cost`; `moved`: the step moved
    /// every parameter by less than xtol (relative).
    pub fn judge(&mut self, cost: f64, trial: f64, moved: bool, ftol: f64) -> Verdict {
        if trial >= cost && moved {
            return Verdict::Converged;
        }
        if trial < cost {
            let rel = (cost - trial) / cost;
            self.lambda = (self.lambda / 10.0).max(1e-15);
            return if rel < ftol || moved { Verdict::AcceptConverged } else { Verdict::Accept };
        }
        if self.reject() {
            Verdict::Converged
        } else {
            Verdict::Reject
        }
    }

    /// More damping after a step that could not be taken (or was rejected); true once λ is past
    /// any use.
    pub fn reject(&mut self) -> bool {
        self.lambda *= 10.0;
        self.lambda > 1e20
    }
}

#[cfg(test)]
mod tests {
    use super::{Damping, Verdict};

    #[test]
    fn the_rule_accepts_lower_costs_rejects_higher_ones_and_stops_on_tiny_steps() {
        let mut d = Damping::default();
        assert_eq!(d.judge(1.0, 0.5, false, 1e-9), Verdict::Accept);
        assert_eq!(d.lambda(), 1e-4);
        assert_eq!(d.judge(1.0, 1.0 - 1e-12, false, 1e-9), Verdict::AcceptConverged);
        assert_eq!(d.judge(1.0, 0.9, true, 1e-9), Verdict::AcceptConverged);
        let before = d.lambda();
        assert_eq!(d.judge(1.0, 2.0, false, 1e-9), Verdict::Reject);
        assert_eq!(d.lambda(), 10.0 * before);
        // A step within xtol that does not lower the cost ends the fit, λ untouched.
        assert_eq!(d.judge(1.0, 1.0, true, 1e-9), Verdict::Converged);
        assert_eq!(d.lambda(), 10.0 * before);
        // Rejections until λ is past any use.
        let mut d = Damping::default();
        let rejections = (1..).find(|_| d.judge(1.0, 2.0, false, 1e-9) == Verdict::Converged).unwrap();
        assert_eq!(rejections, 24);
        // λ has a floor.
        let mut d = Damping::default();
        for _ in 0..40 {
            d.judge(1.0, 0.5, false, 1e-9);
        }
        assert_eq!(d.lambda(), 1e-15);
    }
}
