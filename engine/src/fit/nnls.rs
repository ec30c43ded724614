//! Non-negative least squares for the linear parameters of the scaled form, from the sums of its
//! normal equations: minimize ½ xᵀA x − bᵀx over x ≥ 0 for one or two columns. With two columns
//! the optimum is the unconstrained solution or one of the three faces of the quadrant, so the
//! closed form below is exact.

/// The solution and which columns are free (x > 0); `objective` is ½ xᵀA x − bᵀx.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nnls2 {
    pub x: [f64; 2],
    pub free: [bool; 2],
    pub objective: f64,
}

/// `a = [A00, A01, A11]` (symmetric), `b = [b0, b1]`.
pub fn nnls2(a: [f64; 3], b: [f64; 2]) -> Nnls2 {
    let objective = |x: [f64; 2]| {
        0.5 * (a[0] * x[0] * x[0] + 2.0 * a[1] * x[0] * x[1] + a[2] * x[1] * x[1]) - b[0] * x[0] - b[1] * x[1]
    };
    let mut best = Nnls2 { x: [0.0, 0.0], free: [false, false], objective: 0.0 };
    let mut consider = |x: [f64; 2], free: [bool; 2]| {
        let o = objective(x);
        if o < best.objective {
            best = Nnls2 { x, free, objective: o };
        }
    };
    // Both columns free, where A is well-conditioned enough to invert (in f64, relative 1e-12).
    let det = a[0] * a[2] - a[1] * a[1];
    if det > 1e-12 * a[0] * a[2] && det > 0.0 {
        let x = [(a[2] * b[0] - a[1] * b[1]) / det, (a[0] * b[1] - a[1] * b[0]) / det];
        if x[0] > 0.0 && x[1] > 0.0 {
            consider(x, [true, true]);
        }
    }
    // One column free.
    if a[0] > 0.0 && b[0] > 0.0 {
        consider([b[0] / a[0], 0.0], [true, false]);
    }
    if a[2] > 0.0 && b[1] > 0.0 {
        consider([0.0, b[1] / a[2]], [false, true]);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force_on_random_problems() {
        let mut seed = 1u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..300 {
            // A = MᵀM from random columns.
            let (m0, m1) = ([rand(), rand(), rand()], [rand(), rand(), rand()]);
            let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
            let a = [dot(m0, m0), dot(m0, m1), dot(m1, m1)];
            let b = [rand(), rand()];
            let s = nnls2(a, b);
            let mut brute = f64::INFINITY;
            for i in 0..=200 {
                for j in 0..=200 {
                    let x = [i as f64 * 0.05, j as f64 * 0.05];
                    brute = brute.min(
                        0.5 * (a[0] * x[0] * x[0] + 2.0 * a[1] * x[0] * x[1] + a[2] * x[1] * x[1])
                            - b[0] * x[0]
                            - b[1] * x[1],
                    );
                }
            }
            assert!(s.objective <= brute + 1e-12, "{a:?} {b:?}: {s:?} vs {brute}");
            assert!(s.x[0] >= 0.0 && s.x[1] >= 0.0);
        }
    }
}
