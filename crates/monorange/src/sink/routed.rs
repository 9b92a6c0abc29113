//! An output folder: still images come out as annotated images, videos as
//! annotated videos, each named after its input.

use std::path::{Path, PathBuf};

use super::{AnnotatedImages, FrameResult, Sink, VideoEncoder};
use crate::error::Result;
use crate::frame::{Frame, SourceKind};

/// Annotated output in a folder: images as images, videos as videos.
pub struct AnnotatedDir {
    images: AnnotatedImages,
    videos: VideoEncoder,
}

impl AnnotatedDir {
    /// Writes into `dir`, created when missing.
    pub fn new(dir: &Path) -> Result<Self> {
        Ok(AnnotatedDir {
            images: AnnotatedImages::new(dir)?,
            videos: VideoEncoder::to_dir(dir),
        })
    }

    /// Every file written so far.
    pub fn written(&self) -> Vec<PathBuf> {
        self.images
            .written
            .iter()
            .chain(&self.videos.written)
            .cloned()
            .collect()
    }
}

impl Sink for AnnotatedDir {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        match frame.kind {
            SourceKind::Image => self.images.write(frame, result),
            SourceKind::Video { .. } => self.videos.write(frame, result),
        }
    }

    fn finish(&mut self) -> Result<()> {
        self.videos.finish()
    }
}
