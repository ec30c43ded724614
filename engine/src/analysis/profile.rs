//! Surface profile parameters (the paper's Table 1, docs/analyses.md#surface-profile-parameters) of a profile line z(x) sampled at
//! equal steps: Rt = max − min; Ra = mean |z − z̄|; the line split into five equal sections,
//! Rmax = the largest section's peak-to-valley height and Rz = their mean; σ = the standard
//! deviation (over the n − 1 steps, population form) of the local slope angle atan(Δz/Δx) in
//! radians — the quantity the TSON model's σ stands for.

use std::path::Path;

use serde::Serialize;

use crate::{Error, Result};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct ProfileParameters {
    pub Rt: f64,
    pub Ra: f64,
    pub Rmax: f64,
    pub Rz: f64,
    pub sigma: f64,
}

/// The parameters of one line: x and z in the same unit (the paper's µm); σ in radians.
pub fn parameters(x: &[f64], z: &[f64]) -> Result<ProfileParameters> {
    let n = z.len();
    if x.len() != n {
        return Err(Error::invalid("profile", format!("{} x values and {n} z values", x.len())));
    }
    if n < 10 {
        return Err(Error::invalid("profile", format!("{n} points; at least 10 are needed (five sections of two)")));
    }
    let step = (x[n - 1] - x[0]) / (n - 1) as f64;
    for (i, w) in x.windows(2).enumerate() {
        let dx = w[1] - w[0];
        if !(dx > 0.0) || ((dx - step).abs() > 1e-6 * step.abs()) {
            return Err(Error::invalid(
                "profile",
                format!("x must rise in equal steps: step {} at point {} (the mean step is {step})", dx, i + 2),
            ));
        }
    }
    let (lo, hi) = extent(z);
    let mean = z.iter().sum::<f64>() / n as f64;
    let ra = z.iter().map(|v| (v - mean).abs()).sum::<f64>() / n as f64;
    let sections: Vec<f64> = (0..5)
        .map(|s| {
            let (lo, hi) = extent(&z[s * n / 5..(s + 1) * n / 5]);
            hi - lo
        })
        .collect();
    let slopes: Vec<f64> =
        x.windows(2).zip(z.windows(2)).map(|(x, z)| ((z[1] - z[0]) / (x[1] - x[0])).atan()).collect();
    let slope_mean = slopes.iter().sum::<f64>() / slopes.len() as f64;
    let variance = slopes.iter().map(|s| (s - slope_mean).powi(2)).sum::<f64>() / slopes.len() as f64;
    Ok(ProfileParameters {
        Rt: hi - lo,
        Ra: ra,
        Rmax: sections.iter().copied().fold(0.0, f64::max),
        Rz: sections.iter().sum::<f64>() / 5.0,
        sigma: variance.sqrt(),
    })
}

fn extent(z: &[f64]) -> (f64, f64) {
    z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}

/// The mean of each parameter over several lines.
pub fn mean(lines: &[ProfileParameters]) -> ProfileParameters {
    let n = lines.len().max(1) as f64;
    let sum = |f: fn(&ProfileParameters) -> f64| lines.iter().map(f).sum::<f64>() / n;
    ProfileParameters {
        Rt: sum(|p| p.Rt),
        Ra: sum(|p| p.Ra),
        Rmax: sum(|p| p.Rmax),
        Rz: sum(|p| p.Rz),
        sigma: sum(|p| p.sigma),
    }
}

/// Reads a profile line: CSV `x,z` (a header line allowed) or two whitespace-separated columns;
/// `#` starts a comment. Errors name the file and line.
pub fn read(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let text = crate::table::read_text(path)?;
    let (mut x, mut z) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = if line.contains(',') {
            line.split(',').map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        let at = |what: String| Error::invalid(format!("{}:{}", path.display(), i + 1), what);
        if fields.len() != 2 {
            return Err(at(format!("expected two columns (x, z), found {}", fields.len())));
        }
        match (fields[0].parse::<f64>(), fields[1].parse::<f64>()) {
            (Ok(a), Ok(b)) if a.is_finite() && b.is_finite() => {
                x.push(a);
                z.push(b);
            }
            _ if x.is_empty() && fields[0].parse::<f64>().is_err() && fields[1].parse::<f64>().is_err() => {} // a header
            _ => return Err(at(format!("`{line}` is not two finite numbers"))),
        }
    }
    if x.is_empty() {
        return Err(Error::invalid(path.display().to_string(), "no data rows"));
    }
    Ok((x, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1e-300)
    }

    #[test]
    fn a_sampled_sine_has_its_closed_form_parameters() {
        // N = 40 samples a period, 10 periods (two a section): samples hit ±A exactly.
        let (a, period, per) = (12.5, 200.0, 40usize);
        let n = 10 * per;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * period / per as f64).collect();
        let z: Vec<f64> = (0..n).map(|i| a * (2.0 * std::f64::consts::PI * i as f64 / per as f64).sin()).collect();
        let p = parameters(&x, &z).unwrap();
        assert!(close(p.Rt, 2.0 * a) && close(p.Rmax, 2.0 * a) && close(p.Rz, 2.0 * a), "{p:?}");
        // Σ_k |sin(2πk/N)| over a period is 2·cot(π/N).
        let ra = a * 2.0 / per as f64 / (std::f64::consts::PI / per as f64).tan();
        assert!(close(p.Ra, ra), "Ra {} vs {ra}", p.Ra);
    }

    #[test]
    fn a_triangle_wave_has_one_slope_angle() {
        // Vertices on samples: every step rises or falls by 4A/P; as many rise as fall.
        let (a, period, per) = (30.0, 400.0, 20usize);
        let n = 10 * per + 1;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * period / per as f64).collect();
        let z: Vec<f64> = (0..n)
            .map(|i| {
                let t = (i % per) as f64 / per as f64;
                a * if t < 0.5 { 4.0 * t - 1.0 } else { 3.0 - 4.0 * t }
            })
            .collect();
        let p = parameters(&x[..n - 1], &z[..n - 1]).unwrap();
        let p_full = parameters(&x, &z).unwrap();
        assert!(close(p_full.sigma, (4.0 * a / period).atan()), "σ {} vs {}", p_full.sigma, (4.0 * a / period).atan());
        assert!(close(p.Rt, 2.0 * a) && close(p.Rmax, 2.0 * a) && close(p.Rz, 2.0 * a), "{p:?}");
        // Mean |z| of the sampled ramps is exactly A/2.
        assert!(close(p.Ra, a / 2.0), "Ra {}", p.Ra);
    }

    #[test]
    fn a_step_has_its_closed_form_parameters() {
        let (n, h, dx, high) = (100usize, 7.0, 2.0, 30usize);
        let x: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
        let z: Vec<f64> = (0..n).map(|i| if i >= n - high { h } else { 0.0 }).collect();
        let p = parameters(&x, &z).unwrap();
        let f = high as f64 / n as f64;
        let angle = (h / dx).atan();
        let steps = (n - 1) as f64;
        assert!(close(p.Rt, h) && close(p.Rmax, h) && close(p.Rz, h / 5.0), "{p:?}");
        assert!(close(p.Ra, 2.0 * h * f * (1.0 - f)), "Ra {}", p.Ra);
        assert!(close(p.sigma, angle * (steps - 1.0).sqrt() / steps), "σ {}", p.sigma);
    }

    #[test]
    fn uneven_steps_and_short_lines_are_refused() {
        assert!(parameters(&[0.0, 1.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0], &[0.0; 10]).is_err());
        assert!(parameters(&[0.0, 1.0], &[0.0, 1.0]).is_err());
    }
}
