//! How much of each capture the fit can use: its texels counted by what masks them. A texel of a
//! capture is valid when every channel holds a number; otherwise it is saturated (some channel
//! at the format's maximum or the image's `saturation`: +∞ in the decoded plane), else dark (some
//! channel at or below `black`: −∞), else missing (NaN: outside a rectified view) — the one reason
//! named per texel, in that order.

use serde::{Deserialize, Serialize};

/// One capture's texels by mask.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CaptureMasks {
    pub texels: u64,
    pub saturated: u64,
    pub dark: u64,
    pub missing: u64,
}

impl CaptureMasks {
    /// The counts of a decoded plane: `values` interleaved, `channels` per texel.
    pub fn of(values: &[f32], channels: usize) -> CaptureMasks {
        let mut m = CaptureMasks { texels: (values.len() / channels.max(1)) as u64, ..Default::default() };
        for texel in values.chunks_exact(channels.max(1)) {
            m.count(texel);
        }
        m
    }

    /// Counts one texel's channels by their mask, where it has one (`texels` is not counted).
    pub fn count(&mut self, texel: &[f32]) {
        if texel.iter().all(|v| v.is_finite()) {
            return;
        }
        if texel.contains(&f32::INFINITY) {
            self.saturated += 1;
        } else if texel.contains(&f32::NEG_INFINITY) {
            self.dark += 1;
        } else {
            self.missing += 1;
        }
    }

    /// The counts of two disjoint parts of a capture (bands of its rows) together.
    pub fn plus(self, other: CaptureMasks) -> CaptureMasks {
        CaptureMasks {
            texels: self.texels + other.texels,
            saturated: self.saturated + other.saturated,
            dark: self.dark + other.dark,
            missing: self.missing + other.missing,
        }
    }

    /// Texels with every channel valid.
    pub fn valid(&self) -> u64 {
        self.texels - self.saturated - self.dark - self.missing
    }

    /// `count` as a fraction of the texels (0 for an empty capture).
    pub fn fraction(&self, count: u64) -> f64 {
        if self.texels == 0 {
            0.0
        } else {
            count as f64 / self.texels as f64
        }
    }

    /// The fraction of texels masked for any reason.
    pub fn masked_fraction(&self) -> f64 {
        self.fraction(self.texels - self.valid())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_masked_texel_is_counted_once_by_its_first_reason() {
        let (inf, nan) = (f32::INFINITY, f32::NAN);
        // Five RGB texels: valid, saturated red, dark blue, saturated and dark, missing.
        let values = [
            0.1, 0.2, 0.3, //
            inf, 0.2, 0.3, //
            0.1, 0.2, -inf, //
            -inf, inf, 0.3, //
            nan, nan, nan,
        ];
        let m = CaptureMasks::of(&values, 3);
        assert_eq!(m, CaptureMasks { texels: 5, saturated: 2, dark: 1, missing: 1 });
        assert_eq!(m.valid(), 1);
        assert!((m.masked_fraction() - 0.8).abs() < 1e-12);
        assert_eq!(CaptureMasks::of(&[1.0, -inf], 1).dark, 1);
    }
}
