//! `--mcap FILE`: a recording that robotics tools open (Foxglove, Lichtblick, Rerun),
//! written with the Foxglove SDK's own schemas: the channels of [`Publisher`] (the
//! camera image, boxes and labels over it, calibration, the camera above the road,
//! the objects on the road, the frame record and warnings), with an MCAP file as
//! their one sink. A live server (`serve --foxglove-port`) puts its own sink on a
//! publisher instead.

mod publish;
mod scene;
mod timeline;

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::{Context, McapWriterHandle};

use super::{FrameResult, Sink};
use crate::camera::CameraChoice;
use crate::distance::ClassSizes;
use crate::error::{Error, Result};
use crate::frame::Frame;
pub use publish::{topics, Publisher};
pub use scene::{CAMERA_FRAME, ROAD_FRAME};

/// Writes a run's frames into one MCAP file.
pub struct McapRecorder {
    path: PathBuf,
    publisher: Publisher,
    writer: Option<McapWriterHandle<BufWriter<std::fs::File>>>,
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
        let writer = ctx
            .mcap_writer()
            .create(BufWriter::new(file))
            .map_err(|e| cannot(e.to_string()))?;
        let publisher = Publisher::new(ctx, camera, sizes).map_err(|e| cannot(e.to_string()))?;
        Ok(McapRecorder {
            path: path.to_path_buf(),
            publisher,
            writer: Some(writer),
        })
    }

    /// The error, with its causes: the MCAP writer's own message ("I/O error from
    /// writing") hides the one a user acts on ("No space left on device").
    fn failed(&self, error: impl std::error::Error) -> Error {
        let mut reason = error.to_string();
        let mut cause = error.source();
        while let Some(c) = cause {
            let said = c.to_string();
            if !reason.contains(&said) {
                reason = format!("{reason}: {said}");
            }
            cause = c.source();
        }
        Error::Output {
            path: self.path.clone(),
            reason,
        }
    }
}

impl Sink for McapRecorder {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        if self.writer.is_none() {
            return Err(Error::Output {
                path: self.path.clone(),
                reason: "the recording is already closed".into(),
            });
        }
        self.publisher
            .publish(frame, result)
            .map(drop)
            .map_err(|reason| Error::Output {
                path: self.path.clone(),
                reason,
            })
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
    use std::sync::Arc;

    use crate::frame::{Detection, Distance, DistanceMethod, MeasuredObject, SourceKind, TrackId};

    use crate::frame::{Warning, WarningKind};
    use crate::geometry::BBox;
    use crate::picture::RgbImage;
    use foxglove::messages::{log, Log};
    use foxglove::Decode;

    fn frame(source: &str, index: u64, ts_ms: f64) -> Frame {
        Frame {
            image: RgbImage::from_pixel(64, 48, image::Rgb([90, 120, 150])).into(),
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
                track_id: Some(TrackId(7)),
                distance_m: Some(12.0),
                ttc_s: Some(1.5),
                headway_s: None,
                lost_s: None,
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
