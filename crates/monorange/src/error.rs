//! One error type for the library. Every variant says what went wrong, where
//! (path, frame, line) and, where there is one, what to do about it.

use std::path::PathBuf;

/// Library result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, with the input it concerns. Every variant displays as one line
/// that names the file, URL or setting and the reason.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or folder that could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: std::io::Error,
    },

    /// An image file that does not decode.
    #[error("{path}: not a readable image ({reason})")]
    Image {
        /// The image file.
        path: PathBuf,
        /// Why it does not decode.
        reason: String,
    },

    /// A video (or camera) that cannot be opened or read.
    #[error("{path}: {reason}")]
    Video {
        /// The video file or camera device.
        path: PathBuf,
        /// What failed.
        reason: String,
    },

    /// A folder given as an input that holds no images.
    #[error("{path}: no images found in this directory (looked for .png, .jpg, .jpeg, .bmp, .webp, .tif, .tiff)")]
    EmptyDirectory {
        /// The folder.
        path: PathBuf,
    },

    /// A path that does not exist.
    #[error("{path}: no such file or directory")]
    NotFound {
        /// The path.
        path: PathBuf,
    },

    /// A camera file that cannot be used.
    #[error("{path}: {reason}")]
    Camera {
        /// The camera file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// Camera values no real camera has (a field of view out of range, an empty image).
    #[error("invalid camera: {0}")]
    InvalidCamera(String),

    /// A file the installation should provide (the default model, a runtime).
    #[error("{what} not found; {hint}")]
    MissingAsset {
        /// What is missing.
        what: String,
        /// How to install it.
        hint: String,
    },

    /// An inference runtime's library (`runtime` names which: ONNX Runtime, OpenVINO).
    #[error("{runtime} library {path}: {reason}")]
    Runtime {
        /// The runtime's name.
        runtime: &'static str,
        /// The shared library.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },

    /// A detector model that cannot be loaded or run as a YOLO detector.
    #[error("model {path}: {reason}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// The runtime failed on a frame.
    #[error("inference failed: {0}")]
    Inference(String),

    /// An output that cannot be opened.
    #[error("{path}: {reason}")]
    Output {
        /// The output file or folder.
        path: PathBuf,
        /// Why it cannot be opened.
        reason: String,
    },

    /// An output failed while writing frames of `input`; it is closed for the rest
    /// of the run, the other outputs go on.
    #[error("{input}: an output failed and is closed: {reason}")]
    OutputFailed {
        /// The input whose frame was being written.
        input: String,
        /// What failed, naming the output.
        reason: String,
    },

    /// A labelled dataset with a value it cannot take.
    #[error("{path}: line {line}, column {column}: {reason}")]
    Dataset {
        /// The dataset file.
        path: PathBuf,
        /// Its line, from 1.
        line: usize,
        /// The column's name.
        column: String,
        /// What is wrong with the value.
        reason: String,
    },

    /// A fitted model file that cannot be read.
    #[error("{path}: {reason}")]
    ModelFile {
        /// The model file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// A vision-language model server that failed or answered what cannot be used.
    #[error("vision-language model at {url}: {reason}")]
    Vlm {
        /// The server's URL (without credentials).
        url: String,
        /// What failed.
        reason: String,
    },

    /// A setting with a value it cannot take; `key` is its name in a settings file,
    /// such as `detector.conf`.
    #[error("setting {key}: {reason}")]
    Setting {
        /// The setting's key.
        key: String,
        /// Why the value cannot be used.
        reason: String,
    },

    /// A settings file that cannot be used: where, and why.
    #[error("{path}: {reason}")]
    Config {
        /// The settings file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// An argument of a library call that cannot be used.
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
