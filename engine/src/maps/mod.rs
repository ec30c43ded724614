//! Per-texel maps as one OpenEXR layer of named f32 channels (`sigma`, `k`, `albedo` or
//! `albedo.R/G/B`, `rms`, `status`, `model`, …), as `tson fit` writes and `tson simulate` writes its
//! ground truth.

pub mod band;
pub mod fit;
pub mod layers;
pub mod provenance;
pub mod stats;
pub mod summary;
pub mod warnings;

use std::collections::BTreeMap;
use std::path::Path;

use exr::prelude::*;

use self::summary::{Preview, Summary, SUMMARY};
use crate::files::{OutputFolder, StagedDir};
use crate::{Error, Result as TsonResult};

/// The maps' file in a maps folder.
pub const MAPS_FILE: &str = "maps.exr";

/// How maps.exr (and the textures exported from maps) is encoded: `exr`'s fast lossless tiles
/// (run-length coded), written in increasing order. With the order left unspecified, as
/// `Encoding::FAST_LOSSLESS` leaves it, `exr` writes each tile as its compression finishes, so
/// that the same maps gave other bytes from run to run.
pub const MAPS_ENCODING: Encoding = Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS };

/// Puts the attributes of the single-part OpenEXR file at `path` in the order of their names, as
/// the OpenEXR library writes them: `exr` writes a layer's own attributes in the order of a hash
/// map seeded afresh for every header, so that the same maps would give other bytes every run.
/// The attributes are rewritten in place, as long as they were: the offsets after them hold.
fn sort_header_attributes(path: &Path) -> std::io::Result<()> {
    use std::io::{Read, Seek, SeekFrom, Write};
    let invalid = |why: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, why.to_string());
    let mut file = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
    // Magic number and version field, then the attributes, each "name\0type\0", a little-endian
    // i32 size and the value; an empty name ends them.
    let mut head = [0u8; 8];
    file.read_exact(&mut head)?;
    if head[..4] != [0x76, 0x2f, 0x31, 0x01] || head[4] != 2 || head[5] & 0x10 != 0 {
        return Err(invalid("not a single-part OpenEXR file"));
    }
    let mut bytes = Vec::new();
    let mut attributes: Vec<(Vec<u8>, std::ops::Range<usize>)> = Vec::new();
    let mut chunk = [0u8; 1 << 16];
    let mut at = 0;
    loop {
        // The attribute at `at`, once enough of the header is read to hold it.
        let parsed = (|| {
            let name_end = at + bytes[at..].iter().position(|&b| b == 0)?;
            if name_end == at {
                return Some(None);
            }
            let type_end = name_end + 1 + bytes[name_end + 1..].iter().position(|&b| b == 0)?;
            let size = bytes.get(type_end + 1..type_end + 5)?;
            let size = i32::from_le_bytes(size.try_into().ok()?);
            let end = type_end + 5 + usize::try_from(size).ok()?;
            (end <= bytes.len()).then(|| Some((bytes[at..name_end].to_vec(), at..end)))
        })();
        match parsed {
            Some(Some((name, range))) => {
                at = range.end;
                attributes.push((name, range));
            }
            Some(None) => break,
            None => {
                let n = file.read(&mut chunk)?;
                if n == 0 {
                    return Err(invalid("the header's attributes do not end"));
                }
                bytes.extend_from_slice(&chunk[..n]);
            }
        }
    }
    attributes.sort_by(|a, b| a.0.cmp(&b.0));
    let sorted: Vec<u8> = attributes.iter().flat_map(|(_, range)| bytes[range.clone()].iter().copied()).collect();
    file.seek(SeekFrom::Start(head.len() as u64))?;
    file.write_all(&sorted)
}

/// Named maps of `width × height` texels, row-major (texel i = y·width + x), with the text
/// attributes of their EXR header (`provenance`: what they mean and where they came from).
#[derive(Clone, Debug, Default)]
pub struct Maps {
    pub width: usize,
    pub height: usize,
    pub layers: Vec<(String, Vec<f32>)>,
    pub attributes: BTreeMap<String, String>,
}

impl Maps {
    pub fn new(width: usize, height: usize) -> Maps {
        Maps { width, height, layers: Vec::new(), attributes: BTreeMap::new() }
    }

    pub fn push(&mut self, name: &str, values: Vec<f32>) {
        assert_eq!(values.len(), self.width * self.height, "layer {name}");
        self.layers.push((name.to_string(), values));
    }

