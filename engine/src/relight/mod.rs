//! A fitted sample relit under any light and view from its maps (`tson render` and the viewer):
//! the per-texel weights of `shaders/relight.wgsl`, L_c = a_s·S + a_c·D, from grey maps (albedo
//! a(1 − k) and k: a_c = albedo, a_s = albedo·k/(1 − k)) or colour maps (albedo.R/G/B and
//! specular). Texels whose fit failed are marked invalid (drawn black). The texels can be resampled
//! to another size before they are relit ([`resample`]), and an exposure chosen from what the
//! picture holds ([`exposure`]).

pub mod exposure;
pub mod resample;

use crate::fit::Status;
use crate::maps::summary::{CapturesFound, Summary};
use crate::maps::Maps;
use crate::{Error, Result};

/// Two vectors per texel: [a_R, a_G, a_B, a_s] and [σ, valid, 0, 0] (relight.wgsl's layout).
pub fn texels(maps: &Maps) -> Result<Vec<[f32; 4]>> {
    let need = |name: &str| maps.get(name).ok_or_else(|| Error::invalid("maps", format!("no `{name}` layer")));
    let sigma = need("sigma")?;
    let status = maps.get("status");
    let rgb = maps.get("albedo.R").is_some() && maps.get("specular").is_some();
    let n = maps.width * maps.height;
    let mut out = Vec::with_capacity(2 * n);
    for i in 0..n {
        let (albedo, specular) = if rgb {
            ([need("albedo.R")?[i], need("albedo.G")?[i], need("albedo.B")?[i]], need("specular")?[i])
        } else {
            let (a, k) = (need("albedo")?[i], need("k")?[i].clamp(0.0, 0.999_999));
            ([a; 3], a * k / (1.0 - k))
        };
        let valid = status.is_none_or(|s| s[i] as u32 != Status::InvalidInput.code())
            && sigma[i].is_finite()
            && albedo.iter().chain(std::iter::once(&specular)).all(|v| v.is_finite());
        out.push([albedo[0], albedo[1], albedo[2], specular]);
        out.push([sigma[i].max(1e-3), if valid { 1.0 } else { 0.0 }, 0.0, 0.0]);
    }
    Ok(out)
}

/// The sample's size (mm) for maps: from the capture set their summary.json names, else 50 mm
/// wide with the maps' aspect ratio (with a warning saying why, where the summary names a capture
/// set that cannot be read).
pub fn sample_size_mm(maps_dir: &std::path::Path, maps: &Maps) -> ((f64, f64), Option<String>) {
    let fallback = (50.0, 50.0 * maps.height as f64 / maps.width.max(1) as f64);
    let Ok(summary) = Summary::read(maps_dir) else { return (fallback, None) };
    match summary.open_captures(maps_dir) {
        Ok(CapturesFound::Found(set)) => ((set.manifest.sample.width_mm, set.manifest.sample.height_mm), None),
        Ok(CapturesFound::Missing(why)) => (fallback, Some(format!("{why}; taking the sample as 50 mm wide"))),
        Err(e) => (fallback, Some(format!("{e}; taking the sample as 50 mm wide"))),
    }
}
