//! What the maps mean and where they came from, recorded with them: the unit of each layer, the
//! names of the status and model codes, the tson version, the command line and a digest of the
//! capture set. summary.json holds them as `provenance`, and maps.exr as text attributes of its
//! layer header (`tson…`, structured values as JSON), so that the EXR file read alone still says
//! what it holds.
//!
//! The capture-set digest is SHA-256 over the text `sha256sum` prints for `captures.json` and then
//! every file the manifest names, in its order (each image, then its bracket's frames; then each
//! camera's flat field and dark frame; "HEX  NAME\n" per file, HEX the file's own SHA-256):
//! `(cd SET && sha256sum captures.json FILES…) | sha256sum` gives the same, and a set whose
//! manifest or any byte of an input changed gives another. Files the manifest does not name are
//! not inputs, and do not count.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::Maps;
use crate::capture::{CaptureSet, Manifest, MANIFEST};
use crate::fit::{FitModel, Status};
use crate::{Error, Result};

/// The version of tson that wrote the maps.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The digest's algorithm and what it covers, as summary.json states it.
pub const DIGEST_RULE: &str =
    "sha256 of the sha256sum lines of captures.json and every file it names (images, bracket frames, \
     flat fields, dark frames), in manifest order";

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub tson_version: String,
    /// The arguments of the command that fitted the maps, the program first.
    pub command_line: Vec<String>,
    /// SHA-256 (hex) of the capture set, by `DIGEST_RULE`.
    pub captures_sha256: String,
    pub captures_digest_rule: String,
    /// Each layer's unit (`1`: a plain number; `code`: see the codes).
    pub units: BTreeMap<String, String>,
    /// The `status` layer's codes and their names.
    pub status_codes: BTreeMap<u32, String>,
    /// The `model` layer's codes and their names.
    pub model_codes: BTreeMap<u32, String>,
    /// How `n_valid` counts.
    pub n_valid: String,
}

/// What `n_valid` counts.
pub const N_VALID_RULE: &str = "captures in which every fitted channel of the texel is valid";

/// The unit of a map layer: σ in radians; k and the codes plain; albedo, specular and rms in the
/// data's unit (pixel value / exposure: radiance relative to the head-on irradiance).
pub fn layer_unit(name: &str) -> &'static str {
    match name {
        "sigma" | "sigma_stderr" => "rad",
        "k" | "k_stderr" => "1",
        "status" | "model" => "code",
        "n_valid" => "captures",
        _ => "pixel value / exposure",
    }
}

/// SHA-256 of each of `files` (in order) under `dir`, read in parallel, as `sha256sum` lines.
fn sha256sum_lines(dir: &std::path::Path, files: &[&str]) -> Result<String> {
    let lines: Vec<String> = files
        .par_iter()
        .map(|name| {
            let path = dir.join(name);
            let mut file = std::fs::File::open(&path).map_err(|e| Error::io(&path, e))?;
            let mut hash = Sha256::new();
            std::io::copy(&mut file, &mut hash).map_err(|e| Error::io(&path, e))?;
            Ok(format!("{}  {name}\n", hex(&hash.finalize())))
        })
        .collect::<Result<_>>()?;
    Ok(lines.concat())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The capture set's digest (`DIGEST_RULE`).
pub fn captures_sha256(set: &CaptureSet) -> Result<String> {
    manifest_sha256(&set.dir, &set.manifest)
}

/// The digest (`DIGEST_RULE`) of the set in `dir` whose manifest is `manifest`: what a caller
/// that has not opened the set (a scheduler deciding whether to refit) compares.
pub fn manifest_sha256(dir: &std::path::Path, manifest: &Manifest) -> Result<String> {
    let named = manifest.files();
    let files: Vec<&str> = std::iter::once(MANIFEST).chain(named.iter().map(|(_, file)| *file)).collect();
    let lines = sha256sum_lines(dir, &files)?;
    Ok(hex(&Sha256::digest(lines.as_bytes())))
}

impl Provenance {
    /// The provenance of `maps` fitted by `command_line` to the capture set whose digest is
    /// `captures_sha256` (as the function `captures_sha256` takes it).
    pub fn of_fit(captures_sha256: String, maps: &Maps, command_line: &[String]) -> Provenance {
        Provenance {
            tson_version: VERSION.to_string(),
            command_line: command_line.to_vec(),
            captures_sha256,
            captures_digest_rule: DIGEST_RULE.to_string(),
            units: maps.layers.iter().map(|(n, _)| (n.clone(), layer_unit(n).to_string())).collect(),
            status_codes: Status::ALL.iter().map(|s| (s.code(), s.name().to_string())).collect(),
            model_codes: FitModel::ALL.iter().map(|m| (m.code(), m.name().to_string())).collect(),
            n_valid: N_VALID_RULE.to_string(),
        }
    }

    /// The EXR header attributes of maps of `format` fitted with `--model model`: name and text
    /// (JSON where structured).
    pub fn exr_attributes(&self, format: &str, model: &str) -> Vec<(String, String)> {
        vec![
            ("tsonFormat".into(), format.to_string()),
            ("tsonVersion".into(), self.tson_version.clone()),
            ("tsonCommandLine".into(), json(&self.command_line)),
            ("tsonCapturesSha256".into(), self.captures_sha256.clone()),
            ("tsonCapturesDigestRule".into(), self.captures_digest_rule.clone()),
            ("tsonModel".into(), model.to_string()),
            ("tsonUnits".into(), json(&self.units)),
            ("tsonStatusCodes".into(), json(&self.status_codes)),
            ("tsonModelCodes".into(), json(&self.model_codes)),
            ("tsonNValid".into(), self.n_valid.clone()),
        ]
    }
}

fn json<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("plain values serialize")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_is_sha256_of_sha256sum_lines() {
        // SHA-256 of "abc" (FIPS 180-2, appendix B.1).
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a"), "abc").unwrap();
        let lines = sha256sum_lines(dir.path(), &["a"]).unwrap();
        assert_eq!(lines, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad  a\n");
    }

    #[test]
    fn the_digest_covers_every_file_the_manifest_names_and_no_other() {
        // The repository's bracket example names images, bracket frames and a flat field.
        let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/brackets");
        let dir = tempfile::tempdir().unwrap();
        for entry in std::fs::read_dir(&example).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), dir.path().join(entry.file_name())).unwrap();
        }
        let manifest = Manifest::read(dir.path()).unwrap();
        let digest = || manifest_sha256(dir.path(), &manifest).unwrap();
        let first = digest();
        std::fs::write(dir.path().join("notes.txt"), "not an input").unwrap();
        assert_eq!(digest(), first, "a file the manifest does not name");
        let frame = manifest.images[0].bracket[0].file.clone();
        let flat = manifest.cameras.values().find_map(|c| c.flat_field.clone()).expect("the example's flat field");
        let mut seen = vec![first];
        for name in [frame, flat] {
            let path = dir.path().join(&name);
            let mut bytes = std::fs::read(&path).unwrap();
            let last = bytes.len() - 1;
            bytes[last] ^= 1;
            std::fs::write(&path, bytes).unwrap();
            let now = digest();
            assert!(!seen.contains(&now), "one byte of {name} changed, the digest did not");
            seen.push(now);
        }
    }
}
