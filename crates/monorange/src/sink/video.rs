//! Annotated video written by the ffmpeg command-line tool from raw YUV 4:2:0 frames
//! on a pipe (H.264, yuv420p, so every player opens it).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use super::yuv::rgb_to_yuv420p;
use super::{draw_frame, FrameResult, Sink};
use crate::error::{Error, Result};
use crate::frame::{Frame, RgbImage, SourceKind};

/// ffmpeg in a process group of its own, so that a Ctrl-C at the terminal reaches
/// only monorange, which then finishes the frame, closes the outputs and ends ffmpeg.
fn own_group(mut cmd: Command) -> Command {
    use std::os::unix::process::CommandExt;
    cmd.process_group(0);
    cmd
}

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
    yuv: Vec<u8>,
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
        // yuv420p needs even dimensions: the odd pixel, if any, is cut.
        let (even_w, even_h) = (w & !1, h & !1);
        let mut cmd = own_group(Command::new("ffmpeg"));
        cmd.args(["-nostdin", "-hide_banner", "-v", "error", "-y"])
            .args([
                "-f",
                "rawvideo",
                "-pix_fmt",
                "yuv420p",
                "-s",
                &format!("{even_w}x{even_h}"),
            ])
            .args(["-r", &format!("{fps}"), "-i", "-"]);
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
            yuv: Vec::new(),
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
            // ffmpeg names the file too; once is enough.
            let path_text = enc.path.to_string_lossy().to_string();
            let said = stderr
                .lines()
                .map(|l| l.trim().trim_start_matches(&*path_text).trim_start_matches(':').trim())
                .collect::<Vec<_>>()
                .join("\n")
                .replace(&*path_text, "the file");
            return Err(Error::Output {
                path: enc.path,
                reason: format!("ffmpeg could not encode the video: {}", crate::error::one_line(&said)),
            });
        }
        self.written.push(enc.path);
        Ok(())
    }
}

/// Scales `src` to fit inside `dst`, keeping its aspect ratio, centred on black.
fn letterbox_into(src: &RgbImage, dst: &mut RgbImage) {
    let scale = (dst.width() as f64 / src.width() as f64).min(dst.height() as f64 / src.height() as f64);
    let w = ((src.width() as f64 * scale).round() as u32).clamp(1, dst.width());
    let h = ((src.height() as f64 * scale).round() as u32).clamp(1, dst.height());
    let scaled = image::imageops::resize(src, w, h, image::imageops::FilterType::Triangle);
    for p in dst.pixels_mut() {
        *p = image::Rgb([0, 0, 0]);
    }
    let (x0, y0) = ((dst.width() - w) / 2, (dst.height() - h) / 2);
    image::imageops::replace(dst, &scaled, i64::from(x0), i64::from(y0));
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
        if (frame.width(), frame.height()) == (enc.width, enc.height) {
            enc.scratch.copy_from_slice(frame.image.as_raw());
            draw_frame(&mut enc.scratch, result);
        } else {
            // A frame of another size (another input into the same file): drawn at
            // its own size, then letterboxed into the video's.
            let mut drawn = frame.image.clone();
            draw_frame(&mut drawn, result);
            letterbox_into(&drawn, &mut enc.scratch);
        }
        let path = enc.path.clone();
        rgb_to_yuv420p(enc.scratch.as_raw(), enc.width, enc.height, &mut enc.yuv);
        let write = enc.stdin.as_mut().map(|s| s.write_all(&enc.yuv)).unwrap_or(Ok(()));
        if let Err(e) = write {
            // ffmpeg died; its own message says why.
            self.close_current()?;
            return Err(Error::Output {
                path,
                reason: e.to_string(),
            });
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.close_current()
    }
}
