//! Golden-section search for the minimum of a function unimodal on an interval (Kiefer 1953;
//! Press et al., "Numerical Recipes", §10.2): each step keeps the part of the bracket that holds
//! the lower of two interior points and reuses that point, so the bracket shrinks by
//! (√5 − 1)/2 per evaluation.

/// The bracket [lo, hi] left after `steps` steps from [lo, hi].
pub fn golden_section(mut lo: f64, mut hi: f64, steps: usize, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - golden * (hi - lo), lo + golden * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..steps {
        if fa <= fb {
            (hi, b, fb) = (b, a, fa);
            a = hi - golden * (hi - lo);
            fa = f(a);
        } else {
            (lo, a, fa) = (a, b, fb);
            b = lo + golden * (hi - lo);
            fb = f(b);
        }
    }
    (lo, hi)
}

/// A minimum near `x0` (one found in lower precision, within about `h` of the true one) made
/// that of `f` on [lo, hi]: one parabolic step from f at three points h apart around x0 (moved
/// inward to lie in the range), its vertex held within 2h of their middle and to the range; the
/// least of x0, the three points and the vertex. Returns the point and f there.
pub fn parabolic_step(x0: f64, h: f64, (lo, hi): (f64, f64), f: impl Fn(f64) -> f64) -> (f64, f64) {
    let x0 = x0.clamp(lo, hi);
    let mut best = (x0, f(x0));
    let mut consider = |x: f64, fx: f64| {
        if fx < best.1 {
            best = (x, fx);
        }
    };
    if hi - lo < 2.0 * h {
        return best;
    }
    let c = x0.clamp(lo + h, hi - h);
    let (fm, f0, fp) = (f(c - h), f(c), f(c + h));
    for (x, fx) in [(c - h, fm), (c, f0), (c + h, fp)] {
        consider(x, fx);
    }
    let curvature = fm + fp - 2.0 * f0;
    if curvature > 0.0 {
        let x = (c + 0.5 * h * (fm - fp) / curvature).clamp(c - 2.0 * h, c + 2.0 * h).clamp(lo, hi);
        consider(x, f(x));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parabolic_step_lands_on_a_quadratics_minimum() {
        let f = |x: f64| 3.0 * (x - 0.3015).powi(2) + 1.0;
        let (x, fx) = parabolic_step(0.3, 1e-3, (0.0, 1.0), f);
        assert!((x - 0.3015).abs() < 1e-12 && (fx - 1.0).abs() < 1e-15, "{x} {fx}");
        // Near an end the points move inward: a minimum 5·10⁻⁴ below the end is found from it.
        let (x, _) = parabolic_step(1.0, 1e-3, (0.0, 1.0), |x: f64| (x - 0.9995).powi(2));
        assert!((x - 0.9995).abs() < 1e-12, "{x}");
        // A minimum held by the end stays there.
        let (x, _) = parabolic_step(0.9999, 1e-3, (0.0, 1.0), |x: f64| -x);
        assert_eq!(x, 1.0);
    }

    #[test]
    fn the_bracket_shrinks_around_the_minimum() {
        for (want, steps) in [(0.3, 30), (0.0, 20), (1.0, 20), (0.61803, 40)] {
            let (lo, hi) = golden_section(0.0, 1.0, steps, |x: f64| (x - want).abs());
            let width = (0.5 * (5f64.sqrt() - 1.0)).powi(steps as i32);
            assert!(lo <= want + 1e-12 && want <= hi + 1e-12 && hi - lo <= width * 1.000001, "{want}: [{lo}, {hi}]");
        }
    }
}
