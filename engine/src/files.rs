//! Files and folders written whole or not at all, and never over what tson did not write.
//!
//! - The bytes go to a temporary name beside the target (`NAME.partial-PID`), renamed over it when
//!   complete, so a reader (or a crash) never sees half a file or folder. The partial names of a
//!   process are registered while they exist, so that an interrupted run can remove them
//!   (`remove_partials`, called on SIGINT and SIGTERM by the command line), and a later run removes
//!   those a dead process left.
//! - A file is written over only an absent path or a regular file (never a device, a FIFO, a
//!   folder); a folder is replaced only where tson wrote it (it holds `.tson-output`, or the
//!   `summary.json`/`report.json` of an older tson), or with `force` — and never where it is, holds
//!   or lies inside one of the run's inputs, force or not.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::{Error, Result};

/// The marker file of every folder tson writes: `{"format": "tson-output/1", "kind": …}`.
pub const OUTPUT_MARKER: &str = ".tson-output";

/// The partial files and folders this process is writing.
static PARTIALS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn register(path: &Path) {
    PARTIALS.lock().unwrap_or_else(|p| p.into_inner()).push(path.to_path_buf());
}

fn unregister(path: &Path) {
    PARTIALS.lock().unwrap_or_else(|p| p.into_inner()).retain(|p| p != path);
}

/// Removes every partial file and folder this process has not finished (for a signal's handler:
/// the run stops, and leaves nothing half-written behind). Returns what it removed.
pub fn remove_partials() -> Vec<PathBuf> {
    let partials = std::mem::take(&mut *PARTIALS.lock().unwrap_or_else(|p| p.into_inner()));
    for p in &partials {
        if p.is_dir() {
            let _ = std::fs::remove_dir_all(p);
        } else {
            let _ = std::fs::remove_file(p);
        }
    }
    partials
}

/// `NAME.partial-PID` beside `target`.
pub fn partial_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".partial-{}", std::process::id()));
    target.with_file_name(name)
}

/// Whether process `pid` is alive (signal 0 reaches it, or it exists under another user).
fn alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks that the process exists.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Removes the partial files and folders of `target` that dead processes left (interrupted runs
/// killed before they could clean up).
pub fn remove_stale_partials(target: &Path) {
    let (Some(name), dir) = (target.file_name().and_then(|n| n.to_str()), target.parent()) else { return };
    let dir = match dir {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let prefix = format!("{name}.partial-");
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else { continue };
        let pid = rest.split('.').next().and_then(|p| p.parse::<u32>().ok());
        if pid.is_some_and(|p| p != std::process::id() && !alive(p)) {
            let path = entry.path();
            let _ = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        }
    }
}

/// A file that may be written over: absent, or a regular file.
pub fn check_file_target(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Err(_) => Ok(()),
        Ok(m) if m.file_type().is_file() => Ok(()),
        Ok(m) => {
            let what = if m.is_dir() {
                "a folder"
            } else if m.file_type().is_symlink() {
                "a symbolic link"
            } else {
                "a device, FIFO or socket"
            };
            Err(Error::invalid(
                path.display().to_string(),
                format!("is {what}, not a file tson may write over; choose another output name"),
            ))
        }
    }
}

/// Writes `bytes` to `path` whole or not at all; `path` must be absent or a regular file.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    write_atomic_with(path, |partial| {
        let mut file = std::fs::File::create(partial).map_err(|e| Error::io(partial, e))?;
        std::io::Write::write_all(&mut file, bytes.as_ref()).map_err(|e| Error::io(partial, e))
    })
}

/// `write_atomic` for a writer that makes the file itself: `write(partial)` writes the partial
/// file, which is synced and renamed over `path` when it succeeds and removed when it fails.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    check_file_target(path)?;
    remove_stale_partials(path);
    let partial = partial_path(path);
    register(&partial);
    // Synced before the rename, so that a power loss leaves the old file or the whole new one.
    let synced = |p: &Path| std::fs::File::open(p).and_then(|f| f.sync_all()).map_err(|e| Error::io(p, e));
    let result = write(&partial)
        .and_then(|()| synced(&partial))
        .and_then(|()| std::fs::rename(&partial, path).map_err(|e| Error::io(path, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    unregister(&partial);
    result
}

/// `path` made absolute and free of `.`/`..` and links as far as it exists (the rest appended).
fn resolved(path: &Path) -> PathBuf {
    let absolute =
        if path.is_absolute() { path.to_path_buf() } else { std::env::current_dir().unwrap_or_default().join(path) };
    let mut existing = absolute.clone();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = std::fs::canonicalize(&existing) {
            return rest.iter().rev().fold(c, |p: PathBuf, part: &std::ffi::OsString| p.join(part));
        }
        match (existing.file_name().map(|n| n.to_os_string()), existing.parent().map(Path::to_path_buf)) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                existing = parent;
            }
            _ => return absolute,
        }
    }
}