    /// Appends the rows of `below` (same width and layers, in the same order) under these.
    pub fn append_rows(&mut self, below: Maps) {
        assert_eq!(below.width, self.width, "append_rows: widths differ");
        if self.layers.is_empty() {
            self.layers = below.layers;
        } else {
            for ((name, v), (other, w)) in self.layers.iter_mut().zip(below.layers) {
                assert_eq!(*name, other, "append_rows: layers differ");
                v.extend(w);
            }
        }
        self.height += below.height;
    }

    pub fn get(&self, name: &str) -> Option<&[f32]> {
        self.layers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    pub fn write_exr(&self, path: &Path) -> TsonResult<()> {
        let channels: Vec<AnyChannel<FlatSamples>> =
            self.layers.iter().map(|(name, v)| AnyChannel::new(name.as_str(), FlatSamples::F32(v.clone()))).collect();
        let mut attributes = LayerAttributes::named("tson");
        for (name, value) in &self.attributes {
            // OpenEXR's text attributes are bytes; these are UTF-8 (a command line may hold any path).
            let text = |s: &str| Text::from_bytes_unchecked(SmallVec::from_slice(s.as_bytes()));
            attributes.other.insert(text(name), AttributeValue::Text(text(value)));
        }
        // The names of the coded layers' codes travel with every maps file (a simulated set's truth
        // too), for any EXR reader to show.
        let codes: Vec<String> = ["status", "model"]
            .into_iter()
            .filter(|n| self.get(n).is_some())
            .map(|name| {
                let codes = layers::describe(name).codes().unwrap_or_default().to_vec();
                let text = codes.iter().map(|c| format!("{} {}", c.code, c.name)).collect::<Vec<_>>().join(", ");
                format!("{name}: {text}")
            })
            .collect();
        if !codes.is_empty() {
            attributes
                .other
                .insert(Text::new_or_panic("codes"), AttributeValue::Text(Text::new_or_panic(codes.join("; "))));
        }
        let layer = Layer::new(
            (self.width, self.height),
            attributes,
            MAPS_ENCODING,
            AnyChannels::sort(SmallVec::from_vec(channels)),
        );
        Image::from_layer(layer)
            .write()
            .to_file(path)
            .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))?;
        sort_header_attributes(path).map_err(|e| Error::io(path, e))
    }

    /// A colour-mapped PNG of each layer, `preview_NAME.png`, with a colour bar along its bottom
    /// edge running from the scale's minimum (left) to its maximum (right); returns each preview's
    /// file and scale. The scale is the layer's 1st–99th percentile; codes (`status`, `model`) are
    /// drawn in their own colours (`layers::code_colour`), their bar running over every code; and
    /// negative values (−1: undefined) are drawn black.
    pub fn write_previews(&self, dir: &Path) -> TsonResult<Vec<Preview>> {
        use rayon::prelude::*;
        // The colour map at 256 levels: what an 8-bit preview can show.
        let viridis: Vec<[u8; 3]> = (0..256)
            .map(|l| {
                let c = colorous::VIRIDIS.eval_continuous(l as f64 / 255.0);
                [c.r, c.g, c.b]
            })
            .collect();
        self.layers
            .par_iter()
            .map(|(name, values)| {
                let info = layers::describe(name);
                let (min, max) = if let Some(codes) = info.codes() {
                    (0.0, codes.iter().map(|c| c.code).max().unwrap_or(1) as f32)
                } else {
                    let mut finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite() && *v >= 0.0).collect();
                    if finite.is_empty() {
                        (0.0, 1.0)
                    } else {
                        let mut q = |f: f64| {
                            let k = ((finite.len() - 1) as f64 * f).round() as usize;
                            *finite.select_nth_unstable_by(k, f32::total_cmp).1
                        };
                        (q(0.01), q(0.99))
                    }
                };
                let span = if max > min { max - min } else { 1.0 };
                let colour = |v: f32| -> [u8; 3] {
                    if !(v.is_finite() && v >= 0.0) {
                        return [0, 0, 0];
                    }
                    if info.codes().is_some() {
                        return layers::code_colour(v.round() as u32);
                    }
                    viridis[(((v - min) / span).clamp(0.0, 1.0) * 255.0).round() as usize]
                };
                let bar = (self.height / 12).max(4);
                let (w, h) = (self.width, self.height + bar);
                let mut rgb = Vec::with_capacity(w * h * 3);
                for &v in values {
                    rgb.extend_from_slice(&colour(v));
                }
                for _ in self.height..h {
                    for x in 0..w {
                        rgb.extend_from_slice(&colour(min + span * x as f32 / (w.max(2) - 1) as f32));
                    }
                }
                let img = image::RgbImage::from_raw(w as u32, h as u32, rgb).expect("the preview's size");
                let file = format!("preview_{name}.png");
                let path = dir.join(&file);
                img.save(&path).map_err(|e| Error::io(&path, std::io::Error::other(e.to_string())))?;
                Ok(Preview { layer: name.clone(), file, min, max, colormap: "viridis".into() })
            })
            .collect()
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
        for (name, value) in &image.layer_data.attributes.other {
            if let AttributeValue::Text(text) = value {
                let utf8 = |t: &Text| String::from_utf8_lossy(t.bytes()).into_owned();
                maps.attributes.insert(utf8(name), utf8(text));
            }
        }
        Ok(maps)
    }
}

