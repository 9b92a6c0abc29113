//! Annotated video written by the ffmpeg command-line tool from raw YUV 4:2:0 frames
//! on a pipe (H.264, yuv420p, so every player opens it). A frame decoded as YUV is
//! drawn on a copy of its planes and handed over as it is: no RGB on the way.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Stdio};

use super::{draw_frame, FrameResult, Sink};
use crate::error::{Error, Result};
use crate::ffmpeg::{self, FFMPEG_HINT};
use crate::frame::{Frame, SourceKind};
use crate::picture::{rgb_to_yuv420p, ColorMatrix, RgbImage, Yuv420Image};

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
/// small CPU that decides whether the whole pipeline keeps up with 30 FPS. x264 keeps
/// its own thread count: one, two or `-tune zerolatency` (sliced threads) cost as
/// much CPU per frame or more (2.5 to 2.9 s per 600 720p frames each, measured), and
/// only the CPU time matters when inference keeps both cores busy.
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
    /// The frame drawn on, as YUV planes, and its even-sized part when it is odd.
    drawn: Yuv420Image,
    even: Yuv420Image,
    /// The frame drawn on as RGB, for frames that came as RGB (made when first needed).
    scratch: Option<RgbImage>,
    /// The bytes that go to ffmpeg, for those frames.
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
        let mut cmd = ffmpeg::command("ffmpeg");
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
        // The planes keep the source's colours (RGB frames are converted in BT.601):
        // the file says which, so that players do not guess from the frame size.
        let matrix = frame.image.yuv().map_or(ColorMatrix::Bt601, Yuv420Image::matrix);
        let mut child = cmd
            .args(["-c:v", "libx264", "-preset", &self.preset, "-pix_fmt", "yuv420p"])
            .args(["-colorspace", matrix.as_str()])
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::MissingAsset {
                what: format!("ffmpeg ({e})"),
                hint: FFMPEG_HINT.into(),
            })?;
        let stdin = child.stdin.take();
        if let Some(pipe) = &stdin {
            ffmpeg::widen_pipe(pipe, Yuv420Image::byte_len(even_w, even_h));
        }
        Ok(Encoding {
            source: frame.source.clone(),
            path,
            child,
            stdin,
            width: w,
            height: h,
            drawn: Yuv420Image::from_pixel(w, h, [0, 0, 0], matrix),
            even: Yuv420Image::from_pixel(even_w, even_h, [0, 0, 0], matrix),
            scratch: None,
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
        let (w, h) = (enc.width, enc.height);
        let same_size = (frame.width(), frame.height()) == (w, h);
        let bytes: &[u8] = match frame.image.yuv() {
            Some(yuv) if same_size => {
                yuv.crop_into(w, h, &mut enc.drawn);
                draw_frame(&mut enc.drawn, result);
                if w % 2 == 0 && h % 2 == 0 {
                    enc.drawn.as_raw()
                } else {
                    enc.drawn.crop_into(w & !1, h & !1, &mut enc.even);
                    enc.even.as_raw()
                }
            }
            _ => {
                let scratch = enc.scratch.get_or_insert_with(|| RgbImage::new(w, h));
                if same_size {
                    scratch.copy_from_slice(frame.image.rgb().as_raw());
                    draw_frame(scratch, result);
                } else {
                    // A frame of another size (another input into the same file): drawn
                    // at its own size, then letterboxed into the video's.
                    let mut drawn = frame.image.rgb().clone();
                    draw_frame(&mut drawn, result);
                    letterbox_into(&drawn, scratch);
                }
                rgb_to_yuv420p(scratch.as_raw(), w, h, &mut enc.yuv);
                &enc.yuv
            }
        };
        let path = enc.path.clone();
        let write = enc.stdin.as_mut().map(|s| s.write_all(bytes)).unwrap_or(Ok(()));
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
