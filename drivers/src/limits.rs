//! The ranges every number of `rig.toml` (and of the flags that stand for its fields) is held to:
//! NaN and infinities are in none of them, and each duration and count has a ceiling, so that no
//! value read can make a run hang, overflow a clock or reach a device as a nonsense target.

/// The largest magnitude of an angle read (soft limits, offsets, fixed azimuths, targets sent to
/// a positioner), degrees.
pub const MAX_DEGREES: f64 = 360.0;

/// An inclusive range of integers, with the unit its message gives.
#[derive(Clone, Copy, Debug)]
pub struct Count {
    pub min: u64,
    pub max: u64,
    pub unit: &'static str,
}

impl Count {
    /// Why `value` is out of range, if it is.
    pub fn check(self, value: u64) -> Result<(), String> {
        if (self.min..=self.max).contains(&value) {
            return Ok(());
        }
        Err(format!("{value} is outside [{}, {}]{}", self.min, self.max, self.unit))
    }
}

/// Each reply's timeout: at most a minute.
pub const TIMEOUT_MS: Count = Count { min: 1, max: 60_000, unit: " ms (at most a minute)" };
/// A move's or homing's timeout: at most an hour.
pub const MOVE_TIMEOUT_MS: Count = Count { min: 1, max: 3_600_000, unit: " ms (at most an hour)" };
/// A measurement's timeout: at most ten minutes.
pub const MEASURE_TIMEOUT_MS: Count = Count { min: 1, max: 600_000, unit: " ms (at most ten minutes)" };
/// The wait after a move: at most ten minutes.
pub const SETTLE_MS: Count = Count { min: 0, max: 600_000, unit: " ms (at most ten minutes)" };
/// Tries after a transient error.
pub const RETRIES: Count = Count { min: 0, max: 100, unit: "" };
pub const BAUD: Count = Count { min: 50, max: 4_000_000, unit: " baud" };
/// `faults.vanish_after`, `faults.unreference_after` (leave them out for never).
pub const AFTER: Count = Count { min: 1, max: u64::MAX, unit: " (leave it out for never)" };

fn within(value: f64, min: f64, max: f64, unit: &str) -> Result<(), String> {
    if value >= min && value <= max {
        return Ok(());
    }
    Err(format!("{value:?} is not in [{min}, {max}]{unit}"))
}

/// An angle (soft limit, offset, azimuth, target), degrees.
pub fn angle(value: f64) -> Result<(), String> {
    within(value, -MAX_DEGREES, MAX_DEGREES, "°")
}

/// A polar angle θ of the hemisphere, degrees.
pub fn polar(value: f64) -> Result<(), String> {
    within(value, 0.0, 90.0, "°")
}

pub fn separation(value: f64) -> Result<(), String> {
    within(value, 0.0, 90.0, "°")
}

/// A probability, TSON's k, an albedo.
pub fn fraction(value: f64) -> Result<(), String> {
    within(value, 0.0, 1.0, "")
}

/// TSON's σ, radians: above 0, at most the fit's bound.
pub fn sigma(value: f64) -> Result<(), String> {
    if value > 0.0 && value <= tson_engine::fit::SIGMA_MAX {
        return Ok(());
    }
    Err(format!("{value:?} is not in (0, {}] (radians)", tson_engine::fit::SIGMA_MAX))
}

/// A camera's shortest exposure relative to the rig's base exposure 1.
pub fn min_exposure(value: f64) -> Result<(), String> {
    within(value, 1e-6, 1.0, " (relative to the base exposure 1)")
}

/// The simulated camera's pixel value per unit radiance.
pub fn camera_gain(value: f64) -> Result<(), String> {
    within(value, 1e-6, 1e6, "")
}

/// How much faster simulated time runs.
pub fn speed(value: f64) -> Result<(), String> {
    within(value, 0.001, 10_000.0, " (times real time)")
}

/// A radiometer status code the simulator answers with (five digits, not 0).
pub fn error_code(value: i32) -> Result<(), String> {
    if (1..=99_999).contains(&value) {
        return Ok(());
    }
    Err(format!("{value} is outside [1, 99999]"))
}

/// An SMC100 controller address on its chain.
pub fn address(value: u8) -> Result<(), String> {
    if (1..=31).contains(&value) {
        return Ok(());
    }
    Err(format!("{value} is outside [1, 31]"))
}
