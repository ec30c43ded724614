//! Where a run's time goes: seconds per named stage (decoding, upload, the kernel, …), added up
//! as the stages run and taken by whoever reports them (`tson fit`'s summary and `--verbose`).
//! One tally per process: a front end that runs jobs side by side takes it per job at its own
//! risk.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;

static TALLY: Mutex<BTreeMap<&'static str, f64>> = Mutex::new(BTreeMap::new());

/// Adds `seconds` to `stage`.
pub fn add(stage: &'static str, seconds: f64) {
    *TALLY.lock().unwrap_or_else(|p| p.into_inner()).entry(stage).or_default() += seconds;
}

/// Runs `f`, adding its time to `stage`.
pub fn time<R>(stage: &'static str, f: impl FnOnce() -> R) -> R {
    let started = Instant::now();
    let r = f();
    add(stage, started.elapsed().as_secs_f64());
    r
}

/// The tally so far, emptied.
pub fn take() -> BTreeMap<&'static str, f64> {
    std::mem::take(&mut *TALLY.lock().unwrap_or_else(|p| p.into_inner()))
}
