//! Output folders written under a temporary name and renamed when complete, so an interrupted run
//! leaves nothing under the final name.

use std::path::{Path, PathBuf};

use crate::error::{CliError, CliResult};

pub struct Staged {
    target: PathBuf,
    partial: PathBuf,
}

impl Staged {
    /// A fresh `TARGET.partial-PID` beside `target`. An existing `target` must be a folder; it is
    /// replaced at `commit`.
    pub fn new(target: &Path) -> CliResult<Staged> {
        if target.exists() && !target.is_dir() {
            return Err(CliError::input(format!("{}: exists and is not a folder", target.display())));
        }
        let name =
            target.file_name().ok_or_else(|| CliError::input(format!("{}: not a folder name", target.display())))?;
        let mut partial_name = name.to_os_string();
        partial_name.push(format!(".partial-{}", std::process::id()));
        let partial = target.with_file_name(partial_name);
        let _ = std::fs::remove_dir_all(&partial);
        std::fs::create_dir_all(&partial).map_err(|e| CliError::Failure(format!("{}: {e}", partial.display())))?;
        Ok(Staged { target: target.to_path_buf(), partial })
    }

    pub fn path(&self) -> &Path {
        &self.partial
    }

    pub fn commit(self) -> CliResult {
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target)
                .map_err(|e| CliError::Failure(format!("{}: {e}", self.target.display())))?;
        }
        std::fs::rename(&self.partial, &self.target)
            .map_err(|e| CliError::Failure(format!("{}: {e}", self.target.display())))?;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Not committed (an error): remove the partial output.
        let _ = std::fs::remove_dir_all(&self.partial);
    }
}
