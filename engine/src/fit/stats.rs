//! The statistics every fit reports, from its final parameters: the cost ½Σw·r², Σw and the
//! normal equations JᵀJ, Jᵀr over the model's fitted parameters, and the linear algebra their
//! standard errors and rank tests need (small fixed-size inverses, run once per fit of batches of
//! millions).

use super::{Data, Design, FitModel, Form};
use crate::model::ObservationGeometry;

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
    let p = model.fitted_params(design.form).len();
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
        let pivot_row = a[c];
        for row in a[c + 1..n].iter_mut() {
            let f = row[c] / p;
            for (x, q) in row[c..n].iter_mut().zip(&pivot_row[c..n]) {
                *x -= f * q;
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
