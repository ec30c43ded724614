//! What a finished fit should tell its user (docs/fitting.md#warnings-after-a-fit): maps that were
//! written but may not mean what they seem. `tson fit` prints each on standard error, records them
//! in summary.json's `warnings`, and with `--strict` exits 3 when there is any.

use serde::{Deserialize, Serialize};

use super::stats::MapStats;
use crate::capture::design::DesignCheck;
use crate::capture::masks::CaptureMasks;
use crate::capture::Manifest;
use crate::fit::Status;

/// More texels than this fraction not `converged` is worth a warning.
pub const NOT_CONVERGED_MAX: f64 = 0.01;
/// A capture with more than this fraction of its texels saturated or dark is mostly lost, and a
/// set with more than this fraction of such captures is worth a warning.
pub const MOSTLY: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// More than `NOT_CONVERGED_MAX` of the texels did not converge.
    NotConverged,
    /// The median albedo is above 1: the exposure or the units are wrong.
    AlbedoAboveOne,
    /// Most captures are mostly saturated or dark.
    SaturatedOrDark,
    /// `auto` kept TSON where the design does not sample the specular lobe.
    UndeterminedModel,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    pub kind: WarningKind,
    pub message: String,
}

fn percent(part: usize, whole: usize) -> f64 {
    100.0 * part as f64 / whole.max(1) as f64
}

