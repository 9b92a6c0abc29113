//! Where results go: JSON lines, annotated images, annotated videos, MCAP recordings.

mod alerts_overlay;
mod annotate;
mod canvas;
mod events;
mod font;
mod fresh;
mod images;
mod json;
mod mcap;
mod outputs;
mod planes;
mod road_overlay;
mod routed;
mod video;

pub use annotate::{draw_frame, label_text};
pub use canvas::Canvas;
pub use events::{enforce_cap, is_clip_file_name, list_clips, ClipInfo, EventClips, EventConfig, CLIP_EXTENSIONS};
pub use fresh::{fresh_path, utc_stamp};
pub use images::AnnotatedImages;
pub use json::{FrameRecord, JsonLines, ObjectRecord};
pub use mcap::{topics as mcap_topics, McapRecorder, Publisher as FoxglovePublisher, CAMERA_FRAME, ROAD_FRAME};
pub use outputs::{OutputFate, Outputs, Unopened};
pub use routed::AnnotatedDir;
pub use video::{VideoEncoder, IMAGE_SEQUENCE_FPS};

use crate::error::Result;
use crate::frame::Frame;
use crate::frame::{FrameResult, MeasuredObject};

/// Receives each frame with its result, in order.
pub trait Sink {
    /// Writes one frame and its result.
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()>;

    /// Flushes and closes outputs; called once after the last frame.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}
