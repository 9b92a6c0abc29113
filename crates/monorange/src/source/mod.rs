//! Frame sources: still images, directories of images, video files, cameras and
//! network streams.
//!
//! A source yields frames in order. A source may return `Err` for one item (a corrupt
//! image, damaged video data) and still yield further frames on the next call: the
//! caller reports the error and goes on, so work already done is never lost.

mod images;
mod paced;
mod stream;
mod video;

use std::path::{Path, PathBuf};

pub use images::{decode_image, decode_image_within, decode_peak_bytes, DecodeLimits, ImageFiles};
pub use paced::{Clock, Paced, WallClock};
pub use stream::{Reconnecting, StreamOptions, StreamSource, StreamUrl, CREDENTIALS_ENV, SCHEMES};
pub use video::{probe_video, Decoding, VideoInfo, VideoSource};

use crate::error::{Error, Result};
use crate::frame::{Frame, SourceKind};
use crate::picture::RgbImage;
use crate::picture::{PixelFormat, Pixels};

/// Yields frames one at a time.
pub trait FrameSource {
    /// The next frame, `Ok(None)` at the end. An `Err` concerns one item; calling
    /// again continues after it.
    fn next_frame(&mut self) -> Result<Option<Frame>>;

    /// Number of frames still expected, when known (for progress bars).
    fn len_hint(&self) -> Option<u64> {
        None
    }

    /// A live source (a camera) keeps producing frames whether or not they are taken:
    /// the engine drops frames rather than fall behind it.
    fn is_live(&self) -> bool {
        false
    }

    /// Hands back the pixels of a frame that is done with, for reuse.
    fn recycle(&mut self, pixels: Pixels) {
        drop(pixels);
    }
}

const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "bmp", "webp", "tif", "tiff"];

/// Whether a path names an image file that sources read (by its extension).
pub fn is_image_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        .unwrap_or(false)
}

fn is_camera_device(path: &Path) -> bool {
    path.to_str().is_some_and(|p| p.starts_with("/dev/video"))
}

/// What one command-line input is.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// One or more still images (a file, or a directory's images in name order).
    Images(Vec<PathBuf>),
    /// A video file, decoded through ffmpeg.
    Video(PathBuf),
    /// A V4L2 camera device.
    Camera(PathBuf),
    /// A network stream (`rtsp://`, `tcp://`, `http://...`), read live.
    Stream {
        /// Where it is.
        url: StreamUrl,
        /// How it is read.
        options: StreamOptions,
    },
}

impl Input {
    /// Classifies a path: a directory of images, an image file, a camera device or
    /// (any other regular file) a video for ffmpeg.
    pub fn from_path(path: &Path) -> Result<Input> {
        Input::scan(path).map(|(input, _)| input)
    }