/// The warnings of a fit of `manifest`'s captures (with `masks`, judged by `design`) that gave
/// `stats`.
pub fn after_fit(stats: &MapStats, masks: &[CaptureMasks], manifest: &Manifest, design: &DesignCheck) -> Vec<Warning> {
    let mut out = Vec::new();
    let texels = stats.texels;
    let converged = stats.status.get(Status::Converged.name()).copied().unwrap_or(0);
    let not = texels - converged.min(texels);
    if not as f64 > NOT_CONVERGED_MAX * texels as f64 {
        let counts: Vec<String> = stats
            .status
            .iter()
            .filter(|(name, _)| *name != Status::Converged.name())
            .map(|(name, n)| format!("{n} {name}"))
            .collect();
        out.push(Warning {
            kind: WarningKind::NotConverged,
            message: format!(
                "{not} of {texels} texels ({:.1} %) did not converge ({}); the `status` layer of maps.exr shows where \
                 (docs/fitting.md#statuses)",
                percent(not, texels),
                counts.join(", ")
            ),
        });
    }
    if stats.median_albedo > 1.0 {
        let without = manifest.images.iter().filter(|im| im.exposure.is_none()).count();
        let exposure = if without > 0 {
            format!("{without} of {} images give no `exposure` (1 is assumed)", manifest.images.len())
        } else {
            "the images' `exposure`".to_string()
        };
        out.push(Warning {
            kind: WarningKind::AlbedoAboveOne,
            message: format!(
                "the median albedo is {:.3}, above 1, which no surface reflects: check {exposure}, the images' \
                 `encoding` (an sRGB image read as linear is too bright), or that values are radiance relative to the \
                 head-on irradiance",
                stats.median_albedo
            ),
        });
    }
    let mostly = |count: u64, m: &CaptureMasks| count as f64 > MOSTLY * m.texels as f64;
    let saturated = masks.iter().filter(|m| mostly(m.saturated, m)).count();
    let dark = masks.iter().filter(|m| !mostly(m.saturated, m) && mostly(m.dark, m)).count();
    let lost = masks.iter().filter(|m| mostly(m.saturated + m.dark, m)).count();
    if lost as f64 > MOSTLY * masks.len() as f64 {
        out.push(Warning {
            kind: WarningKind::SaturatedOrDark,
            message: format!(
                "{lost} of {} captures have more than half their texels saturated or dark ({saturated} mostly \
                 saturated, {dark} mostly dark): expose them again (shorter where saturated, longer where dark), or \
                 check `saturation` and `black` in captures.json",
                masks.len()
            ),
        });
    }
    let tson = stats.model.get("tson").copied().unwrap_or(0);
    if design.model("tson").is_some_and(|m| !m.determined) && tson as f64 > NOT_CONVERGED_MAX * texels as f64 {
        out.push(Warning {
            kind: WarningKind::UndeterminedModel,
            message: format!(
                "auto kept tson at {tson} of {texels} texels ({:.1} %), but this capture set cannot determine it ({}): \
                 their k is not measured",
                percent(tson, texels),
                design.model("tson").and_then(|m| m.missing.clone()).unwrap_or_default()
            ),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::manifest::{ImageEntry, Sample};
    use crate::geometry::Angles;

    fn manifest(n: usize, exposure: Option<f64>) -> Manifest {
        let sample = Sample {
            name: "x".into(),
            width_mm: 1.0,
            height_mm: 1.0,
            camera_distance_mm: None,
            light_distance_mm: None,
        };
        let images = (0..n)
            .map(|j| ImageEntry {
                exposure,
                ..ImageEntry::new(
                    format!("{j}.png"),
                    Angles { theta: 30.0, phi: 180.0 },
                    Angles { theta: 10.0 * j as f64, phi: 0.0 },
                )
            })
            .collect();
        Manifest::new(sample, images)
    }

    fn stats(converged: usize, singular: usize, albedo: f64) -> MapStats {
        let mut s = MapStats { texels: converged + singular, median_albedo: albedo, ..Default::default() };
        s.status.insert("converged".into(), converged);
        if singular > 0 {
            s.status.insert("singular".into(), singular);
        }
        s
    }

    fn kinds(w: &[Warning]) -> Vec<WarningKind> {
        w.iter().map(|w| w.kind).collect()
    }

    #[test]
    fn each_warning_fires_above_its_threshold_and_not_below() {
        let m = manifest(6, Some(2.0));
        let clean = CaptureMasks { texels: 100, ..Default::default() };
        let design = DesignCheck::of(&m, &[]);
        let quiet = after_fit(&stats(1000, 10, 0.4), &[clean; 6], &m, &design);
        assert!(quiet.is_empty(), "{quiet:?}");
        let w = after_fit(&stats(1000, 11, 0.4), &[clean; 6], &m, &design);
        assert_eq!(kinds(&w), [WarningKind::NotConverged]);
        assert!(w[0].message.contains("11 of 1011 texels") && w[0].message.contains("11 singular"), "{w:?}");
        // Above 1 without exposures: says how many images lack one.
        let bare = manifest(6, None);
        let w = after_fit(&stats(10, 0, 1.11), &[clean; 6], &bare, &design);
        assert_eq!(kinds(&w), [WarningKind::AlbedoAboveOne]);
        assert!(w[0].message.contains("1.110") && w[0].message.contains("6 of 6 images give no `exposure`"), "{w:?}");
        // Four of six captures mostly saturated or dark; three of six is not most.
        let saturated = CaptureMasks { texels: 100, saturated: 51, ..Default::default() };
        let dark = CaptureMasks { texels: 100, dark: 60, ..Default::default() };
        let masks = [saturated, saturated, saturated, dark, clean, clean];
        let w = after_fit(&stats(10, 0, 0.4), &masks, &m, &design);
        assert_eq!(kinds(&w), [WarningKind::SaturatedOrDark]);
        assert!(w[0].message.contains("4 of 6 captures") && w[0].message.contains("3 mostly saturated, 1 mostly dark"));
        let masks = [saturated, saturated, dark, clean, clean, clean];
        assert!(after_fit(&stats(10, 0, 0.4), &masks, &m, &design).is_empty());
        // `auto` keeping TSON on a design that does not sample the lobe (every view on the
        // light's side).
        let mut off = manifest(6, Some(1.0));
        for (j, im) in off.images.iter_mut().enumerate() {
            im.view = Angles { theta: 20.0 + 10.0 * j as f64, phi: 180.0 };
        }
        let design = DesignCheck::of(&off, &[]);
        let mut auto = stats(100, 0, 0.4);
        auto.model.insert("tson".into(), 2);
        let w = after_fit(&auto, &[clean; 6], &off, &design);
        assert_eq!(kinds(&w), [WarningKind::UndeterminedModel]);
        assert!(w[0].message.contains("2 of 100 texels") && w[0].message.contains("specular lobe"), "{w:?}");
        auto.model.insert("tson".into(), 1);
        assert!(after_fit(&auto, &[clean; 6], &off, &design).is_empty());
    }
}
