//! Capture images as OpenEXR: read by rows (a band of texel rows decodes only the chunks that
//! hold it) and written in the layout that makes that cheap — uncompressed f32 scanlines, one
//! row a chunk, so that a band reads exactly its rows and reading is copying (noisy floats
//! compress little, and ZIP would cost more to write and read than it saves) — by the simulator
//! and by `tson captures convert`. A colour image has the channels R, G and B; a grey one Y.

use std::ops::Range;
use std::path::Path;

use exr::prelude::*;

use super::stored::{FileLevels, Stored, Values};
use super::Encoding;
use crate::{Error, Result};

/// An OpenEXR file's R, G and B, or Y (of its first layer, at full resolution) as f32, of the rows
/// `rows` only (None: every row). `raw_bytes` counts the samples of every chunk decompressed.
pub fn read(path: &Path, rows: Option<Range<usize>>) -> Result<Stored> {
    use exr::block::reader::ChunksReader;
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    let exr_error = |e: exr::error::Error| bad(format!("cannot read it as OpenEXR: {e}"));
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot open it: {e}")))?;
    let reader = exr::block::read(std::io::BufReader::new(file), false).map_err(exr_error)?;
    let header = reader.headers().first().ok_or_else(|| bad("cannot read it as OpenEXR: no layer".into()))?;
    let (width, height) = (header.layer_size.width(), header.layer_size.height());
    let rows = rows.unwrap_or(0..height);
    super::stored::check_rows(&rows, height, path)?;
    let names = channel_names(header, path)?;
    let channels = names.len();
    let channel_of: Vec<Option<usize>> =
        header.channels.list.iter().map(|c| names.iter().position(|n| c.name.eq(n))).collect();
    let types: Vec<SampleType> = header.channels.list.iter().map(|c| c.sample_type).collect();
    let mut values = vec![0f32; width * rows.len() * channels];
    let mut decoded = 0u64;
    let wanted = |y: usize, h: usize| y < rows.end && y + h > rows.start;
    reader
        .filter_chunks(false, |meta, tile, block| {
            block.layer == 0
                && !meta.headers[0].deep
                && tile.is_largest_resolution_level()
                && wanted(block.pixel_position.y(), block.pixel_size.height())
        })
        .map_err(exr_error)?
        // One image at a time: the caller reads the images in parallel.
        .decompress_sequential(false, |meta, block| {
            for line in block.lines(&meta.headers[0].channels) {
                let at = line.location;
                let Some(c) = channel_of[at.channel] else { continue };
                decoded += (at.sample_count * 4) as u64;
                if !rows.contains(&at.position.y()) {
                    continue;
                }
                let start = ((at.position.y() - rows.start) * width + at.position.x()) * channels + c;
                let out = values[start..].iter_mut().step_by(channels);
                let put = |o: &mut f32, v: exr::error::Result<f32>| -> exr::error::UnitResult {
                    *o = v?;
                    Ok(())
                };
                match types[at.channel] {
                    SampleType::F16 => {
                        out.zip(line.read_samples::<f16>()).try_for_each(|(o, v)| put(o, v.map(f16::to_f32)))
                    }
                    SampleType::F32 => out.zip(line.read_samples::<f32>()).try_for_each(|(o, v)| put(o, v)),
                    SampleType::U32 => {
                        out.zip(line.read_samples::<u32>()).try_for_each(|(o, v)| put(o, v.map(|v| v as f32)))
                    }
                }?;
            }
            Ok(())
        })
        .map_err(exr_error)?;
    Ok(Stored {
        width,
        height: rows.len(),
        first_row: rows.start,
        file_height: height,
        channels,
        raw_bytes: decoded,
        values: Values::Float(values),
        format_max: None,
        default_encoding: Encoding::Linear,
        file_levels: FileLevels::default(),
    })
}

/// The channels tson reads from an OpenEXR layer: R, G and B, else Y (a grey image, as `tson
/// captures convert` writes one).
pub fn channel_names(header: &exr::meta::header::Header, path: &Path) -> Result<&'static [&'static str]> {
    let has = |name: &str| header.channels.list.iter().any(|c| c.name.eq(name));
    let refuse =
        |why: &str| Err(Error::invalid(path.display().to_string(), format!("cannot read it as OpenEXR: {why}")));
    if let Some(c) = header.channels.list.iter().find(|c| c.sampling != exr::math::Vec2(1, 1)) {
        return refuse(&format!("its channel {} is subsampled; tson reads full-resolution channels", c.name));
    }
    if has("RY") || has("BY") {
        return refuse("it is a luminance-chroma image (Y, RY, BY); write it as R, G, B");
    }
    if ["R", "G", "B"].iter().all(|n| has(n)) {
        Ok(&["R", "G", "B"])
    } else if has("Y") {
        Ok(&["Y"])
    } else {
        Err(Error::invalid(
            path.display().to_string(),
            "cannot read it as OpenEXR: its first layer has neither R, G and B channels nor Y",
        ))
    }
}

/// Writes `values` (interleaved, `channels` 1 or 3 per pixel) as a float OpenEXR image.
pub fn write(path: &Path, width: usize, height: usize, channels: usize, values: &[f32]) -> Result<()> {
    let names: &[&str] = if channels == 1 { &["Y"] } else { &["R", "G", "B"] };
    let planes: Vec<AnyChannel<FlatSamples>> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let plane: Vec<f32> = values.iter().skip(c).step_by(channels).copied().collect();
            AnyChannel::new(*name, FlatSamples::F32(plane))
        })
        .collect();
    // Scanlines in increasing order: a band of rows is a run of chunks.
    let encoding = exr::prelude::Encoding {
        compression: Compression::Uncompressed,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(SmallVec::from_vec(planes)),
    );
    Image::from_layer(layer).write().to_file(path).map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
}
