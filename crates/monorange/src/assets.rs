//! Finds the files that `scripts/setup` installs: the ONNX Runtime library and the
//! default detector. Lookup order, first hit wins:
//! 1. an explicit environment variable (`MONORANGE_ORT_LIB` or `ORT_DYLIB_PATH`,
//!    `MONORANGE_MODEL`),
//! 2. `$MONORANGE_HOME`,
//! 3. a `.monorange/` folder in the current directory or any parent,
//! 4. a `.monorange/` folder beside the executable or any parent (a cargo build in the
//!    checkout finds the checkout's folder),
//! 5. `../lib/monorange/` from the executable's folder: the Debian package's layout
//!    (`/usr/bin/monorange`, `/usr/lib/monorange/`).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// File name of the default detector inside `<home>/models/`.
pub const DEFAULT_MODEL_FILE: &str = "yolov12n.onnx";

const SETUP_HINT: &str = "run scripts/setup in the monorange checkout";

fn home_candidates() -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Some(home) = std::env::var_os("MONORANGE_HOME") {
        out.push(PathBuf::from(home));
    }
    let mut push_ancestors = |start: &Path| {
        for dir in start.ancestors() {
            let candidate = dir.join(".monorange");
            if candidate.is_dir() {
                out.push(candidate);
            }
        }
    };
    if let Ok(cwd) = std::env::current_dir() {
        push_ancestors(&cwd);
    }
    if let Some(dir) = exe_dir() {
        push_ancestors(&dir);
        if let Some(installed) = installed_home(&dir) {
            out.push(installed);
        }
    }
    out
}

fn exe_dir() -> Option<PathBuf> {
    std::env::current_exe().ok()?.parent().map(Path::to_path_buf)
}

/// The package's read-only home beside `bin/`, when there is one.
fn installed_home(exe_dir: &Path) -> Option<PathBuf> {
    let home = exe_dir.parent()?.join("lib/monorange");
    home.is_dir().then_some(home)
}

fn find_in_homes(relative: &str) -> Option<PathBuf> {
    home_candidates()
        .into_iter()
        .map(|home| home.join(relative))
        .find(|p| p.exists())
}

/// Path of the ONNX Runtime shared library.
pub fn onnxruntime_library() -> Result<PathBuf> {
    for var in ["MONORANGE_ORT_LIB", "ORT_DYLIB_PATH"] {
        if let Some(p) = std::env::var_os(var) {
            return Ok(PathBuf::from(p));
        }
    }
    find_in_homes("lib/libonnxruntime.so").ok_or_else(|| Error::MissingAsset {
        what: "ONNX Runtime library (libonnxruntime.so)".into(),
        hint: format!("{SETUP_HINT}, or set MONORANGE_ORT_LIB=/path/to/libonnxruntime.so"),
    })
}

/// The checkout's `fixtures/` folder (bundled demo media), searched upwards from the
/// current directory and from the executable.
pub fn fixtures_dir() -> Option<PathBuf> {
    let starts = [std::env::current_dir().ok(), std::env::current_exe().ok()];
    starts
        .into_iter()
        .flatten()
        .flat_map(|s| s.ancestors().map(|d| d.join("fixtures")).collect::<Vec<_>>())
        .find(|d| d.join("README.md").is_file())
}

/// Where compiled and rewritten models are kept between runs: `$MONORANGE_CACHE`,
/// else `cache/` in the installation folder; `None` without either.
pub fn cache_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("MONORANGE_CACHE") {
        return Some(PathBuf::from(dir));
    }
    let home = home_candidates().into_iter().next()?;
    // The package's home is read-only for users: their cache is their own.
    if exe_dir().and_then(|d| installed_home(&d)).as_ref() == Some(&home) {
        let user_cache = std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
        return Some(user_cache.join("monorange"));
    }
    Some(home.join("cache"))
}

/// Path of the OpenVINO C library, when it is installed.
pub fn openvino_library() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("MONORANGE_OPENVINO_LIB") {
        return Ok(PathBuf::from(p));
    }
    find_in_homes("openvino/libopenvino_c.so").ok_or_else(|| Error::MissingAsset {
        what: "OpenVINO runtime (libopenvino_c.so)".into(),
        hint: format!("{SETUP_HINT}, or set MONORANGE_OPENVINO_LIB=/path/to/libopenvino_c.so"),
    })
}

/// Path of the default detector model.
pub fn default_model() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("MONORANGE_MODEL") {
        return Ok(PathBuf::from(p));
    }
    find_in_homes(&format!("models/{DEFAULT_MODEL_FILE}")).ok_or_else(|| Error::MissingAsset {
        what: format!("default detector model ({DEFAULT_MODEL_FILE})"),
        hint: format!("{SETUP_HINT}, or pass --model PATH / set MONORANGE_MODEL"),
    })
}

/// What this installation finds of the files `scripts/setup` or the package put in
/// place, each `None` where it is missing: what `monorange --version` reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Installed {
    /// The default detector.
    pub model: Option<PathBuf>,
    /// OpenVINO's C library.
    pub openvino: Option<PathBuf>,
    /// ONNX Runtime's library.
    pub onnxruntime: Option<PathBuf>,
}

/// Looks up the default detector and the runtimes as a run would, without loading any.
/// Paths are resolved through their links, so that a library's file name shows its
/// version.
pub fn installed() -> Installed {
    let found = |path: Result<PathBuf>| {
        let path = path.ok().filter(|p| p.exists())?;
        Some(std::fs::canonicalize(&path).unwrap_or(path))
    };
    Installed {
        model: found(default_model()),
        openvino: found(openvino_library()),
        onnxruntime: found(onnxruntime_library()),
    }
}
