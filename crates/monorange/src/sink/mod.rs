//! Where results go: JSON lines, annotated images, annotated videos.

mod annotate;
mod font;
mod images;
mod json;
mod routed;
mod video;

pub use annotate::{draw_frame, label_text};
pub use images::AnnotatedImages;
pub use json::{FrameRecord, JsonLines, ObjectRecord};
pub use routed::AnnotatedDir;
pub use video::{VideoEncoder, IMAGE_SEQUENCE_FPS};

use crate::detect::Detection;
use crate::distance::Distance;
use crate::error::Result;
use crate::source::Frame;

/// One detected object with what was measured about it.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredObject {
    pub detection: Detection,
    pub distance: Option<Distance>,
    /// Set when tracking is on and the object belongs to a track.
    pub track: Option<crate::track::TrackInfo>,
}

/// Everything a frame yields.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameResult {
    pub objects: Vec<MeasuredObject>,
    pub warnings: Vec<crate::track::Warning>,
    pub description: Option<FrameDescription>,
}

/// Finishes every sink, even after one fails; the first error wins.
pub fn finish_all(sinks: &mut [Box<dyn Sink + Send>]) -> crate::error::Result<()> {
    let mut first = Ok(());
    for sink in sinks {
        let r = sink.finish();
        if first.is_ok() {
            first = r;
        }
    }
    first
}

/// A scene description attached to a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDescription {
    pub text: String,
    /// `template` or `vlm`.
    pub source: String,
    /// The frame it describes (a model's reply arrives some frames later).
    pub of_frame: u64,
    /// Why the template stood in, or what the model is doing.
    pub note: Option<String>,
    /// Distances in the model's text that match no measured object.
    pub unverified_distances: Vec<String>,
}

/// Receives each frame with its result, in order.
pub trait Sink {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()>;

    /// Flushes and closes outputs; called once after the last frame.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}
