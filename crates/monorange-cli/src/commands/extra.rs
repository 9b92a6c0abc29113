//! The extra outputs of `eval` and `fit` (`--objects`, `--report`): written after
//! the figures are printed, and failing the command only then, since the figures are
//! the work done.

use std::path::Path;

/// Writes a report page as DIR/index.html, making DIR.
pub fn write_page(dir: &Path, page: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(dir.join("index.html"), page))
        .map_err(|e| e.to_string())
}

/// Says why an extra output could not be written, and whether it failed.
pub fn failed(flag: &str, path: &Path, written: Result<(), String>) -> bool {
    if let Err(err) = &written {
        eprintln!("monorange: {flag} {}: cannot write it: {err}", path.display());
    }
    written.is_err()
}
