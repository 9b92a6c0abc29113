//! Annotated video written by the ffmpeg command-line tool from raw RGB frames on a
//! pipe (H.264, yuv420p, so every player opens it).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use super::{draw_frame, FrameResult, Sink};
use crate::error::{Error, Result};
use crate::source::{Frame, RgbImage, SourceKind};

/// Frame rate of a video made from still images.
pub const IMAGE_SEQUENCE_FPS: f64 = 10.0;

/// One output video per input video: a new file starts when the source changes.
pub struct VideoEncoder {
    target: VideoTarget,
    current: Option<Encoding>,
    /// Files finished so far.
    pub written: Vec<PathBuf>,
    preset: String,
}

/// The x264 preset of annotated videos. `ultrafast` costs about 4 ms of CPU per 720p
/// frame on this project's reference 2-core machine, `veryfast` about 20 ms: on a
/// small CPU that decides whether the whole pipeline keeps up with 30 FPS.
pub const DEFAULT_X264_PRESET: &str = "ultrafast";

enum VideoTarget {
    /// Exactly this file.
    File(PathBuf),
    /// `<dir>/<input stem>.mp4` for each input.
    Dir(PathBuf),
}

struct Encoding {
    source: String,
    path: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
    width: u32,
    height: u32,
    scratch: RgbImage,
}

impl VideoEncoder {
    /// Writes into `path` itself.
    pub fn to_file(path: &Path) -> Self {
        Self::new(VideoTarget::File(path.to_path_buf()))
    }

    /// Writes `<dir>/<stem>.mp4` per input video.
    pub fn to_dir(dir: &Path) -> Self {
        Self::new(VideoTarget::Dir(dir.to_path_buf()))
    }

    fn new(target: VideoTarget) -> Self {
        VideoEncoder {
            target,
            current: None,
            written: Vec::new(),
            preset: DEFAULT_X264_PRESET.into(),
        }
    }

    /// Another x264 preset (`ultrafast` .. `veryslow`): smaller files, more CPU.
    pub fn with_preset(mut self, preset: &str) -> Self {
        self.preset = preset.to_string();
        self
    }

    fn start(&mut self, frame: &Frame, fps: f64) -> Result<Encoding> {
        let path = match &self.target {
            VideoTarget::File(p) => p.clone(),
            VideoTarget::Dir(d) => {
                let stem = Path::new(&frame.source)
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("video");
                d.join(format!("{stem}.mp4"))
            }
        };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let (w, h) = (frame.width(), frame.height());
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-nostdin", "-hide_banner", "-v", "error", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &format!("{w}x{h}")])
            .args(["-r", &format!("{fps}"), "-i", "-"]);
        // yuv420p needs even dimensions; crop the odd pixel if there is one.
        if w % 2 == 1 || h % 2 == 1 {
            cmd.args(["-vf", "crop=trunc(iw/2)*2:trunc(ih/2)*2"]);
        }
        let mut child = cmd
            .args(["-c:v", "libx264", "-preset", &self.preset, "-pix_fmt", "yuv420p"])
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::MissingAsset {
                what: format!("ffmpeg ({e})"),
                hint: "install ffmpeg (scripts/setup does it with apt-get)".into(),
            })?;
        let stdin = child.stdin.take();
        Ok(Encoding {
            source: frame.source.clone(),
            path,
            child,
            stdin,
            width: w,
            height: h,
            scratch: RgbImage::new(w, h),
        })
    }

    fn close_current(&mut self) -> Result<()> {
        let Some(mut enc) = self.current.take() else {
            return Ok(());
        };
        drop(enc.stdin.take());
        let mut stderr = String::new();
        if let Some(mut e) = enc.child.stderr.take() {
            let _ = e.read_to_string(&mut stderr);
        }
        let status = enc.child.wait().map_err(|e| Error::io(&enc.path, e))?;
        if !status.success() {
            return Err(Error::Output {
                path: enc.path,
                reason: format!("ffmpeg could not encode the video: {}", stderr.trim()),
            });
        }
        self.written.push(enc.path);
        Ok(())
    }
}

impl Sink for VideoEncoder {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        let fps = match frame.kind {
            SourceKind::Video { fps } => fps,
            SourceKind::Image => IMAGE_SEQUENCE_FPS,
        };
        // A folder target gets one file per input; a file target takes every frame.
        let new_source = self.current.as_ref().is_some_and(|c| c.source != frame.source);
        if new_source && matches!(self.target, VideoTarget::Dir(_)) {
            self.close_current()?;
        }
        if self.current.is_none() {
            self.current = Some(self.start(frame, fps)?);
        }
        let Some(enc) = self.current.as_mut() else {
            return Ok(());
        };
        if (frame.width(), frame.height()) != (enc.width, enc.height) {
            return Err(Error::Output {
                path: enc.path.clone(),
                reason: format!(
                    "frame {} is {}x{} but the video is {}x{}",
                    frame.index,
                    frame.width(),
                    frame.height(),
                    enc.width,
                    enc.height
                ),
            });
        }
        enc.scratch.copy_from_slice(frame.image.as_raw());
        draw_frame(&mut enc.scratch, result);
        let path = enc.path.clone();
        let write = enc
            .stdin
            .as_mut()
            .map(|s| s.write_all(enc.scratch.as_raw()))
            .unwrap_or(Ok(()));
        if let Err(e) = write {
            // ffmpeg died; its own message says why.
            let reason = match self.close_current() {
                Err(inner) => inner.to_string(),
                Ok(()) => e.to_string(),
            };
            return Err(Error::Output { path, reason });
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.close_current()
    }
}