    /// Like [`Input::from_path`], with the entries of a directory that are not
    /// images (videos, subfolders, other files), which are left out.
    pub fn scan(path: &Path) -> Result<(Input, Vec<PathBuf>)> {
        if let Some(url) = path.to_str().and_then(StreamUrl::parse) {
            let options = StreamOptions::default();
            return Ok((Input::Stream { url, options }, Vec::new()));
        }
        if is_camera_device(path) {
            return Ok((Input::Camera(path.to_path_buf()), Vec::new()));
        }
        let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::NotFound {
                path: path.to_path_buf(),
            },
            _ => Error::io(path, e),
        })?;
        if meta.is_dir() {
            let mut files = Vec::new();
            let mut skipped = Vec::new();
            for entry in std::fs::read_dir(path).map_err(|e| Error::io(path, e))? {
                let Ok(p) = entry.map(|e| e.path()) else { continue };
                if p.is_file() && is_image_path(&p) {
                    files.push(p);
                } else {
                    skipped.push(p);
                }
            }
            if files.is_empty() {
                return Err(Error::EmptyDirectory {
                    path: path.to_path_buf(),
                });
            }
            files.sort();
            skipped.sort();
            return Ok((Input::Images(files), skipped));
        }
        if !meta.is_file() {
            // A named pipe, socket or device would be waited on for ever.
            return Err(Error::Video {
                path: path.to_path_buf(),
                reason:
                    "not a regular file, a folder or a camera (/dev/videoN); to read a stream, save it to a file first"
                        .into(),
            });
        }
        let input = if is_image_path(path) {
            Input::Images(vec![path.to_path_buf()])
        } else {
            Input::Video(path.to_path_buf())
        };
        Ok((input, Vec::new()))
    }

    /// A camera or a stream: frames come whether or not they are read, and it may
    /// come back after it fails.
    pub fn is_live(&self) -> bool {
        matches!(self, Input::Camera(_) | Input::Stream { .. })
    }

    /// The same input, a stream read with `options`.
    pub fn with_stream_options(self, options: StreamOptions) -> Input {
        match self {
            Input::Stream { url, .. } => Input::Stream { url, options },
            other => other,
        }
    }

    /// Opens a video as if it were a camera: frames paced at their timestamps, and
    /// dropped when the pipeline falls behind. Other inputs open as usual.
    pub fn open_realtime(&self) -> Result<Box<dyn FrameSource + Send>> {
        self.open_with(PixelFormat::default(), true)
    }

    /// Opens the input as a frame source.
    pub fn open(&self) -> Result<Box<dyn FrameSource + Send>> {
        self.open_with(PixelFormat::default(), false)
    }

    /// Opens the input with video decoded to `format`, paced like a camera when
    /// `realtime` (see [`Input::open_realtime`]). Image files are RGB whatever the
    /// format.
    pub fn open_with(&self, format: PixelFormat, realtime: bool) -> Result<Box<dyn FrameSource + Send>> {
        Ok(match self {
            Input::Images(paths) => Box::new(ImageFiles::new(paths.clone())),
            Input::Video(path) if realtime => Box::new(Paced::new(VideoSource::open_as(path, format)?)),
            Input::Video(path) => Box::new(VideoSource::open_as(path, format)?),
            Input::Camera(path) => Box::new(VideoSource::open_camera_as(path, format)?),
            // Live already: never paced. Always YUV, as streams come.
            Input::Stream { url, options } if options.reconnect > 0 => Box::new(Reconnecting::open(url, options)?),
            Input::Stream { url, options } => Box::new(StreamSource::open(url, options)?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifies_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let err = Input::from_path(dir.path()).unwrap_err();
        assert!(matches!(err, Error::EmptyDirectory { .. }));
        std::fs::write(dir.path().join("b.png"), b"x").unwrap();
        std::fs::write(dir.path().join("a.JPG"), b"x").unwrap();
        std::fs::write(dir.path().join("notes.txt"), b"x").unwrap();
        match Input::from_path(dir.path()).unwrap() {
            Input::Images(files) => {
                let names: Vec<_> = files.iter().map(|p| p.file_name().unwrap()).collect();
                assert_eq!(names, ["a.JPG", "b.png"]);
            }
            other => panic!("expected images, got {other:?}"),
        }
        assert!(matches!(
            Input::from_path(&dir.path().join("missing.png")),
            Err(Error::NotFound { .. })
        ));
        assert_eq!(
            Input::from_path(&dir.path().join("notes.txt")).unwrap(),
            Input::Video(dir.path().join("notes.txt"))
        );
    }
}

/// Inputs classified before any model loads, so that typos fail fast.
#[derive(Debug, Default)]
pub struct ScannedInputs {
    /// The inputs that can be read.
    pub inputs: Vec<Input>,
    /// What a reader should know: folder entries left out.
    pub notes: Vec<String>,
    /// The paths that are not inputs, each with why.
    pub errors: Vec<Error>,
}

/// Classifies every path (see [`Input::scan`]).
pub fn scan_inputs(paths: &[PathBuf]) -> ScannedInputs {
    let mut scanned = ScannedInputs::default();
    for path in paths {
        match Input::scan(path) {
            Ok((input, skipped)) => {
                if !skipped.is_empty() {
                    let names: Vec<String> = skipped.iter().map(|p| p.display().to_string()).collect();
                    scanned.notes.push(format!(
                        "{}: {} entr{} that are not images left out (give videos and folders as inputs of their own): {}",
                        path.display(),
                        skipped.len(),
                        if skipped.len() == 1 { "y" } else { "ies" },
                        names.join(", ")
                    ));
                }
                scanned.inputs.push(input);
            }
            Err(e) => scanned.errors.push(e),
        }
    }
    scanned
}
