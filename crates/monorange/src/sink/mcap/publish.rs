//! The Foxglove channels of a run, on a context whose sinks decide where the
//! messages go (an MCAP file, a live WebSocket server). Per frame: the camera image
//! as JPEG (the frame as it came, not the drawn one), the boxes and labels over it,
//! the camera's calibration and its place above the road, every object as a box of
//! its real size on the road, the frame record of `run --json` (JSON encoding, so
//! nothing in the JSON is missing) and each warning as a log line. Messages are
//! stamped with the source's own time line (`ts_ms`), so a video scrubs as it plays.

use std::io::Cursor;
use std::sync::Arc;

use foxglove::messages::{log, CameraCalibration, CompressedImage, FrameTransform, ImageAnnotations, Log, SceneUpdate};
use foxglove::{Channel, Context, FoxgloveError, PartialMetadata, RawChannel, Schema};

use super::scene::{self, CAMERA_FRAME};
use super::timeline::Timeline;
use crate::camera::CameraChoice;
use crate::distance::ClassSizes;
use crate::frame::{Frame, FrameResult};
use crate::sink::FrameRecord;

/// The channels' topics.
pub mod topics {
    /// The frame as it came, JPEG (`foxglove.CompressedImage`).
    pub const IMAGE: &str = "/camera/image";
    /// Boxes, labels and lane lines over it (`foxglove.ImageAnnotations`).
    pub const ANNOTATIONS: &str = "/camera/annotations";
    /// The pinhole model (`foxglove.CameraCalibration`).
    pub const CALIBRATION: &str = "/camera/calibration";
    /// The camera above the road (`foxglove.FrameTransform`, road to camera).
    pub const TRANSFORMS: &str = "/tf";
    /// Objects and lane lines on the road, metres (`foxglove.SceneUpdate`).
    pub const SCENE: &str = "/scene";
    /// The `run --json` record of the frame, JSON.
    pub const FRAMES: &str = "/monorange/frame";
    /// Each warning of the frame (`foxglove.Log`).
    pub const LOG: &str = "/monorange/log";
}

/// JPEG quality of the images: near what the eye cannot tell, a fifth of the size
/// of PNG.
const JPEG_QUALITY: u8 = 85;

/// The frame record's schema, as JSON Schema: its top-level fields (the README's
/// JSON contract has the whole).
const FRAME_SCHEMA: &str = r#"{"title":"monorange.Frame","type":"object","properties":{"source":{"type":"string"},"frame":{"type":"integer"},"ts_ms":{"type":"number"},"width":{"type":"integer"},"height":{"type":"integer"},"objects":{"type":"array"},"warnings":{"type":"array"}}}"#;

/// Turns frames into messages on the channels of one context.
pub struct Publisher {
    /// Held for the publisher's life: channels and sinks only refer to it.
    context: Arc<Context>,
    camera: CameraChoice,
    sizes: ClassSizes,
    timeline: Timeline,
    image: Channel<CompressedImage>,
    annotations: Channel<ImageAnnotations>,
    calibration: Channel<CameraCalibration>,
    transforms: Channel<FrameTransform>,
    scene: Channel<SceneUpdate>,
    frames: Arc<RawChannel>,
    log: Channel<Log>,
    jpeg: Vec<u8>,
}

impl Publisher {
    /// The channels on `context`, for frames seen by `camera`, objects drawn at
    /// the sizes of `sizes`.
    pub fn new(context: Arc<Context>, camera: CameraChoice, sizes: ClassSizes) -> Result<Publisher, FoxgloveError> {
        let ctx = &context;
        let frames = ctx
            .channel_builder(topics::FRAMES)
            .message_encoding("json")
            .schema(Schema::new("monorange.Frame", "jsonschema", FRAME_SCHEMA.as_bytes()))
            .build_raw()?;
        Ok(Publisher {
            camera,
            sizes,
            timeline: Timeline::default(),
            image: ctx.channel_builder(topics::IMAGE).build(),
            annotations: ctx.channel_builder(topics::ANNOTATIONS).build(),
            calibration: ctx.channel_builder(topics::CALIBRATION).build(),
            transforms: ctx.channel_builder(topics::TRANSFORMS).build(),
            scene: ctx.channel_builder(topics::SCENE).build(),
            frames,
            log: ctx.channel_builder(topics::LOG).build(),
            jpeg: Vec::new(),
            context,
        })
    }

    /// The context the channels are on.
    pub fn context(&self) -> &Arc<Context> {
        &self.context
    }

    /// Logs one frame on every channel; its stamp on the time line, nanoseconds.
    /// A channel no sink listens to (a live viewer subscribes to some) costs nothing:
    /// its message, the JPEG above all, is made only for a listener.
    pub fn publish(&mut self, frame: &Frame, result: &FrameResult) -> Result<u64, String> {
        let ns = self.timeline.stamp(&frame.source, frame.index, frame.ts_ms);
        let ts = scene::timestamp(ns);
        let camera = self
            .camera
            .for_frame(frame.width(), frame.height())
            .map_err(|e| e.to_string())?;
        let at = || PartialMetadata::with_log_time(ns);
        if self.image.has_sinks() {
            self.jpeg.clear();
            image::codecs::jpeg::JpegEncoder::new_with_quality(Cursor::new(&mut self.jpeg), JPEG_QUALITY)
                .encode_image(frame.image.rgb())
                .map_err(|e| format!("frame {}: JPEG: {e}", frame.index))?;
            self.image.log_with_meta(
                &CompressedImage {
                    timestamp: Some(ts),
                    frame_id: CAMERA_FRAME.into(),
                    data: foxglove::bytes::Bytes::copy_from_slice(&self.jpeg),
                    format: "jpeg".into(),
                },
                at(),
            );
        }
        if self.calibration.has_sinks() {
            self.calibration.log_with_meta(&scene::calibration(&camera, ts), at());
        }
        if self.annotations.has_sinks() {
            self.annotations.log_with_meta(&scene::annotations(result, ts), at());
        }
        if self.transforms.has_sinks() {
            let (height_m, pitch_deg) = scene::mount_of(&camera, result);
            self.transforms
                .log_with_meta(&scene::camera_transform(height_m, pitch_deg, ts), at());
        }
        if self.scene.has_sinks() {
            self.scene.log_with_meta(&scene::scene(result, &self.sizes, ts), at());
        }
        if self.frames.has_sinks() {
            let record = serde_json::to_vec(&FrameRecord::new(frame, result)).map_err(|e| e.to_string())?;
            self.frames.log_with_meta(&record, at());
        }
        for w in &result.warnings {
            // The words, as a log panel shows them; the figures are in the frame record.
            self.log.log_with_meta(
                &Log {
                    timestamp: Some(ts),
                    level: log::Level::Warning as i32,
                    message: w.message.clone(),
                    name: "monorange".into(),
                    file: frame.source.clone(),
                    line: 0,
                },
                at(),
            );
        }
        Ok(ns)
    }
}
