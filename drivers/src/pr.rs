//! Photo Research PR-655/670/7xx spectroradiometers in remote mode (docs/drivers.md#instrument-protocols), serial 8N1,
//! commands ending with CR: `PHOTO` enters remote mode, `D111`/`D110` report the model and serial
//! number, `D120` the spectral layout, `M5` measures and reports a spectrum (a header
//! `qqqqq,UUUU,peak,integrated,integrated-photon`, then one `wavelength,value` line per sample),
//! `Q` leaves remote mode. Every reply starts with a status code, 0000/00000 meaning OK.

use std::time::Duration;

use serde::Serialize;

use crate::error::{DriverError, Result};
use crate::port::LinePort;

/// What a non-zero status code means. Codes outside this table are reported by number.
pub fn status_meaning(code: i32) -> &'static str {
    match code.abs() {
        1 => "light too weak: the signal is below the instrument's range",
        2 => "overload: too much light for the aperture and exposure",
        3 => "cannot sync to the light source's frequency",
        4 => "the adaptive exposure did not settle",
        5 => "the shutter or filter wheel failed",
        _ => "an error code this driver does not know (see the instrument's manual)",
    }
}

/// Whether a second measurement may pass where this code failed: 3 (no sync to the lamp's
/// flicker) and 4 (the adaptive exposure did not settle) are of the moment; weak light, overload
/// and a failed shutter are not, and stop a run.
pub fn status_is_transient(code: i32) -> bool {
    matches!(code.abs(), 3 | 4)
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Identity {
    pub model: String,
    pub serial: String,
}

/// The spectral layout of `D120`: samples from `start` to `end` nm every `step` nm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    pub count: usize,
    pub start: f64,
    pub end: f64,
    pub step: f64,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Spectrum {
    pub wavelength_nm: Vec<f64>,
    pub radiance: Vec<f64>,
    pub peak_nm: f64,
    pub integrated: f64,
    pub integrated_photon: f64,
    /// The reply's header line as received.
    #[serde(skip)]
    pub raw_header: String,
}

pub struct PhotoResearch {
    pub port: LinePort,
    remote: bool,
    layout: Option<Layout>,
    /// How long a measurement may take (exposure and integration: seconds).
    pub measure_timeout: Duration,
}

impl PhotoResearch {
    pub fn new(port: LinePort, measure_timeout: Duration) -> PhotoResearch {
        PhotoResearch { port, remote: false, layout: None, measure_timeout }
    }

    /// The fields of a reply after checking its status code.
    fn fields<'a>(&self, command: &str, line: &'a str) -> Result<Vec<&'a str>> {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let code = fields[0];
        let valid = (4..=6).contains(&code.len()) && code.trim_start_matches('-').chars().all(|c| c.is_ascii_digit());
        if !valid {
            return Err(self.port.garbled(command, line, "a reply starts with a 4- or 5-digit status code"));
        }
        let value: i32 =
            code.parse().map_err(|_| self.port.garbled(command, line, "the status code is not a number"))?;
        if value != 0 {
            return Err(DriverError::Device {
                device: self.port.device().into(),
                command: command.into(),
                code: code.into(),
                meaning: status_meaning(value).into(),
                transient: status_is_transient(value),
            });
        }
        Ok(fields)
    }

    fn number(&self, command: &str, line: &str, field: &str) -> Result<f64> {
        field
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.port.garbled(command, line, format!("`{field}` is not a number")))
    }

    /// Enters remote mode (once per connection).
    pub async fn enter_remote(&mut self) -> Result<()> {
        if self.remote {
            return Ok(());
        }
        self.port.connect()?;
        self.port.drain().await;
        let reply = self.port.exchange("PHOTO", "\r").await?;
        if !reply.to_ascii_uppercase().contains("REMOTE MODE") {
            return Err(self.port.garbled("PHOTO", &reply, "expected ` REMOTE MODE`"));
        }
        self.remote = true;
        Ok(())
    }

    async fn query(&mut self, command: &str, min_fields: usize) -> Result<Vec<String>> {
        self.enter_remote().await?;
        let line = self.port.exchange(command, "\r").await.inspect_err(|_| self.remote = false)?;
        let fields = self.fields(command, &line)?;
        if fields.len() < min_fields {
            return Err(self.port.garbled(command, &line, format!("expected at least {min_fields} fields")));
        }
        Ok(fields.into_iter().map(str::to_string).collect())
    }

    pub async fn identify(&mut self) -> Result<Identity> {
        let model = self.query("D111", 2).await?[1].clone();
        let serial = self.query("D110", 2).await?[1].clone();
        Ok(Identity { model, serial })
    }

    pub async fn layout(&mut self) -> Result<Layout> {
        if let Some(l) = self.layout {
            return Ok(l);
        }
        let f = self.query("D120", 6).await?;
        let line = f.join(",");
        let count = f[1]
            .parse::<usize>()
            .ok()
            .filter(|&c| c >= 2)
            .ok_or_else(|| self.port.garbled("D120", &line, "the sample count is not a number ≥ 2"))?;
        let (start, end, step) = (
            self.number("D120", &line, &f[3])?,
            self.number("D120", &line, &f[4])?,
            self.number("D120", &line, &f[5])?,
        );
        if step.is_nan() || step <= 0.0 || ((end - start) / step + 1.0 - count as f64).abs() > 1e-6 {
            return Err(self.port.garbled(
                "D120",
                &line,
                format!("{count} samples do not span {start}–{end} nm in steps of {step}"),
            ));
        }
        let layout = Layout { count, start, end, step };
        self.layout = Some(layout);
        Ok(layout)
    }

    /// `M5`: measures and reads the spectrum, checking every line against the layout.
    /// After a reset the radiometer re-enters remote mode first (the layout is kept).
    pub async fn measure_spectrum(&mut self) -> Result<Spectrum> {
        let layout = self.layout().await?;
        self.enter_remote().await?;
        self.port.write(b"M5\r").await?;
        let header = self.port.read_line("M5", self.measure_timeout).await.inspect_err(|_| self.remote = false)?;
        let f = self.fields("M5", &header)?;
        if f.len() < 5 {
            return Err(self.port.garbled("M5", &header, "the header has 5 fields"));
        }
        let (peak_nm, integrated, integrated_photon) =
            (self.number("M5", &header, f[2])?, self.number("M5", &header, f[3])?, self.number("M5", &header, f[4])?);
        let mut spectrum = Spectrum {
            wavelength_nm: Vec::new(),
            radiance: Vec::new(),
            peak_nm,
            integrated,
            integrated_photon,
            raw_header: header.clone(),
        };
        for i in 0..layout.count {
            let line =
                self.port.read_line("M5", self.port.settings.timeout).await.inspect_err(|_| self.remote = false)?;
            let parts: Vec<&str> = line.split(',').map(str::trim).collect();
            if parts.len() != 2 {
                return Err(self.port.garbled(
                    "M5",
                    &line,
                    format!("spectrum line {} of {} is `wavelength,value`", i + 1, layout.count),
                ));
            }
            let (w, v) = (self.number("M5", &line, parts[0])?, self.number("M5", &line, parts[1])?);
            let expected = layout.start + i as f64 * layout.step;
            if (w - expected).abs() > 1e-6 * expected.max(1.0) {
                return Err(self.port.garbled("M5", &line, format!("expected the sample at {expected} nm")));
            }
            spectrum.wavelength_nm.push(w);
            spectrum.radiance.push(v);
        }
        Ok(spectrum)
    }

    pub async fn leave_remote(&mut self) -> Result<()> {
        if self.remote {
            self.port.write(b"Q\r").await?;
            self.remote = false;
        }
        Ok(())
    }

    /// After a transient error: drop the connection, so the next call reopens it and re-enters
    /// remote mode.
    pub fn reset_connection(&mut self) {
        self.port.disconnect();
        self.remote = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::port::scripted;

    fn radiometer(m5: &'static [u8]) -> PhotoResearch {
        let port = scripted::device(move |line| match line {
            "PHOTO" => b" REMOTE MODE\r\n".to_vec(),
            "D120" => b"00000,3,0.00,380,388,4\r\n".to_vec(),
            "M5" => m5.to_vec(),
            _ => Vec::new(),
        });
        PhotoResearch::new(port, Duration::from_secs(5))
    }

    /// A measurement that could not sync to the lamp, or whose exposure did not settle, may pass on
    /// a second try; weak light does not.
    #[tokio::test]
    async fn momentary_measurement_errors_are_tried_again_and_weak_light_is_not() {
        for (reply, transient) in [(&b"00003,0\r\n"[..], true), (b"00004,0\r\n", true), (b"00001,0\r\n", false)] {
            let e = radiometer(reply).measure_spectrum().await.unwrap_err();
            assert!(matches!(e, DriverError::Device { .. }), "{e}");
            assert_eq!(e.is_transient(), transient, "{e}");
        }
        let s =
            radiometer(b"00000,0,384,1.0e-3,2.0e12\r\n380,1e-4\r\n384,2e-4\r\n388,1e-4\r\n").measure_spectrum().await;
        assert_eq!(s.unwrap().radiance, vec![1e-4, 2e-4, 1e-4]);
    }

    /// A status code with a character changed on the wire is garbled (tried again), not a code.
    #[tokio::test]
    async fn a_garbled_status_code_is_a_garbled_reply() {
        let e = radiometer(b"00#01,0\r\n").measure_spectrum().await.unwrap_err();
        assert!(matches!(e, DriverError::Garbled { .. }) && e.is_transient(), "{e}");
    }
}
