//! `files::remove_partials` removes every partial file and folder this process registered: the
//! signal handler's clean-up. It empties the process's whole registry, so this file holds a
//! single test, in a process of its own.

use tson_engine::files::{partial_path, register_partial, remove_partials, OutputFolder, StagedDir};

#[test]
fn an_interrupted_process_removes_its_partial_files_and_folders_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let file = partial_path(&dir.path().join("grid.npy"));
    std::fs::write(&file, "ours").unwrap();
    register_partial(&file);
    let done = dir.path().join("done.json");
    std::fs::write(&done, "finished").unwrap();
    let target = dir.path().join("maps");
    let staged = StagedDir::new(OutputFolder { target: &target, kind: "maps", inputs: &[], force: false }).unwrap();
    std::fs::write(staged.path().join("maps.exr"), "half").unwrap();
    let removed = remove_partials();
    assert!(removed.contains(&file) && removed.contains(&staged.path().to_path_buf()), "{removed:?}");
    assert!(!file.exists() && !staged.path().exists() && !target.exists());
    assert_eq!(std::fs::read_to_string(&done).unwrap(), "finished", "a finished file is kept");
    assert!(remove_partials().is_empty(), "the registry is emptied");
}
