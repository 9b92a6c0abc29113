//! `--mcap FILE`: a recording that robotics tools open (Foxglove, Lichtblick, Rerun),
//! written with the Foxglove SDK's own schemas. Per frame: the camera image as JPEG
//! (the frame as it came, not the drawn one), the boxes and labels over it, the
//! camera's calibration and its place above the road, every object as a box of its
//! real size on the road, the frame record of `run --json` (JSON encoding, so
//! nothing in the JSON is missing from the recording) and each warning as a log
//! line. Messages are stamped with the source's own time line (`ts_ms`), so a video
//! scrubs as it plays.

mod scene;
mod timeline;

use std::io::{BufWriter, Cursor};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{log, CameraCalibration, CompressedImage, FrameTransform, ImageAnnotations, Log, SceneUpdate};
use foxglove::{Channel, Context, McapWriterHandle, PartialMetadata, RawChannel, Schema};

use super::{FrameRecord, FrameResult, Sink};
use crate::camera::CameraChoice;
use crate::distance::ClassSizes;
use crate::error::{Error, Result};
use crate::frame::Frame;
pub use scene::{CAMERA_FRAME, ROAD_FRAME};
use timeline::Timeline;

/// The recording's topics.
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

/// JPEG quality of the recorded images: near what the eye cannot tell, a fifth of
/// the size of PNG.
const JPEG_QUALITY: u8 = 85;

/// The frame record's schema, as JSON Schema: its top-level fields (the README's
/// JSON contract has the whole).
const FRAME_SCHEMA: &str = r#"{"title":"monorange.Frame","type":"object","properties":{"source":{"type":"string"},"frame":{"type":"integer"},"ts_ms":{"type":"number"},"width":{"type":"integer"},"height":{"type":"integer"},"objects":{"type":"array"},"warnings":{"type":"array"}}}"#;

/// Writes a run's frames into one MCAP file.
pub struct McapRecorder {
    path: PathBuf,
    /// Held for the recording's life: channels and the writer only refer to it.
    _context: Arc<Context>,
    writer: Option<McapWriterHandle<BufWriter<std::fs::File>>>,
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

impl McapRecorder {
    /// A recording at `path` (replaced if it exists), of frames seen by `camera`,
    /// objects drawn at the sizes of `sizes`.
    pub fn create(path: &Path, camera: CameraChoice, sizes: ClassSizes) -> Result<McapRecorder> {
        let cannot = |what: String| Error::Output {
            path: path.to_path_buf(),
            reason: what,
        };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|e| cannot(format!("cannot make its folder {}: {e}", parent.display())))?;
        }
        let file = std::fs::File::create(path).map_err(|e| cannot(format!("cannot create it: {e}")))?;
        // A context of its own: channels and sinks of other recordings in the same
        // process (a server's, a test's) stay apart.
        let ctx = Context::new();
        let failed = |e: foxglove::FoxgloveError| Error::Output {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let writer = ctx.mcap_writer().create(BufWriter::new(file)).map_err(failed)?;
        let frames = ctx
            .channel_builder(topics::FRAMES)
            .message_encoding("json")
            .schema(Schema::new("monorange.Frame", "jsonschema", FRAME_SCHEMA.as_bytes()))
            .build_raw()
            .map_err(failed)?;
        Ok(McapRecorder {
            path: path.to_path_buf(),
            writer: Some(writer),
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
            _context: ctx,
            jpeg: Vec::new(),
        })
    }

    fn failed(&self, reason: impl std::fmt::Display) -> Error {
        Error::Output {
            path: self.path.clone(),
            reason: reason.to_string(),
        }
    }
}

