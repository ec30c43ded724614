//! Per-texel maps as one OpenEXR layer of named f32 channels (`sigma`, `k`, `albedo` or
//! `albedo.R/G/B`, `rms`, `status`, `model`, …), as `tson fit` writes and `tson simulate` writes its
//! ground truth.

use std::path::Path;

use exr::prelude::*;

use crate::{Error, Result as TsonResult};

/// Named maps of `width × height` texels, row-major (texel i = y·width + x).
#[derive(Clone, Debug, Default)]
pub struct Maps {
    pub width: usize,
    pub height: usize,
    pub layers: Vec<(String, Vec<f32>)>,
}

impl Maps {
    pub fn new(width: usize, height: usize) -> Maps {
        Maps { width, height, layers: Vec::new() }
    }

    pub fn push(&mut self, name: &str, values: Vec<f32>) {
        assert_eq!(values.len(), self.width * self.height, "layer {name}");
        self.layers.push((name.to_string(), values));
    }

    pub fn get(&self, name: &str) -> Option<&[f32]> {
        self.layers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    pub fn write_exr(&self, path: &Path) -> TsonResult<()> {
        let channels: Vec<AnyChannel<FlatSamples>> =
            self.layers.iter().map(|(name, v)| AnyChannel::new(name.as_str(), FlatSamples::F32(v.clone()))).collect();
        let layer = Layer::new(
            (self.width, self.height),
            LayerAttributes::named("tson"),
            exr::prelude::Encoding::FAST_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(channels)),
        );
        Image::from_layer(layer)
            .write()
            .to_file(path)
            .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
    }

    pub fn read_exr(path: &Path) -> TsonResult<Maps> {
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_file(path)
            .map_err(|e| Error::invalid(path.display().to_string(), format!("cannot read it as OpenEXR: {e}")))?;
        let size = image.layer_data.size;
        let mut maps = Maps::new(size.width(), size.height());
        for channel in &image.layer_data.channel_data.list {
            maps.push(&channel.name.to_string(), channel.sample_data.values_as_f32().collect());
        }
        Ok(maps)
    }
}
