//! A capture file's pixels as stored, before they mean radiance: what `decode` and `raw` read
//! and `radiance` turns into relative radiance.

use super::Encoding;

/// What a file records about its own values (camera RAW files); absent fields are the manifest's
/// or the defaults.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FileLevels {
    /// Raw value of no light, per channel.
    pub black: Option<[f64; 3]>,
    /// Raw value of full scale (the sensor's saturation).
    pub white: Option<f64>,
    /// As-shot white balance multipliers, green 1.
    pub white_balance: Option<[f64; 3]>,
}

/// Raw values, interleaved by channel.
#[derive(Clone, Debug)]
pub enum Values {
    /// Integers below `levels` (256 or 65536), as 8- and 16-bit formats store them.
    Int { values: Vec<u16>, levels: usize },
    /// Floats (OpenEXR, float TIFF, binned RAW); +∞ is a value already known to be saturated.
    Float(Vec<f32>),
}

/// A file's pixels as stored.
#[derive(Clone, Debug)]
pub struct Stored {
    pub width: usize,
    /// The rows held: `height` rows from `first_row` of the file's `file_height` (a band read
    /// alone; else all of them).
    pub height: usize,
    pub first_row: usize,
    pub file_height: usize,
    /// 1 (gray) or 3 (RGB).
    pub channels: usize,
    pub values: Values,
    /// The format's largest value (255, 65535), where it has one: saturated at it.
    pub format_max: Option<f64>,
    /// The encoding a file of this kind has unless the manifest says otherwise.
    pub default_encoding: Encoding,
    pub file_levels: FileLevels,
    /// The bytes of raw pixel data the values were read from.
    pub raw_bytes: u64,
}

impl Stored {
    /// Its rows `rows` alone (`path` names the file if they are not its rows); `raw_bytes` stays
    /// what was decoded.
    pub fn rows(self, rows: std::ops::Range<usize>, path: &std::path::Path) -> crate::Result<Stored> {
        check_rows(&rows, self.height, path)?;
        let row = self.width * self.channels;
        let span = rows.start * row..rows.end * row;
        let values = match self.values {
            Values::Int { values, levels } => Values::Int { values: values[span].to_vec(), levels },
            Values::Float(values) => Values::Float(values[span].to_vec()),
        };
        Ok(Stored { height: rows.len(), first_row: self.first_row + rows.start, values, ..self })
    }
}

/// Refuses rows that are not a range of an image `height` rows high.
pub(crate) fn check_rows(rows: &std::ops::Range<usize>, height: usize, path: &std::path::Path) -> crate::Result<()> {
    if rows.start < rows.end && rows.end <= height {
        return Ok(());
    }
    Err(crate::Error::invalid(
        path.display().to_string(),
        format!("has {height} rows; rows {}..{} were asked for", rows.start, rows.end),
    ))
}
