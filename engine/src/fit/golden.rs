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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bracket_shrinks_around_the_minimum() {
        for (want, steps) in [(0.3, 30), (0.0, 20), (1.0, 20), (0.61803, 40)] {
            let (lo, hi) = golden_section(0.0, 1.0, steps, |x: f64| (x - want).abs());
            let width = (0.5 * (5f64.sqrt() - 1.0)).powi(steps as i32);
            assert!(lo <= want + 1e-12 && want <= hi + 1e-12 && hi - lo <= width * 1.000001, "{want}: [{lo}, {hi}]");
        }
    }
}