/// Whether `dir` is a folder tson wrote: its marker, or the summary/report of an older tson.
fn written_by_tson(dir: &Path) -> bool {
    let format_of = |file: &str| {
        std::fs::read_to_string(dir.join(file))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["format"].as_str().map(str::to_string))
    };
    format_of(OUTPUT_MARKER).as_deref() == Some("tson-output/1")
        || format_of("summary.json").as_deref() == Some("tson-maps/1")
        || format_of("report.json").as_deref() == Some("tson-report/1")
}

/// Where an output folder goes, and what it must not touch.
#[derive(Clone, Copy, Debug)]
pub struct OutputFolder<'a> {
    pub target: &'a Path,
    /// What the folder is (`maps`, `report`, `captures`, `texture`), for its marker.
    pub kind: &'static str,
    /// The run's inputs: the output may neither be, hold, nor lie inside any of them.
    pub inputs: &'a [&'a Path],
    /// Replace an existing folder that tson did not write (inputs are still refused).
    pub force: bool,
}

impl OutputFolder<'_> {
    /// Whether the folder may be written: the checks of this module's header, made before any
    /// work is done (`StagedDir::new` makes them again).
    pub fn check(&self) -> Result<()> {
        let out = self;
        let target = out.target;
        let named = |what: &str| Error::invalid(target.display().to_string(), what.to_string());
        target.file_name().ok_or_else(|| named("not a folder name"))?;
        match std::fs::symlink_metadata(target) {
            Ok(m) if !m.is_dir() => return Err(named("exists and is not a folder")),
            _ => {}
        }
        let resolved_target = resolved(target);
        for input in out.inputs {
            let input = resolved(input);
            let overlap = if resolved_target == input {
                Some("is")
            } else if input.starts_with(&resolved_target) {
                Some("holds")
            } else if resolved_target.starts_with(&input) {
                Some("lies inside")
            } else {
                None
            };
            if let Some(how) = overlap {
                return Err(named(&format!(
                    "{how} the input {}; an output never replaces or writes into an input: choose another --out",
                    input.display()
                )));
            }
        }
        if target.is_dir() && !out.force && !written_by_tson(target) {
            let empty = std::fs::read_dir(target).map(|mut d| d.next().is_none()).unwrap_or(false);
            if !empty {
                return Err(named(&format!(
                    "exists and was not written by tson (it has no {OUTPUT_MARKER}): choose another --out, or add \
                     --force to replace it"
                )));
            }
        }
        Ok(())
    }
}

/// An output folder written under a temporary name (`TARGET.partial-PID` beside it) and renamed
/// when complete, so an interrupted run leaves nothing under the final name; dropped without
/// `commit`, the partial folder is removed.
pub struct StagedDir {
    target: PathBuf,
    partial: PathBuf,
}

impl StagedDir {
    /// A fresh partial folder for `out.target`, after `OutputFolder::check`.
    pub fn new(out: OutputFolder<'_>) -> Result<StagedDir> {
        out.check()?;
        let target = out.target;
        let name = target.file_name().expect("checked");
        remove_stale_partials(target);
        let mut partial_name = name.to_os_string();
        partial_name.push(format!(".partial-{}", std::process::id()));
        let partial = target.with_file_name(partial_name);
        let _ = std::fs::remove_dir_all(&partial);
        std::fs::create_dir_all(&partial).map_err(|e| Error::io(&partial, e))?;
        register(&partial);
        let staged = StagedDir { target: target.to_path_buf(), partial };
        let marker = serde_json::json!({"format": "tson-output/1", "kind": out.kind}).to_string() + "\n";
        let marker_path = staged.partial.join(OUTPUT_MARKER);
        std::fs::write(&marker_path, marker).map_err(|e| Error::io(&marker_path, e))?;
        Ok(staged)
    }

    /// Where the folder's files are written until `commit`.
    pub fn path(&self) -> &Path {
        &self.partial
    }

