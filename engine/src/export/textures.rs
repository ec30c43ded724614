//! The per-texel weights an exported material is made of, from a maps folder's layers, and the
//! OpenEXR textures they are written as.
//!
//! The weights are relighting's (engine/src/relight.rs): L_c = a_s·S + a_c·D with a_c the diffuse
//! albedo per channel, a_s the specular weight and σ the roughness in radians. A texel whose fit
//! failed gets a_s = a_c = 0 (black, as `tson render` draws it).

use std::path::Path;

use exr::prelude::*;

use crate::maps::Maps;
use crate::relight;
use crate::{Error, Result};

/// The weights of every texel, row-major (texel i = y·width + x; row 0 at the sample's top).
#[derive(Clone, Debug)]
pub struct MaterialWeights {
    pub width: usize,
    pub height: usize,
    /// σ, radians (at least 10⁻³, as relighting takes it).
    pub sigma: Vec<f32>,
    /// a_s.
    pub specular: Vec<f32>,
    /// a_c per channel.
    pub albedo: Vec<[f32; 3]>,
}

impl MaterialWeights {
    pub fn from_maps(maps: &Maps) -> Result<MaterialWeights> {
        let texels = relight::texels(maps)?;
        let n = maps.width * maps.height;
        let (mut sigma, mut specular, mut albedo) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for pair in texels.chunks_exact(2) {
            let ([r, g, b, s], [sig, valid, _, _]) = (pair[0], pair[1]);
            let on = if valid > 0.0 { 1.0 } else { 0.0 };
            sigma.push(sig);
            specular.push(s * on);
            albedo.push([r * on, g * on, b * on]);
        }
        Ok(MaterialWeights { width: maps.width, height: maps.height, sigma, specular, albedo })
    }
}

/// Writes an OpenEXR file of f32 `channels` (named as readers expect: `Y` for one value, `R`,
/// `G`, `B` for colour), uncompressed-lossless.
pub fn write_exr(path: &Path, width: usize, height: usize, channels: Vec<(&str, Vec<f32>)>) -> Result<()> {
    let channels: Vec<AnyChannel<FlatSamples>> =
        channels.into_iter().map(|(name, v)| AnyChannel::new(name, FlatSamples::F32(v))).collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        crate::maps::MAPS_ENCODING,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    Image::from_layer(layer).write().to_file(path).map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
}