impl Sink for McapRecorder {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        if self.writer.is_none() {
            return Err(self.failed("the recording is already closed"));
        }
        let ns = self.timeline.stamp(&frame.source, frame.index, frame.ts_ms);
        let ts = scene::timestamp(ns);
        let camera = self.camera.for_frame(frame.width(), frame.height())?;
        self.jpeg.clear();
        image::codecs::jpeg::JpegEncoder::new_with_quality(Cursor::new(&mut self.jpeg), JPEG_QUALITY)
            .encode_image(&frame.image)
            .map_err(|e| self.failed(format!("frame {}: JPEG: {e}", frame.index)))?;
        let at = || PartialMetadata::with_log_time(ns);
        self.image.log_with_meta(
            &CompressedImage {
                timestamp: Some(ts),
                frame_id: CAMERA_FRAME.into(),
                data: foxglove::bytes::Bytes::copy_from_slice(&self.jpeg),
                format: "jpeg".into(),
            },
            at(),
        );
        self.calibration.log_with_meta(&scene::calibration(&camera, ts), at());
        self.annotations.log_with_meta(&scene::annotations(result, ts), at());
        let (height_m, pitch_deg) = scene::mount_of(&camera, result);
        self.transforms
            .log_with_meta(&scene::camera_transform(height_m, pitch_deg, ts), at());
        self.scene.log_with_meta(&scene::scene(result, &self.sizes, ts), at());
        let record = serde_json::to_vec(&FrameRecord::new(frame, result)).map_err(|e| self.failed(e))?;
        self.frames.log_with_meta(&record, at());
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
        Ok(())
    }

    /// Flushes what was written: a run's end is not the recording's when the
    /// source plays again (`serve --source --loop`), so the file is closed (its
    /// index written) when the recorder is dropped, or by [`McapRecorder::close`].
    fn finish(&mut self) -> Result<()> {
        match &self.writer {
            Some(w) => w.flush().map_err(|e| self.failed(e)),
            None => Ok(()),
        }
    }
}

impl McapRecorder {
    /// Closes the recording: later frames are refused.
    pub fn close(&mut self) -> Result<()> {
        match self.writer.take() {
            Some(w) => w.close().map(drop).map_err(|e| self.failed(e)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{Detection, Distance, DistanceMethod, MeasuredObject, RgbImage, SourceKind, TrackId};
    use crate::frame::{Warning, WarningKind};
    use crate::geometry::BBox;
    use foxglove::Decode;

    fn frame(source: &str, index: u64, ts_ms: f64) -> Frame {
        Frame {
            image: RgbImage::from_pixel(64, 48, image::Rgb([90, 120, 150])),
            source: source.into(),
            index,
            ts_ms,
            kind: SourceKind::Image,
        }
    }

    fn warned() -> FrameResult {
        let detection = Detection {
            bbox: BBox::new(20.0, 20.0, 40.0, 36.0),
            score: 0.9,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        FrameResult {
            objects: vec![MeasuredObject {
                detection,
                distance: Some(Distance {
                    meters: 12.0,
                    sigma_m: Some(1.0),
                    method: DistanceMethod::Ground,
                }),
                track: None,
                bearing: None,
                place: Default::default(),
            }],
            warnings: vec![Warning {
                kind: WarningKind::ForwardCollision,
                track_id: TrackId(7),
                distance_m: 12.0,
                ttc_s: Some(1.5),
                headway_s: None,
                message: "collision in 1.5 s".into(),
            }],
            ..Default::default()
        }
    }

    #[test]
    fn warnings_are_log_lines_and_a_second_input_comes_after_the_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let camera = CameraChoice::FieldOfView { hfov_deg: 60.0 };
        let mut rec = McapRecorder::create(&path, camera, ClassSizes::default()).unwrap();
        rec.write(&frame("a.mp4", 0, 0.0), &warned()).unwrap();
        rec.write(&frame("a.mp4", 1, 40.0), &FrameResult::default()).unwrap();
        rec.write(&frame("b.mp4", 0, 0.0), &warned()).unwrap();
        // A run's end flushes and the recording goes on; closed, it takes no more.
        rec.finish().unwrap();
        rec.write(&frame("b.mp4", 1, 40.0), &FrameResult::default()).unwrap();
        rec.close().unwrap();
        rec.close().unwrap();
        assert!(rec.write(&frame("b.mp4", 2, 80.0), &FrameResult::default()).is_err());

        let bytes = std::fs::read(&path).unwrap();
        let (mut logs, mut images) = (Vec::new(), Vec::new());
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            match m.channel.topic.as_str() {
                topics::LOG => logs.push((m.log_time, Log::decode(&m.data[..]).unwrap())),
                topics::IMAGE => images.push(m.log_time),
                _ => {}
            }
        }
        assert_eq!(images, [0, 40_000_000, 1_040_000_000, 1_080_000_000]);
        assert_eq!(logs.len(), 2);
        assert_eq!((logs[0].0, logs[1].0), (0, 1_040_000_000));
        assert_eq!(logs[0].1.message, "collision in 1.5 s");
        assert_eq!(logs[1].1.file, "b.mp4");
        assert_eq!(logs[0].1.level, log::Level::Warning as i32);
    }
}
