//! Writing uncompressed TIFF (8- or 16-bit gray or RGB) and DNG (a 16-bit Bayer mosaic with its
//! black and white levels, CFA pattern and as-shot white balance), for `tson simulate` and the
//! tests: the files a RAW converter and a camera write, read back through `image` and `rawler`.
//! Baseline TIFF 6.0 (little-endian, one strip) with the DNG 1.4 tags (Adobe, "Digital Negative
//! Specification" 1.4.0.0, 2012, ch. 4); the exposure time goes in an Exif IFD (tag 33434).

use std::path::Path;

use crate::Result;

/// A TIFF field's type.
#[derive(Clone, Copy)]
enum Type {
    Byte = 1,
    Ascii = 2,
    Short = 3,
    Long = 4,
    Rational = 5,
    SRational = 10,
}

/// One IFD entry: tag, type, count, the value's bytes (little-endian).
struct Entry {
    tag: u16,
    kind: Type,
    count: u32,
    bytes: Vec<u8>,
}

fn shorts(tag: u16, v: &[u16]) -> Entry {
    Entry { tag, kind: Type::Short, count: v.len() as u32, bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

fn longs(tag: u16, v: &[u32]) -> Entry {
    Entry { tag, kind: Type::Long, count: v.len() as u32, bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect() }
}

fn bytes(tag: u16, v: &[u8]) -> Entry {
    Entry { tag, kind: Type::Byte, count: v.len() as u32, bytes: v.to_vec() }
}

fn ascii(tag: u16, s: &str) -> Entry {
    let mut b = s.as_bytes().to_vec();
    b.push(0);
    Entry { tag, kind: Type::Ascii, count: b.len() as u32, bytes: b }
}

/// Rationals to six decimals.
fn rationals(tag: u16, v: &[f64]) -> Entry {
    let b = v.iter().flat_map(|x| {
        let d = 1_000_000u32;
        let n = (x * d as f64).round().clamp(0.0, u32::MAX as f64) as u32;
        [n.to_le_bytes(), d.to_le_bytes()].concat()
    });
    Entry { tag, kind: Type::Rational, count: v.len() as u32, bytes: b.collect() }
}

fn srationals(tag: u16, v: &[f64]) -> Entry {
    let b = v.iter().flat_map(|x| {
        let d = 1_000_000i32;
        let n = (x * d as f64).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
        [n.to_le_bytes(), d.to_le_bytes()].concat()
    });
    Entry { tag, kind: Type::SRational, count: v.len() as u32, bytes: b.collect() }
}

/// Where an entry's value goes: in the entry if it fits in 4 bytes, else at an offset.
fn write_ifd(out: &mut Vec<u8>, at: usize, mut entries: Vec<Entry>) {
    entries.sort_by_key(|e| e.tag);
    let table = 2 + 12 * entries.len() + 4;
    let mut extra = Vec::new();
    let mut ifd = Vec::with_capacity(table);
    ifd.extend((entries.len() as u16).to_le_bytes());
    for e in &entries {
        ifd.extend(e.tag.to_le_bytes());
        ifd.extend((e.kind as u16).to_le_bytes());
        ifd.extend(e.count.to_le_bytes());
        if e.bytes.len() <= 4 {
            let mut v = e.bytes.clone();
            v.resize(4, 0);
            ifd.extend(v);
        } else {
            let offset = at + table + extra.len();
            ifd.extend((offset as u32).to_le_bytes());
            extra.extend(&e.bytes);
            if extra.len() % 2 == 1 {
                extra.push(0);
            }
        }
    }
    ifd.extend(0u32.to_le_bytes());
    out.truncate(at);
    out.extend(ifd);
    out.extend(extra);
}

/// The bytes of a TIFF of one image: `entries` besides the strip's and the Exif IFD's, `data`
/// the pixels.
fn tiff(mut entries: Vec<Entry>, data: &[u8], exposure_time: Option<f64>) -> Vec<u8> {
    // Layout: header, pixel data, Exif IFD, IFD0 (the strip offset is known before IFD0 is written).
    let mut out = b"II*\0".to_vec();
    out.extend(0u32.to_le_bytes());
    let strip = out.len();
    out.extend(data);
    if out.len() % 2 == 1 {
        out.push(0);
    }
    if let Some(t) = exposure_time {
        let exif = out.len();
        write_ifd(&mut out, exif, vec![rationals(33434, &[t])]);
        entries.push(longs(34665, &[exif as u32]));
        if out.len() % 2 == 1 {
            out.push(0);
        }
    }
    entries.push(longs(273, &[strip as u32]));
    entries.push(longs(279, &[data.len() as u32]));
    let ifd0 = out.len();
    out[4..8].copy_from_slice(&(ifd0 as u32).to_le_bytes());
    write_ifd(&mut out, ifd0, entries);
    out
}

fn base_entries(width: usize, height: usize, bits: u16, samples: u16, photometric: u16) -> Vec<Entry> {
    vec![
        longs(254, &[0]),
        longs(256, &[width as u32]),
        longs(257, &[height as u32]),
        shorts(258, &vec![bits; samples as usize]),
        shorts(259, &[1]),
        shorts(262, &[photometric]),
        shorts(277, &[samples]),
        longs(278, &[height as u32]),
        shorts(284, &[1]),
    ]
}

/// Writes an uncompressed TIFF of `channels` (1 or 3) interleaved 16-bit samples per pixel.
pub fn write_tiff16(
    path: &Path,
    width: usize,
    height: usize,
    channels: usize,
    samples: &[u16],
    exposure_time: Option<f64>,
) -> Result<()> {
    let photometric = if channels == 3 { 2 } else { 1 };
    let data: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
    let entries = base_entries(width, height, 16, channels as u16, photometric);
    crate::files::write_atomic(path, tiff(entries, &data, exposure_time))
}

/// Writes an uncompressed TIFF of `channels` (1 or 3) interleaved 8-bit samples per pixel.
pub fn write_tiff8(
    path: &Path,
    width: usize,
    height: usize,
    channels: usize,
    samples: &[u8],
    exposure_time: Option<f64>,
) -> Result<()> {
    let photometric = if channels == 3 { 2 } else { 1 };
    let entries = base_entries(width, height, 8, channels as u16, photometric);
    crate::files::write_atomic(path, tiff(entries, samples, exposure_time))
}

/// A Bayer mosaic as a camera records it.
pub struct Mosaic<'a> {
    pub width: usize,
    pub height: usize,
    /// The colour of each sensel of the 2×2 cell, row by row: 0 red, 1 green, 2 blue (RGGB is
    /// [0, 1, 1, 2]); any values are written as they are.
    pub cfa: [u8; 4],
    /// Row by row, `width × height` values.
    pub sensels: &'a [u16],
    /// The black level of each sensel of the 2×2 cell, row by row.
    pub black: [u16; 4],
    pub white: u16,
    /// The camera's raw response to neutral light, per channel (DNG AsShotNeutral): the decoder's
    /// white balance is its inverse.
    pub as_shot_neutral: [f64; 3],
    /// Seconds.
    pub exposure_time: Option<f64>,
}

/// Writes a DNG of a Bayer mosaic.
pub fn write_dng(path: &Path, m: &Mosaic<'_>) -> Result<()> {
    let mut entries = base_entries(m.width, m.height, 16, 1, 32803);
    entries.extend([
        ascii(271, "tson"),
        ascii(272, "simulated camera"),
        shorts(33421, &[2, 2]),
        bytes(33422, &m.cfa),
        bytes(50706, &[1, 4, 0, 0]),
        ascii(50708, "tson simulated camera"),
        shorts(50713, &[2, 2]),
        shorts(50714, &m.black),
        shorts(50717, &[m.white]),
        // sRGB's XYZ (D65) to linear RGB: the simulated camera's raw RGB is linear sRGB.
        srationals(50721, &[3.2406, -1.5372, -0.4986, -0.9689, 1.8758, 0.0415, 0.0557, -0.2040, 1.0570]),
        rationals(50728, &m.as_shot_neutral),
        shorts(50778, &[21]),
    ]);
    let data: Vec<u8> = m.sensels.iter().flat_map(|v| v.to_le_bytes()).collect();
    crate::files::write_atomic(path, tiff(entries, &data, m.exposure_time))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::decode::{read, FileLevels, Values};

    #[test]
    fn a_dng_reads_back_through_rawler_with_its_levels_white_balance_and_binning() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.dng");
        // 4×2 sensels of RGGB: two binned pixels.
        let sensels = [1000, 2000, 1100, 2100, 3000, 4000, 3100, 16383];
        let mosaic = Mosaic {
            width: 4,
            height: 2,
            cfa: [0, 1, 1, 2],
            sensels: &sensels,
            black: [512, 500, 520, 530],
            white: 15000,
            as_shot_neutral: [0.5, 1.0, 0.8],
            exposure_time: Some(0.125),
        };
        write_dng(&path, &mosaic).unwrap();
        let stored = read(&path, &|f: &FileLevels| f.white.unwrap()).unwrap();
        assert_eq!((stored.width, stored.height, stored.channels), (2, 1, 3));
        let FileLevels { black, white, white_balance } = stored.file_levels;
        let b = black.unwrap();
        assert_eq!((b[0], b[1], b[2]), (512.0, 510.0, 530.0));
        assert_eq!(white, Some(15000.0));
        let wb = white_balance.unwrap();
        assert!((wb[0] - 2.0).abs() < 1e-4 && wb[1] == 1.0 && (wb[2] - 1.25).abs() < 1e-4, "{wb:?}");
        let Values::Float(v) = stored.values else { panic!("binned RAW values are floats") };
        // Pixel 0: R 1000, G (2000 + 3000)/2, B 4000; pixel 1: its blue sensel saturated.
        assert_eq!(&v[..3], &[1000.0, 2500.0, 4000.0]);
        assert_eq!(&v[3..5], &[1100.0, 2600.0]);
        assert_eq!(v[5], f32::INFINITY);
        let meta = crate::capture::raw::metadata(&path).unwrap();
        assert_eq!(meta.levels, stored.file_levels);
        assert_eq!(meta.exposure_time, Some(0.125));
        assert_eq!(meta.size, (2, 1, 3));
    }

    #[test]
    fn a_tiff_reads_back_through_image_with_its_depth() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.tif");
        let samples: Vec<u16> = (0..2 * 3 * 3).map(|i| i * 1000).collect();
        write_tiff16(&path, 3, 2, 3, &samples, None).unwrap();
        let stored = read(&path, &|_| f64::INFINITY).unwrap();
        assert_eq!((stored.width, stored.height, stored.channels, stored.format_max), (3, 2, 3, Some(65535.0)));
        let Values::Int { values, levels } = stored.values else { panic!("16-bit TIFF values are integers") };
        assert_eq!((values, levels), (samples, 65536));
        let path8 = dir.path().join("y.tif");
        write_tiff8(&path8, 2, 2, 1, &[0, 100, 200, 255], Some(0.5)).unwrap();
        let stored = read(&path8, &|_| f64::INFINITY).unwrap();
        assert_eq!(
            (stored.channels, stored.format_max, stored.default_encoding),
            (1, Some(255.0), super::super::Encoding::Srgb)
        );
    }
}
