//! CSV tables of directions (points files, evaluation inputs): reading (a file or `-` for
//! standard input), columns by name, and field parsing whose errors name the file, line and
//! column.

use std::path::Path;

use crate::{Error, Result};

pub struct CsvTable {
    pub name: String,
    pub headers: csv::StringRecord,
    pub records: Vec<csv::StringRecord>,
}

/// The most a text input may hold, and the longest line in it: bounds that no real table nears,
/// so that an endless input (`/dev/zero`) is refused instead of filling the memory.
pub const MAX_TEXT_BYTES: usize = 1 << 30;
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The text of a file, or of standard input for `-`, within `MAX_TEXT_BYTES` and `MAX_LINE_BYTES`
/// per line; errors name the file.
pub fn read_text(path: &Path) -> Result<String> {
    use std::io::Read;
    let name = if path.as_os_str() == "-" { "standard input".to_string() } else { path.display().to_string() };
    let bad = |why: String| Error::invalid(&name, why);
    let mut reader: Box<dyn Read> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(std::fs::File::open(path).map_err(|e| bad(e.to_string()))?)
    };
    let (mut bytes, mut chunk, mut line) = (Vec::new(), vec![0u8; 1 << 16], 0usize);
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(bad(e.to_string())),
        };
        for &b in &chunk[..n] {
            line = if b == b'\n' { 0 } else { line + 1 };
            if line > MAX_LINE_BYTES {
                return Err(bad(format!(
                    "line {} is longer than {} MiB: not a text table",
                    bytes.iter().filter(|&&c| c == b'\n').count() + 1,
                    MAX_LINE_BYTES >> 20
                )));
            }
        }
        if bytes.len() + n > MAX_TEXT_BYTES {
            return Err(bad(format!("is larger than {} MiB", MAX_TEXT_BYTES >> 20)));
        }
        bytes.extend_from_slice(&chunk[..n]);
    }
    String::from_utf8(bytes).map_err(|e| bad(format!("is not UTF-8 text (at byte {})", e.utf8_error().valid_up_to())))
}

impl CsvTable {
    /// Reads the whole table; an empty file, a malformed row or a header with no rows is an error.
    /// `expected` names the header the command wants, for the message on an empty file.
    pub fn read(path: &Path, expected: &str) -> Result<CsvTable> {
        let name = path.display().to_string();
        let text = read_text(path)?;
        if text.trim().is_empty() {
            return Err(Error::invalid(name, format!("the file is empty (expected a header with {expected})")));
        }
        let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
        let headers = reader.headers().map_err(|e| Error::invalid(&name, e.to_string()))?.clone();
        for (i, h) in headers.iter().enumerate() {
            if headers.iter().take(i).any(|earlier| earlier == h) {
                return Err(Error::invalid(&name, format!("the header names column `{h}` twice")));
            }
        }
        let records =
            reader.records().collect::<Result<Vec<_>, _>>().map_err(|e| Error::invalid(&name, e.to_string()))?;
        if records.is_empty() {
            return Err(Error::invalid(name, "no data rows after the header"));
        }
        Ok(CsvTable { name, headers, records })
    }

    pub fn column(&self, column: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == column)
    }

    pub fn require(&self, column: &str) -> Result<usize> {
        self.column(column).ok_or_else(|| {
            Error::invalid(
                &self.name,
                format!(
                    "missing column `{column}` (the header has: {})",
                    self.headers.iter().collect::<Vec<_>>().join(",")
                ),
            )
        })
    }

    /// "FILE: line N, column `c`".
    pub fn at(&self, record: &csv::StringRecord, column: &str) -> String {
        format!("{}: line {}, column `{column}`", self.name, line(record))
    }

    /// A finite number.
    pub fn number(&self, record: &csv::StringRecord, index: usize, column: &str) -> Result<f64> {
        let field = record.get(index).unwrap_or("");
        match field.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(Error::invalid(self.at(record, column), format!("`{field}` is not a finite number"))),
        }
    }

    /// The four direction columns theta_i, phi_i, theta_r, phi_r in degrees, θ checked to [0°, 90°].
    pub fn directions(&self, record: &csv::StringRecord, index: &[usize; 4]) -> Result<[f64; 4]> {
        let mut deg = [0f64; 4];
        for ((d, &i), c) in deg.iter_mut().zip(index).zip(DIRECTION_COLUMNS) {
            *d = self.number(record, i, c)?;
            if c.starts_with("theta") && !(0.0..=90.0).contains(d) {
                return Err(Error::invalid(self.at(record, c), format!("θ = {d}° is outside [0°, 90°]")));
            }
            if c.starts_with("phi") && !(d.abs() <= 360.0) {
                return Err(Error::invalid(self.at(record, c), format!("φ = {d}° is outside [−360°, 360°]")));
            }
        }
        Ok(deg)
    }

    pub fn direction_columns(&self) -> Result<[usize; 4]> {
        Ok([self.require("theta_i")?, self.require("phi_i")?, self.require("theta_r")?, self.require("phi_r")?])
    }
}

pub const DIRECTION_COLUMNS: [&str; 4] = ["theta_i", "phi_i", "theta_r", "phi_r"];

/// The line a record starts on, 1-based.
pub fn line(record: &csv::StringRecord) -> u64 {
    record.position().map(|p| p.line()).unwrap_or(0)
}
