//! Annotated video encoded by x264 (H.264, yuv420p, so every player opens it), through
//! ffmpeg's libraries in this process, or the ffmpeg program where monorange is built
//! without them. A frame decoded as YUV is drawn on a copy of its planes and handed
//! over as it is: no RGB on the way.

use std::path::{Path, PathBuf};

use super::planes::DrawnPlanes;
use super::{FrameResult, Sink};
use crate::error::{Error, Result};
#[cfg(not(feature = "libav"))]
use crate::ffmpeg::Encoder as FileEncoder;
use crate::frame::{Frame, SourceKind};
#[cfg(feature = "libav")]
use crate::libav::Encoder as FileEncoder;
#[cfg(test)]
use crate::picture::{ColorMatrix, RgbImage, Yuv420Image};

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
/// small CPU that decides whether the whole pipeline keeps up with 30 FPS. x264 runs
/// on one thread (`libav::ENCODE_THREADS`, and `-threads 1` for the program): only the
/// CPU time matters when inference keeps both cores busy.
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
    encoder: FileEncoder,
    planes: DrawnPlanes,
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
        let planes = DrawnPlanes::for_frame(frame);
        let encoder =
            FileEncoder::create(&path, planes.even_size(), fps, &self.preset, planes.matrix()).map_err(|reason| {
                Error::Output {
                    path: path.clone(),
                    reason: format!("ffmpeg could not encode the video: {reason}"),
                }
            })?;
        Ok(Encoding {
            source: frame.source.clone(),
            path,
            encoder,
            planes,
        })
    }

    fn close_current(&mut self) -> Result<()> {
        let Some(enc) = self.current.take() else {
            return Ok(());
        };
        enc.encoder.finish().map_err(|reason| Error::Output {
            path: enc.path.clone(),
            reason: format!("ffmpeg could not finish the video: {reason}"),
        })?;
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
        let bytes = enc.planes.draw(frame, result);
        if let Err(reason) = enc.encoder.write(bytes) {
            let path = enc.path.clone();
            self.current = None;
            return Err(Error::Output {
                path,
                reason: format!("ffmpeg could not encode the video: {reason}"),
            });
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.close_current()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(image: crate::picture::Picture, index: u64) -> Frame {
        Frame {
            image,
            source: "in.mp4".into(),
            index,
            ts_ms: index as f64 * 40.0,
            kind: SourceKind::Video { fps: 25.0 },
        }
    }

    fn probe(path: &Path) -> String {
        let out = std::process::Command::new("ffprobe")
            .args(["-v", "error", "-count_frames", "-show_entries"])
            .args([
                "stream=codec_name,width,height,nb_read_frames,avg_frame_rate,color_space",
                "-of",
                "csv=p=0",
            ])
            .arg(path)
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }

    #[test]
    fn writes_yuv_and_rgb_frames_of_odd_size_as_an_even_h264_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.mp4");
        let mut video = VideoEncoder::to_file(&path);
        for i in 0..3 {
            let yuv = Yuv420Image::from_pixel(65, 49, [200, 40, 40], ColorMatrix::Bt709);
            video.write(&frame(yuv.into(), i), &FrameResult::default()).unwrap();
        }
        // An RGB frame of the same size goes into the same file.
        video
            .write(&frame(RgbImage::new(65, 49).into(), 3), &FrameResult::default())
            .unwrap();
        video.finish().unwrap();
        assert_eq!(video.written, vec![path.clone()]);
        assert_eq!(probe(&path), "h264,64,48,bt709,25/1,4");
    }

    #[test]
    fn a_file_that_cannot_be_made_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.notacontainer");
        let mut video = VideoEncoder::to_file(&path);
        let yuv = Yuv420Image::from_pixel(64, 48, [0, 0, 0], ColorMatrix::Bt601);
        // In this process it fails at once; through the program, when ffmpeg gives up.
        let err = match video.write(&frame(yuv.into(), 0), &FrameResult::default()) {
            Err(e) => e,
            Ok(()) => video.finish().unwrap_err(),
        };
        assert!(err.to_string().contains("out.notacontainer"), "{err}");
        assert!(video.written.is_empty());
    }
}
