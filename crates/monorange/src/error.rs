//! One error type for the library. Every variant says what went wrong, where
//! (path, frame, line) and, where there is one, what to do about it.

use std::path::PathBuf;

/// Library result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("{path}: not a readable image ({reason})")]
    Image { path: PathBuf, reason: String },

    #[error("{path}: {reason}")]
    Video { path: PathBuf, reason: String },

    #[error("{path}: no images found in this directory (looked for .png, .jpg, .jpeg, .bmp, .webp, .tif, .tiff)")]
    EmptyDirectory { path: PathBuf },

    #[error("{path}: no such file or directory")]
    NotFound { path: PathBuf },

    #[error("{path}: {reason}")]
    Camera { path: PathBuf, reason: String },

    #[error("invalid camera: {0}")]
    InvalidCamera(String),

    #[error("{what} not found; {hint}")]
    MissingAsset { what: String, hint: String },

    /// An inference runtime's library (`runtime` names which: ONNX Runtime, OpenVINO).
    #[error("{runtime} library {path}: {reason}")]
    Runtime {
        runtime: &'static str,
        path: PathBuf,
        reason: String,
    },

    #[error("model {path}: {reason}")]
    Model { path: PathBuf, reason: String },

    #[error("inference failed: {0}")]
    Inference(String),

    #[error("{path}: {reason}")]
    Output { path: PathBuf, reason: String },

    /// An output failed while writing frames of `input`; it is closed for the rest
    /// of the run, the other outputs go on.
    #[error("{input}: an output failed and is closed: {reason}")]
    OutputFailed { input: String, reason: String },

    #[error("{path}: line {line}, column {column}: {reason}")]
    Dataset {
        path: PathBuf,
        line: usize,
        column: String,
        reason: String,
    },

    #[error("{path}: {reason}")]
    ModelFile { path: PathBuf, reason: String },

    #[error("vision-language model at {url}: {reason}")]
    Vlm { url: String, reason: String },

    /// A setting with a value it cannot take; `key` is its name in a settings file,
    /// such as `detector.conf`.
    #[error("setting {key}: {reason}")]
    Setting { key: String, reason: String },

    /// A settings file that cannot be used: where, and why.
    #[error("{path}: {reason}")]
    Config { path: PathBuf, reason: String },

    #[error("invalid argument: {0}")]
    InvalidArgument(String),

    /// The data does not fix what was asked of it (too few cars to calibrate from).
    #[error("{0}")]
    TooLittleData(String),
}

impl Error {
    pub(crate) fn setting(key: &str, reason: impl Into<String>) -> Self {
        Error::Setting {
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// A message from another program (a runtime, ffmpeg) on one line: its last line
/// that is not a C++ source location or exception frame (those come first), else
/// its first line.
pub(crate) fn one_line(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let useful = lines
        .iter()
        .rev()
        .find(|l| !l.contains(".cpp:") && !l.starts_with("Exception from"))
        .or(lines.first());
    useful.map_or_else(String::new, |l| l.to_string())
}