    /// The folder's final name.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the folder into place: an existing one (checked at `new`) is moved aside first and
    /// removed once the new one is there.
    pub fn commit(self) -> Result<()> {
        let aside = partial_path(&self.target.with_extension("replaced"));
        let replacing = self.target.exists();
        if replacing {
            std::fs::rename(&self.target, &aside).map_err(|e| Error::io(&self.target, e))?;
            register(&aside);
        }
        std::fs::rename(&self.partial, &self.target).map_err(|e| Error::io(&self.target, e))?;
        unregister(&self.partial);
        if replacing {
            let _ = std::fs::remove_dir_all(&aside);
            unregister(&aside);
        }
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        // Not committed (an error): remove the partial output.
        if self.partial.exists() {
            let _ = std::fs::remove_dir_all(&self.partial);
        }
        unregister(&self.partial);
    }
}

/// Registers a partial file another writer made (`grid::GridFile`), for `remove_partials`.
pub fn register_partial(path: &Path) {
    register(path);
}

/// The partial file is finished or gone.
pub fn unregister_partial(path: &Path) {
    unregister(path);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces_whole_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.json");
        write_atomic(&path, "first").unwrap();
        write_atomic(&path, "second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no partial file is left");
        assert!(write_atomic(&dir.path().join("nothere/b.json"), "x").unwrap_err().to_string().contains("nothere"));
    }

    #[test]
    fn never_writes_over_a_folder_a_device_or_a_fifo() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_atomic(dir.path(), "x").unwrap_err().to_string();
        assert!(e.contains("a folder"), "{e}");
        let e = write_atomic(Path::new("/dev/null"), "x").unwrap_err().to_string();
        assert!(e.contains("device, FIFO or socket") && e.contains("/dev/null"), "{e}");
        let fifo = dir.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo reads the NUL-terminated path it is given.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(write_atomic(&fifo, "x").unwrap_err().to_string().contains("FIFO"));
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO is still there");
    }

    fn out<'a>(target: &'a Path, inputs: &'a [&'a Path], force: bool) -> OutputFolder<'a> {
        OutputFolder { target, kind: "maps", inputs, force }
    }

    #[test]
    fn a_folder_is_replaced_only_where_tson_wrote_it_and_never_over_an_input() {
        let dir = tempfile::tempdir().unwrap();
        let mine = dir.path().join("o");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("notes.txt"), "mine").unwrap();
        // Someone else's folder: refused, and left as it was.
        let e = StagedDir::new(out(&mine, &[], false)).err().unwrap().to_string();
        assert!(e.contains("not written by tson") && e.contains("--force"), "{e}");
        assert_eq!(std::fs::read_to_string(mine.join("notes.txt")).unwrap(), "mine");
        // tson's own folder is replaced.
        let first = dir.path().join("maps");
        let s = StagedDir::new(out(&first, &[], false)).unwrap();
        std::fs::write(s.path().join("a"), "1").unwrap();
        s.commit().unwrap();
        assert!(first.join(OUTPUT_MARKER).is_file());
        let s = StagedDir::new(out(&first, &[], false)).unwrap();
        std::fs::write(s.path().join("b"), "2").unwrap();
        s.commit().unwrap();
        assert!(!first.join("a").exists() && first.join("b").is_file());
        // --force replaces someone else's folder…
        let s = StagedDir::new(out(&mine, &[], true)).unwrap();
        s.commit().unwrap();
        assert!(!mine.join("notes.txt").exists());
        // …but never an input, one holding an input, or one inside an input, force or not.
        let input = dir.path().join("x/cs");
        std::fs::create_dir_all(&input).unwrap();
        for target in [input.clone(), dir.path().join("x"), input.join("maps")] {
            for force in [false, true] {
                let e = StagedDir::new(out(&target, &[input.as_path()], force)).err().unwrap().to_string();
                assert!(e.contains("input"), "{} {force}: {e}", target.display());
            }
        }
        assert!(input.is_dir());
        // An empty folder is no one's work.
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        StagedDir::new(out(&empty, &[], false)).unwrap().commit().unwrap();
        // Nothing partial is left beside the targets.
        let partials = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains(".partial-"));
        assert_eq!(partials.count(), 0);
    }

    #[test]
    fn partials_of_dead_processes_are_removed_and_of_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("grid.npy");
        // A process id that is not running (the largest pid there can be is below 2^22).
        let dead = dir.path().join("grid.npy.partial-4194304");
        std::fs::write(&dead, "stale").unwrap();
        let live = dir.path().join(format!("grid.npy.partial-{}", std::process::id()));
        std::fs::write(&live, "ours").unwrap();
        remove_stale_partials(&target);
        assert!(!dead.exists() && live.exists());
        // `remove_partials` empties the whole process's registry, so it is tested in a process of
        // its own (engine/tests/partials.rs) rather than beside the other tests' writers.
    }
}
