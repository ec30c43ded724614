//! Benchmarks: speed with its spread, and the error that goes with it, measured in one run and
//! returned as typed reports for a front end to print and write. `suite` is the whole report
//! (BENCHMARKS.md is one run's `Suite::markdown`), `fit` and `grid` its two focused parts, `data`
//! the simulated texels they fit, `scipy` the SciPy peer timed beside them.
//!
//! Timings are medians of repeated runs after an untimed one, with their minimum and maximum: a
//! shared machine moves single figures by tens of percent, so a figure without its spread says
//! little. Reports state only what the run measured.

pub mod data;
pub mod fit;
pub mod grid;
pub mod job;
pub mod page;
pub mod scipy;
pub mod suite;

use std::time::Instant;

use serde::Serialize;

use crate::Result;

/// Median, minimum and maximum of a set of timings, seconds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(mut seconds: Vec<f64>) -> Spread {
        seconds.sort_by(f64::total_cmp);
        let n = seconds.len();
        let median = if n % 2 == 1 { seconds[n / 2] } else { 0.5 * (seconds[n / 2 - 1] + seconds[n / 2]) };
        Spread { median, min: seconds[0], max: seconds[n - 1] }
    }

    /// The ratio `other / self` of the medians, and its range from the extreme timings of each.
    pub fn ratio_of(&self, other: &Spread) -> Ratio {
        Ratio { median: other.median / self.median, min: other.min / self.max, max: other.max / self.min }
    }
}

/// A speed ratio with its range.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Ratio {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

/// Times `f` once untimed, then `repeats` times.
pub fn time_runs(repeats: usize, mut f: impl FnMut() -> Result<()>) -> Result<Spread> {
    f()?;
    let mut seconds = Vec::with_capacity(repeats);
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        f()?;
        seconds.push(t.elapsed().as_secs_f64());
    }
    Ok(Spread::of(seconds))
}

/// The process's peak resident memory so far, bytes.
pub fn peak_rss() -> u64 {
    crate::host::peak_resident_bytes()
}