/// A maps folder being written: `maps.exr`, a preview of each layer and `summary.json`, under a
/// temporary name renamed when complete (`files::StagedDir`).
pub struct MapsFolder {
    staged: StagedDir,
}

impl MapsFolder {
    /// A maps folder `out.target` (its `kind` is `maps`), checked as `files::StagedDir::new` does.
    pub fn create(out: OutputFolder<'_>) -> TsonResult<MapsFolder> {
        Ok(MapsFolder { staged: StagedDir::new(OutputFolder { kind: "maps", ..out })? })
    }

    /// The folder's final name.
    pub fn target(&self) -> &Path {
        self.staged.target()
    }

    /// Writes `maps.exr` and, with `previews`, a preview of each layer (returned for the summary).
    pub fn write_maps(&self, maps: &Maps, previews: bool) -> TsonResult<Vec<Preview>> {
        // maps.exr and the previews at once: either alone leaves cores idle.
        let (exr, previews) = rayon::join(
            || crate::stages::time("write: maps.exr", || maps.write_exr(&self.staged.path().join(MAPS_FILE))),
            || {
                if previews {
                    crate::stages::time("write: previews", || maps.write_previews(self.staged.path()))
                } else {
                    Ok(Vec::new())
                }
            },
        );
        exr?;
        previews
    }

    /// Writes `summary.json`, the capture set's path in it relative to the folder, and renames the
    /// folder into place.
    pub fn commit(self, summary: &Summary) -> TsonResult<()> {
        let path = self.staged.path().join(SUMMARY);
        let mut summary = summary.clone();
        if summary.captures.is_absolute() {
            summary.captures = summary::relative_path(self.staged.target(), &summary.captures)?;
        }
        let text = serde_json::to_string_pretty(&summary).expect("a summary serializes") + "\n";
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
        self.staged.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_maps_are_written_as_the_same_bytes() {
        // Several tiles each way, of values that compress unevenly, so that tiles compressed in
        // parallel would finish out of order.
        let (w, h) = (300, 200);
        let mut maps = Maps::new(w, h);
        maps.push("sigma", (0..w * h).map(|i| ((i * 7919) % 1013) as f32 * 1e-3).collect());
        maps.push("status", (0..w * h).map(|i| if i % 97 < 3 { 2.0 } else { 0.0 }).collect());
        for (i, name) in ["tsonFormat", "tsonVersion", "tsonCommandLine", "tsonUnits", "tsonModel", "zeta", "alpha"]
            .iter()
            .enumerate()
        {
            maps.attributes.insert(name.to_string(), format!("value {i} of {name}"));
        }
        let dir = tempfile::tempdir().unwrap();
        // Each write fills a hash map seeded afresh: a few writes would show any order it leaves.
        let written: Vec<Vec<u8>> = (0..4)
            .map(|i| {
                let path = dir.path().join(format!("{i}.exr"));
                maps.write_exr(&path).unwrap();
                std::fs::read(&path).unwrap()
            })
            .collect();
        assert!(written.iter().all(|w| *w == written[0]));
        let meta = exr::meta::MetaData::read_from_file(dir.path().join("0.exr"), false).unwrap();
        assert_eq!(meta.headers[0].line_order, LineOrder::Increasing);
        let read = Maps::read_exr(&dir.path().join("0.exr")).unwrap();
        assert_eq!(read.layers, maps.layers);
        assert_eq!(
            read.attributes.get("codes").map(String::as_str),
            Some("status: 0 converged, 1 iteration_limit, 2 singular, 3 invalid_input")
        );
        let ours: BTreeMap<_, _> = read.attributes.into_iter().filter(|(name, _)| name != "codes").collect();
        assert_eq!(ours, maps.attributes);
    }

    #[test]
    fn a_file_that_is_not_single_part_openexr_is_left_as_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.exr");
        std::fs::write(&path, b"not an OpenEXR file").unwrap();
        assert_eq!(sort_header_attributes(&path).unwrap_err().kind(), std::io::ErrorKind::InvalidData);
        assert_eq!(std::fs::read(&path).unwrap(), b"not an OpenEXR file");
    }
}
