//! Files and folders written whole or not at all: the bytes go to a temporary name beside the
//! target, which is renamed over it, so a reader (or a crash) never sees half a file or folder.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".partial-{}", std::process::id()));
    let partial = path.with_file_name(name);
    std::fs::write(&partial, bytes).map_err(|e| Error::io(&partial, e))?;
    std::fs::rename(&partial, path).map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        Error::io(path, e)
    })
}

/// An output folder written under a temporary name (`TARGET.partial-PID` beside it) and renamed
/// when complete, so an interrupted run leaves nothing under the final name; dropped without
/// `commit`, the partial folder is removed.
pub struct StagedDir {
    target: PathBuf,
    partial: PathBuf,
}

impl StagedDir {
    /// A fresh partial folder for `target`. An existing `target` must be a folder; it is replaced
    /// at `commit`.
    pub fn new(target: &Path) -> Result<StagedDir> {
        if target.exists() && !target.is_dir() {
            return Err(Error::invalid(target.display().to_string(), "exists and is not a folder"));
        }
        let name =
            target.file_name().ok_or_else(|| Error::invalid(target.display().to_string(), "not a folder name"))?;
        let mut partial_name = name.to_os_string();
        partial_name.push(format!(".partial-{}", std::process::id()));
        let partial = target.with_file_name(partial_name);
        let _ = std::fs::remove_dir_all(&partial);
        std::fs::create_dir_all(&partial).map_err(|e| Error::io(&partial, e))?;
        Ok(StagedDir { target: target.to_path_buf(), partial })
    }

    /// Where the folder's files are written until `commit`.
    pub fn path(&self) -> &Path {
        &self.partial
    }

    /// The folder's final name.
    pub fn target(&self) -> &Path {
        &self.target
    }

    pub fn commit(self) -> Result<()> {
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target).map_err(|e| Error::io(&self.target, e))?;
        }
        std::fs::rename(&self.partial, &self.target).map_err(|e| Error::io(&self.target, e))
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        // Not committed (an error): remove the partial output.
        let _ = std::fs::remove_dir_all(&self.partial);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn writes_and_replaces_whole_files() {
        let dir = std::env::temp_dir().join(format!("tson-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.json");
        super::write_atomic(&path, "first").unwrap();
        super::write_atomic(&path, "second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no partial file is left");
        assert!(super::write_atomic(&dir.join("nothere/b.json"), "x").unwrap_err().to_string().contains("nothere"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
