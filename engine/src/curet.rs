//! Reader for the CUReT BRDF files (Dana et al., ACM TOG 18(1), 1999): `table.txt` (205 rows
//! `index theta_v phi_v theta_i phi_i`, radians, view first) and `abrdf.dat` (one row per sample:
//! `sample meas_1 … meas_205`, the BRDF in sr⁻¹ averaged over R, G, B).

use std::path::Path;

use glam::DVec3;

use crate::geometry::direction;
use crate::{Error, Result};

pub struct Curet {
    /// (light, view) of each geometry.
    pub pairs: Vec<(DVec3, DVec3)>,
    /// (sample number, BRDF at each geometry).
    pub samples: Vec<(u32, Vec<f64>)>,
}

fn numbers(path: &Path, line_no: usize, line: &str) -> Result<Vec<f64>> {
    line.split_whitespace()
        .map(|f| {
            f.parse::<f64>().map_err(|_| {
                Error::invalid(format!("{}:{}", path.display(), line_no + 1), format!("`{f}` is not a number"))
            })
        })
        .collect()
}

/// The copy of the CUReT files in the repository (`tests/data/curet/`, see its README), compiled in
/// so that the tests and `tson bench` read the same data wherever they run.
pub fn bundled() -> Curet {
    const TABLE: &str = include_str!("../../tests/data/curet/table.txt");
    const ABRDF: &str = include_str!("../../tests/data/curet/abrdf.dat");
    parse(Path::new("tests/data/curet/table.txt"), TABLE, Path::new("tests/data/curet/abrdf.dat"), ABRDF)
        .expect("the bundled CUReT files parse")
}

/// Reads `DIR/table.txt` and `DIR/abrdf.dat`.
pub fn load(dir: &Path) -> Result<Curet> {
    let table_path = dir.join("table.txt");
    let table = std::fs::read_to_string(&table_path).map_err(|e| Error::io(&table_path, e))?;
    let data_path = dir.join("abrdf.dat");
    let data = std::fs::read_to_string(&data_path).map_err(|e| Error::io(&data_path, e))?;
    parse(&table_path, &table, &data_path, &data)
}

fn parse(table_path: &Path, table: &str, data_path: &Path, data: &str) -> Result<Curet> {
    let mut pairs = Vec::new();
    for (n, line) in table.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v = numbers(table_path, n, line)?;
        let [_, theta_v, phi_v, theta_i, phi_i] = v[..] else {
            return Err(Error::invalid(format!("{}:{}", table_path.display(), n + 1), "expected 5 columns"));
        };
        pairs.push((direction(theta_i, phi_i), direction(theta_v, phi_v)));
    }
    let mut samples = Vec::new();
    for (n, line) in data.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v = numbers(data_path, n, line)?;
        if v.len() != pairs.len() + 1 {
            return Err(Error::invalid(
                format!("{}:{}", data_path.display(), n + 1),
                format!("expected {} columns, found {}", pairs.len() + 1, v.len()),
            ));
        }
        samples.push((v[0] as u32, v[1..].to_vec()));
    }
    Ok(Curet { pairs, samples })
}
