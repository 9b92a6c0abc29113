//! `serve --mcap FILE`: the live source recorded so that a restart, a crash or a
//! full disk loses as little as can be.
//!
//! - A start never replaces a recording: when FILE is there, the new one is FILE's
//!   name with the UTC time (`drive-20261222T093000Z.mcap`).
//! - What is recorded is flushed (the MCAP chunk finished) every [`FLUSH_EVERY`], so
//!   that after a SIGKILL the file reads back up to its last second.
//! - A write that fails (a full disk) is a log line, a `failed` recording state
//!   (`/healthz` `degraded` with the reason, an SSE `recording` event), and the
//!   recording goes on in a new file when one can be written again, tried every
//!   [`RETRY_EVERY`]. The source stays live meanwhile.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use monorange::camera::CameraChoice;
use monorange::distance::ClassSizes;
use monorange::frame::{Frame, FrameResult};
use monorange::sink::{fresh_path, McapRecorder, Sink};
use serde::Serialize;
use tokio::sync::watch;

/// How often what was recorded is put on disk.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// How often a failed recording tries a new file.
pub const RETRY_EVERY: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingState {
    Recording,
    Failed,
}

/// What the recording is doing, for `/healthz` and the event stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingStatus {
    pub state: RecordingState,
    /// The file's name (not where the server keeps it).
    pub file: String,
    /// Why it failed, while it has.
    pub error: Option<String>,
    /// Files this server start has recorded into.
    pub files: u32,
    /// When the state began, milliseconds since the Unix epoch.
    pub since_ms: u64,
}

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn name_of(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// The live pipeline's sink that records.
pub struct LiveRecording {
    wanted: PathBuf,
    camera: CameraChoice,
    sizes: ClassSizes,
    current: Option<(PathBuf, McapRecorder)>,
    last_flush: Instant,
    retry_at: Instant,
    files: u32,
    status: watch::Sender<RecordingStatus>,
}

impl LiveRecording {
    /// The first file, opened now: a recording that cannot start is the server's
    /// error at start, before anything else.
    pub fn start(
        wanted: &Path,
        camera: CameraChoice,
        sizes: ClassSizes,
    ) -> monorange::Result<(LiveRecording, watch::Receiver<RecordingStatus>)> {
        let path = fresh_path(wanted, SystemTime::now());
        let recorder = McapRecorder::create(&path, camera.clone(), sizes.clone())?;
        if path != wanted {
            eprintln!(
                "monorange: {} is there already: recording into {}",
                wanted.display(),
                path.display()
            );
        }
        let (status, watched) = watch::channel(RecordingStatus {
            state: RecordingState::Recording,
            file: name_of(&path),
            error: None,
            files: 1,
            since_ms: now_ms(),
        });
        let recording = LiveRecording {
            wanted: wanted.to_path_buf(),
            camera,
            sizes,
            current: Some((path, recorder)),
            last_flush: Instant::now(),
            retry_at: Instant::now(),
            files: 1,
            status,
        };
        Ok((recording, watched))
    }

    /// The recording stops here: said once, and a new file tried later.
    fn fail(&mut self, error: &monorange::Error) {
        let Some((path, recorder)) = self.current.take() else {
            return;
        };
        // Closing may fail too, on the same full disk; what is flushed stays.
        drop(recorder);
        eprintln!(
            "monorange: error: the recording stopped: {error}; trying a new file every {} s",
            RETRY_EVERY.as_secs()
        );
        self.retry_at = Instant::now() + RETRY_EVERY;
        self.status.send_replace(RecordingStatus {
            state: RecordingState::Failed,
            file: name_of(&path),
            error: Some(error.to_string().replace(&*path.to_string_lossy(), &name_of(&path))),
            files: self.files,
            since_ms: now_ms(),
        });
    }

    /// After a failure, a new file when the wait is over.
    fn reopen(&mut self) {
        if self.current.is_some() || Instant::now() < self.retry_at {
            return;
        }
        let path = fresh_path(&self.wanted, SystemTime::now());
        match McapRecorder::create(&path, self.camera.clone(), self.sizes.clone()) {
            Ok(recorder) => {
                self.files += 1;
                eprintln!("monorange: recording again, into {}", path.display());
                self.status.send_replace(RecordingStatus {
                    state: RecordingState::Recording,
                    file: name_of(&path),
                    error: None,
                    files: self.files,
                    since_ms: now_ms(),
                });
                self.current = Some((path, recorder));
                self.last_flush = Instant::now();
            }
            // Still no room: quietly, until the next try.
            Err(_) => self.retry_at = Instant::now() + RETRY_EVERY,
        }
    }
}

impl Sink for LiveRecording {
    /// Never an error for the pipeline: the source goes on when the recording fails.
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> monorange::Result<()> {
        self.reopen();
        let Some((_, recorder)) = self.current.as_mut() else {
            return Ok(());
        };
        let mut outcome = recorder.write(frame, result);
        if outcome.is_ok() && self.last_flush.elapsed() >= FLUSH_EVERY {
            self.last_flush = Instant::now();
            outcome = recorder.finish();
        }
        if let Err(e) = outcome {
            self.fail(&e);
        }
        Ok(())
    }

    fn finish(&mut self) -> monorange::Result<()> {
        if let Some((_, recorder)) = self.current.as_mut() {
            if let Err(e) = recorder.finish() {
                self.fail(&e);
            }
        }
        Ok(())
    }
}

impl Drop for LiveRecording {
    fn drop(&mut self) {
        if let Some((path, mut recorder)) = self.current.take() {
            if let Err(e) = recorder.close() {
                eprintln!("monorange: error: closing the recording {}: {e}", path.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use monorange::frame::SourceKind;
    use monorange::picture::RgbImage;

    fn frame(index: u64) -> Frame {
        Frame {
            image: RgbImage::new(64, 48).into(),
            source: "cam".into(),
            index,
            ts_ms: index as f64 * 40.0,
            kind: SourceKind::Video { fps: 25.0 },
        }
    }

    #[test]
    fn a_start_beside_an_old_recording_keeps_it() {
        let dir = tempfile::tempdir().unwrap();
        let wanted = dir.path().join("drive.mcap");
        std::fs::write(&wanted, b"yesterday's drive").unwrap();
        let camera = CameraChoice::FieldOfView { hfov_deg: 60.0 };
        let (mut recording, status) = LiveRecording::start(&wanted, camera, ClassSizes::default()).unwrap();
        recording.write(&frame(0), &FrameResult::default()).unwrap();
        drop(recording);
        assert_eq!(std::fs::read(&wanted).unwrap(), b"yesterday's drive");
        let name = status.borrow().file.clone();
        assert!(name.starts_with("drive-") && name.ends_with("Z.mcap"), "{name}");
        assert!(std::fs::metadata(dir.path().join(&name)).unwrap().len() > 0);
    }
}
