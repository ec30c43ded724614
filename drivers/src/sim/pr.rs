//! A simulated Photo Research PR-670 in remote mode, as the `pr` driver speaks to it: nothing is
//! answered before `PHOTO` (answered ` REMOTE MODE`), and `Q` leaves remote mode silently; replies
//! start with a status code, 00000 meaning OK. `D111` reports the model, `D110` the serial number,
//! `D120` the spectral layout (101 samples, 380–780 nm every 4 nm); `M5` measures, taking seconds
//! as a real one does, and reports a header `00000,0,peak,integrated,integrated-photon` and one
//! `wavelength,value` line per sample, `M1` the luminance and chromaticity. A measurement fails with
//! `faults.error_code` on a `faults.device_error` share of them; an unknown command is answered
//! `-0010`. The light is illuminant A, scaled by the sample's radiance at the axes' geometry.

use std::time::Duration;

use rand::Rng;

use super::{Protocol, World};

/// The lamp's relative spectral power: a blackbody at 2856 K (CIE illuminant A), 1 at 560 nm.
fn illuminant_a(nm: f64) -> f64 {
    let planck = |l: f64| 1.0 / (l.powi(5) * ((1.4388e7 / (l * 2856.0)).exp() - 1.0));
    planck(nm) / planck(560.0)
}

const PR_LAYOUT: (usize, f64, f64, f64) = (101, 380.0, 780.0, 4.0);

/// One connection to the radiometer: whether `PHOTO` has put it in remote mode.
#[derive(Default)]
pub(super) struct Pr670 {
    remote: bool,
}

impl Protocol for Pr670 {
    fn line(&mut self, line: &str, w: &mut World) -> (Duration, Option<String>) {
        let ok = |s: &str| Some(format!("00000,{s}\r\n"));
        if line == "PHOTO" {
            self.remote = true;
            return (w.scale(0.05), Some(" REMOTE MODE\r\n".into()));
        }
        if !self.remote {
            return (Duration::ZERO, None);
        }
        match line {
            "Q" => {
                self.remote = false;
                (Duration::ZERO, None)
            }
            "D111" => (w.scale(0.02), ok("PR-670")),
            "D110" => (w.scale(0.02), ok("67081234")),
            "D120" => {
                let (n, a, b, s) = PR_LAYOUT;
                (w.scale(0.02), ok(&format!("{n},0.00,{a:.0},{b:.0},{s:.0}")))
            }
            "M1" | "M5" => {
                let f = w.config.faults.clone();
                let delay = w.scale(2.5);
                if w.rng.random::<f64>() < f.device_error {
                    return (delay, Some(format!("{:05},0\r\n", f.error_code.abs())));
                }
                let l = w.radiance();
                let (n, a, _, s) = PR_LAYOUT;
                let spectrum: Vec<(f64, f64)> = (0..n)
                    .map(|i| {
                        let nm = a + i as f64 * s;
                        (nm, 0.01 * l * illuminant_a(nm))
                    })
                    .collect();
                let integrated: f64 = spectrum.iter().map(|p| p.1 * s).sum();
                let photon: f64 = spectrum.iter().map(|p| p.1 * s * p.0 * 5.034e15).sum();
                let peak = spectrum.iter().max_by(|x, y| x.1.total_cmp(&y.1)).map_or(a, |p| p.0);
                if line == "M1" {
                    return (delay, ok(&format!("0,{:.5e},0.4476,0.4074", 683.0 * integrated)));
                }
                let mut reply = format!("00000,0,{peak:.0},{integrated:.6e},{photon:.6e}\r\n");
                for (nm, v) in spectrum {
                    reply += &format!("{nm:.0},{v:.6e}\r\n");
                }
                (delay, Some(reply))
            }
            _ => (Duration::ZERO, Some("-0010\r\n".into())),
        }
    }
}
