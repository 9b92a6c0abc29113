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

use crate::error::Result;
use crate::frame::Frame;
pub use crate::frame::{FrameDescription, FrameResult, MeasuredObject};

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

/// Receives each frame with its result, in order.
pub trait Sink {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()>;

    /// Flushes and closes outputs; called once after the last frame.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}
