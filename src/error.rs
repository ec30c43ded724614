//! The command line's error: a message that names the file, row, column or flag at fault, and
//! whose fault it is.

use std::fmt;

use tson_engine::Error as EngineError;

#[derive(Debug)]
pub enum CliError {
    /// Bad input or usage: exit code 2.
    Input(String),
    /// Anything else (no GPU, I/O failure): exit code 1.
    Failure(String),
    /// The command did its work but warned, and `--strict` asked for that to fail: exit code 3.
    Warnings(String),
}

impl CliError {
    pub fn input(message: impl Into<String>) -> Self {
        CliError::Input(message.into())
    }

    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Failure(_) => 1,
            CliError::Warnings(_) => 3,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Failure(m) | CliError::Warnings(m) => f.write_str(m),
        }
    }
}

impl From<EngineError> for CliError {
    fn from(e: EngineError) -> Self {
        if e.is_input_error() {
            CliError::Input(e.to_string())
        } else {
            CliError::Failure(e.to_string())
        }
    }
}

/// Device errors exit 1 with the device's own message (code and meaning); a rig.toml or plan at
/// fault exits 2.
impl From<tson_drivers::DriverError> for CliError {
    fn from(e: tson_drivers::DriverError) -> Self {
        if e.is_input_error() {
            CliError::Input(e.to_string())
        } else {
            CliError::Failure(e.to_string())
        }
    }
}

pub type CliResult<T = ()> = Result<T, CliError>;
