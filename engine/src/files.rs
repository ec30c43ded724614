//! Files written whole or not at all: the bytes go to a temporary name beside the target, which is
//! renamed over it, so a reader (or a crash) never sees half a file.

use std::path::Path;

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
