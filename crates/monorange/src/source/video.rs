//! Video files and V4L2 cameras, decoded to planar YUV 4:2:0 by default (half the
//! bytes of RGB, and no conversion), or to RGB. A file whose video is already 8-bit
//! 4:2:0 is decoded by ffmpeg's libraries in this process ([`crate::libav`]); cameras,
//! RGB and other pixel formats by the ffmpeg command-line tool into raw frames on a
//! pipe. ffmpeg conceals or drops damaged frames itself; what it reports is collected
//! and returned as one error after the last good frame, so a damaged file still
//! yields every frame that could be decoded.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use super::{Frame, FrameSource, RgbImage, SourceKind};
use crate::error::{Error, Result};
use crate::ffmpeg::{self, FFMPEG_HINT};
#[cfg(feature = "libav")]
use crate::libav;
use crate::picture::{ColorMatrix, Picture, PixelFormat, Pixels, Yuv420Image};

/// Stream facts from ffprobe.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Frame count from the container, when it states one.
    pub frames: Option<u64>,
    /// The colour matrix of its YUV (BT.601 when it states none).
    pub matrix: ColorMatrix,
}

/// Reads width, height, frame rate and frame count of the first video stream.
pub fn probe_video(path: &Path) -> Result<VideoInfo> {
    let out = ffmpeg::command("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
        .arg("stream=width,height,avg_frame_rate,r_frame_rate,nb_frames,color_space")
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| Error::MissingAsset {
            what: format!("ffprobe ({e})"),
            hint: FFMPEG_HINT.into(),
        })?;
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name).and_then(|r| r.strip_prefix('=')))
            .map(str::trim)
    };
    let dim = |name: &str| field(name).and_then(|v| v.parse::<u32>().ok()).filter(|&v| v > 0);
    let (Some(width), Some(height)) = (dim("width"), dim("height")) else {
        let why = String::from_utf8_lossy(&out.stderr);
        let why = why.lines().last().unwrap_or("no video stream");
        return Err(Error::Video {
            path: path.to_path_buf(),
            reason: format!("not an image or a video that ffmpeg can read ({why})"),
        });
    };
    let fps = field("avg_frame_rate")
        .and_then(parse_rate)
        .or_else(|| field("r_frame_rate").and_then(parse_rate))
        .unwrap_or(30.0);
    let frames = field("nb_frames").and_then(|v| v.parse::<u64>().ok());
    Ok(VideoInfo {
        width,
        height,
        fps,
        frames,
        matrix: ColorMatrix::from_tag(field("color_space").unwrap_or_default()),
    })
}

/// "30000/1001" -> 29.97; None for "0/0" or junk.
fn parse_rate(text: &str) -> Option<f64> {
    let (num, den) = text.split_once('/').unwrap_or((text, "1"));
    let (num, den) = (num.parse::<f64>().ok()?, den.parse::<f64>().ok()?);
    (num > 0.0 && den > 0.0).then_some(num / den)
}

/// ffmpeg's error lines kept at most: a camera that runs for days and complains now
/// and then keeps the latest, not all of them.
const MAX_STDERR_LINES: usize = 64;

/// Keeps `line`, dropping the oldest past [`MAX_STDERR_LINES`].
fn keep_line(lines: &mut Vec<String>, line: String) {
    if lines.len() >= MAX_STDERR_LINES {
        lines.remove(0);
    }
    lines.push(line);
}

/// Frames of one video or camera, in decode order.
pub struct VideoSource {
    path: PathBuf,
    info: VideoInfo,
    child: Option<Child>,
    stdout: Option<ChildStdout>,
    stderr_lines: Arc<Mutex<Vec<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
    next_index: u64,
    finished: bool,
    /// A camera: frames come whether or not they are read.
    live: bool,
    /// What ffmpeg decodes to.
    format: PixelFormat,
    /// Pixel buffers handed back by the consumer, reused for the next frames.
    free_buffers: Vec<Vec<u8>>,
    /// The decoder in this process, when it decodes this video (no ffmpeg program).
    #[cfg(feature = "libav")]
    in_process: Option<Box<libav::Decoder>>,
}

/// Who decodes a video file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decoding {
    /// ffmpeg's libraries in this process where they can hand over the frames as
    /// they are (8-bit 4:2:0 to YUV), the ffmpeg program otherwise.
    Best,
    /// The ffmpeg program on a pipe, always.
    Program,
}

/// Buffers kept for reuse; more than the engine ever has in flight is waste.
const MAX_FREE_BUFFERS: usize = 8;

/// The ffmpeg program's decoding threads: one, as in this process (the `DECODE_THREADS`
/// of `libav/decode.rs` says why).
const DECODE_THREADS: &str = "1";

/// How ffmpeg converts the decoded planes to `format`. Its default YUV to RGB
/// conversion (table-driven, for speed) leaves RGB about a level dark and up to three
/// levels off; exact rounding with each chroma sample spread over its 2x2 pixels is
/// what [`Yuv420Image::to_rgb`] and the letterbox compute from planes, so a frame's
/// RGB is the same whichever format it was decoded to. YUV needs no conversion.
fn conversion_args(format: PixelFormat) -> &'static [&'static str] {
    match format {
        PixelFormat::Rgb24 => &["-sws_flags", "neighbor+accurate_rnd+full_chroma_int"],
        PixelFormat::Yuv420p => &[],
    }
}

impl VideoSource {
    /// Opens a video file, decoded to YUV.
    pub fn open(path: &Path) -> Result<VideoSource> {
        Self::open_as(path, PixelFormat::default())
    }

    /// Opens a video file, decoded to `format`.
    pub fn open_as(path: &Path, format: PixelFormat) -> Result<VideoSource> {
        Self::open_with(path, format, Decoding::Best)
    }

    /// Opens a video file, decoded to `format` by `decoding`.
    pub fn open_with(path: &Path, format: PixelFormat, decoding: Decoding) -> Result<VideoSource> {
        let info = probe_video(path)?;
        #[cfg(feature = "libav")]
        if decoding == Decoding::Best && format == PixelFormat::Yuv420p {
            // Where the libraries cannot take it, the program says what is wrong.
            if let Ok(Some(decoder)) = libav::Decoder::open(path) {
                if decoder.size() == (info.width, info.height) {
                    let mut source = Self::new(path, info, None, format);
                    source.in_process = Some(Box::new(decoder));
                    return Ok(source);
                }
            }
        }
        let _ = decoding;
        Self::spawn(path, info, &[], format)
    }

    /// Opens a V4L2 camera such as `/dev/video0`.
    pub fn open_camera(path: &Path) -> Result<VideoSource> {
        Self::open_camera_as(path, PixelFormat::default())
    }

    /// Opens a V4L2 camera, decoded to `format`.
    pub fn open_camera_as(path: &Path, format: PixelFormat) -> Result<VideoSource> {
        if !path.exists() {
            return Err(Error::NotFound {
                path: path.to_path_buf(),
            });
        }
        let info = probe_video(path)?;
        Self::spawn(path, info, &["-f", "v4l2"], format)
    }

    /// The video's size and rate.
    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    fn spawn(path: &Path, info: VideoInfo, input_args: &[&str], format: PixelFormat) -> Result<VideoSource> {
        let mut command = ffmpeg::command("ffmpeg");
        command
            .args(["-nostdin", "-hide_banner", "-v", "error"])
            .args(["-threads", DECODE_THREADS])
            .args(input_args)
            .arg("-i")
            .arg(path)
            .args(["-map", "0:v:0", "-fps_mode", "passthrough"])
            .args(conversion_args(format))
            .args(["-f", "rawvideo", "-pix_fmt", format.as_str(), "-"]);
        let mut child = spawn_piped(&mut command)?;
        let stdout = child.stdout.take();
        if let Some(pipe) = &stdout {
            ffmpeg::widen_pipe(pipe, format.frame_bytes(info.width, info.height));
        }
        let (stderr_lines, stderr_thread) = collect_stderr(&mut child);
        let mut source = Self::new(path, info, Some(child), format);
        source.stdout = stdout;
        source.stderr_lines = stderr_lines;
        source.stderr_thread = stderr_thread;
        source.live = input_args.contains(&"v4l2");
        Ok(source)
    }

    fn new(path: &Path, info: VideoInfo, child: Option<Child>, format: PixelFormat) -> VideoSource {
        VideoSource {
            path: path.to_path_buf(),
            info,
            child,
            stdout: None,
            stderr_lines: Arc::default(),
            stderr_thread: None,
            next_index: 0,
            finished: false,
            live: false,
            format,
            free_buffers: Vec::new(),
            #[cfg(feature = "libav")]
            in_process: None,
        }
    }

    /// Whether ffmpeg's libraries decode this video in this process.
    pub fn decodes_in_process(&self) -> bool {
        #[cfg(feature = "libav")]
        return self.in_process.is_some();
        #[cfg(not(feature = "libav"))]
        false
    }

    /// Waits for ffmpeg and turns what it reported into one error, if anything.
    fn finish(&mut self, partial_bytes: usize) -> Result<Option<Frame>> {
        self.finished = true;
        self.stdout = None;
        let status = self.child.take().map(|mut c| c.wait());
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        #[cfg_attr(not(feature = "libav"), allow(unused_mut))]
        let mut lines = self.stderr_lines.lock().map(|v| v.clone()).unwrap_or_default();
        #[cfg_attr(not(feature = "libav"), allow(unused_mut))]
        let mut failed = !matches!(status, Some(Ok(s)) if s.success());
        #[cfg(feature = "libav")]
        if let Some(decoder) = self.in_process.take() {
            lines.extend(decoder.problems().iter().cloned());
            let damaged = decoder.damaged_frames();
            if damaged > 0 {
                lines.push(format!("{damaged} frame(s) had damage concealed"));
            }
            failed = false;
        }
        if lines.is_empty() && !failed && partial_bytes == 0 {
            return Ok(None);
        }
        let mut reason = format!(
            "the video is damaged or truncated: ffmpeg decoded {} frame(s), concealing or dropping damaged ones",
            self.next_index
        );
        if partial_bytes > 0 {
            reason.push_str(", and the last frame was cut short");
        }
        if !lines.is_empty() {
            let first = lines.first().map(String::as_str).unwrap_or_default();
            reason.push_str(&format!("; ffmpeg reported {} problem(s), first: {first}", lines.len()));
        }
        if self.next_index == 0 {
            reason.push_str("; check that the file is a complete video");
        }
        Err(Error::Video {
            path: self.path.clone(),
            reason,
        })
    }
}

impl FrameSource for VideoSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.finished {
            return Ok(None);
        }
        let (w, h) = (self.info.width, self.info.height);
        let frame_bytes = self.format.frame_bytes(w, h);
        let mut buf = match self.free_buffers.pop() {
            Some(b) if b.len() == frame_bytes => b,
            _ => vec![0u8; frame_bytes],
        };
        let mut filled = 0;
        #[cfg(feature = "libav")]
        if let Some(decoder) = self.in_process.as_mut() {
            if decoder.next_into(&mut buf) {
                filled = frame_bytes;
            }
        }
        if let Some(stdout) = self.stdout.as_mut() {
            while filled < frame_bytes {
                match stdout.read(&mut buf[filled..]) {
                    Ok(0) => break,
                    Ok(n) => filled += n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(Error::io(&self.path, e)),
                }
            }
        }
        if filled < frame_bytes {
            return self.finish(filled);
        }
        let image = match self.format {
            PixelFormat::Yuv420p => Yuv420Image::from_raw(w, h, buf, self.info.matrix).map(Picture::from),
            PixelFormat::Rgb24 => RgbImage::from_raw(w, h, buf).map(Picture::from),
        }
        .ok_or_else(|| Error::Video {
            path: self.path.clone(),
            reason: "frame buffer size mismatch".into(),
        })?;
        let index = self.next_index;
        self.next_index += 1;
        Ok(Some(Frame {
            image,
            source: self.path.display().to_string(),
            index,
            ts_ms: index as f64 * 1000.0 / self.info.fps,
            kind: SourceKind::Video { fps: self.info.fps },
        }))
    }

    fn len_hint(&self) -> Option<u64> {
        self.info.frames.map(|n| n.saturating_sub(self.next_index))
    }

    fn is_live(&self) -> bool {
        self.live
    }

    fn recycle(&mut self, pixels: Pixels) {
        if self.free_buffers.len() < MAX_FREE_BUFFERS {
            self.free_buffers.push(match pixels {
                Pixels::Rgb(i) => i.into_raw(),
                Pixels::Yuv420(i) => i.into_raw(),
            });
        }
    }
}

impl Drop for VideoSource {
    fn drop(&mut self) {
        stop_child(&mut self.child);
    }
}

/// ffmpeg's error lines, the latest [`MAX_STDERR_LINES`] of them, read off its
/// stderr on a thread of their own (so that it never blocks on a full pipe).
pub(super) fn collect_stderr(child: &mut Child) -> (Arc<Mutex<Vec<String>>>, Option<JoinHandle<()>>) {
    let stderr_lines = Arc::new(Mutex::new(Vec::new()));
    let stderr_thread = child.stderr.take().map(|stderr| {
        let lines = Arc::clone(&stderr_lines);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(|l| l.ok()) {
                if let Ok(mut v) = lines.lock() {
                    keep_line(&mut v, line);
                }
            }
        })
    });
    (stderr_lines, stderr_thread)
}

/// ffmpeg started with its frames and its errors on pipes, or the error that says
/// how to install it.
pub(super) fn spawn_piped(command: &mut std::process::Command) -> Result<Child> {
    command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| Error::MissingAsset {
            what: format!("ffmpeg ({e})"),
            hint: FFMPEG_HINT.into(),
        })
}

/// Ends a child still running (a source dropped before its end).
pub(super) fn stop_child(child: &mut Option<Child>) {
    if let Some(mut child) = child.take() {
        let _ = child.kill();
        let _ = child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_life_keeps_only_the_latest_error_lines() {
        let mut lines = Vec::new();
        for i in 0..10_000 {
            keep_line(&mut lines, format!("error {i}"));
        }
        assert_eq!(lines.len(), MAX_STDERR_LINES);
        assert_eq!(lines.last().unwrap(), "error 9999");
    }

    /// Each case runs ffprobe and ffmpeg, so CI takes a few; `scripts/fuzz` sets
    /// PROPTEST_CASES for the long run.
    fn video_cases() -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(24)
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(video_cases()))]
        #[test]
        fn fuzz_video_headers_never_panic_or_hang_and_errors_name_the_file(
            bytes in crate::fuzz::bytes_like(&[include_bytes!("testdata/tiny.mp4")])
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("fuzz.mp4");
            std::fs::write(&path, &bytes).unwrap();
            match VideoSource::open(&path) {
                Err(e) => proptest::prop_assert!(e.to_string().contains("fuzz.mp4"), "{}", e),
                Ok(mut source) => {
                    for _ in 0..64 {
                        match source.next_frame() {
                            Ok(Some(f)) => proptest::prop_assert!(f.width() > 0),
                            Ok(None) => break,
                            Err(e) => proptest::prop_assert!(e.to_string().contains("fuzz.mp4"), "{}", e),
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn files_are_decoded_in_process_to_planes_and_by_the_program_otherwise() {
        let video = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/udacity/test_video.mp4"
        ));
        let frames = |mut source: VideoSource| {
            let mut all = Vec::new();
            while let Some(f) = source.next_frame().unwrap() {
                all.push(f.image.yuv().expect("planes").as_raw().to_vec());
            }
            all
        };
        let best = VideoSource::open(video).unwrap();
        assert_eq!(best.decodes_in_process(), cfg!(feature = "libav"));
        let program = VideoSource::open_with(video, PixelFormat::Yuv420p, Decoding::Program).unwrap();
        assert!(!program.decodes_in_process());
        let (a, b) = (frames(best), frames(program));
        assert_eq!(a.len(), 38);
        assert!(a == b, "the same frames either way");
        assert!(!VideoSource::open_as(video, PixelFormat::Rgb24)
            .unwrap()
            .decodes_in_process());
    }

    #[test]
    fn a_cut_file_gives_its_good_frames_then_one_error_naming_it() {
        let bytes = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/udacity/test_video.mp4"
        ))
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cut = dir.path().join("cut.mp4");
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let mut source = VideoSource::open(&cut).unwrap();
        let mut good = 0;
        let err = loop {
            match source.next_frame() {
                Ok(Some(_)) => good += 1,
                Ok(None) => panic!("the cut went unreported after {good} frames"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(good >= 10, "{good} frames");
        assert!(err.contains("cut.mp4") && err.contains("damaged or truncated"), "{err}");
        assert!(source.next_frame().unwrap().is_none());
    }

    #[test]
    fn parses_rates() {
        assert_eq!(parse_rate("25/1"), Some(25.0));
        assert!((parse_rate("30000/1001").unwrap() - 29.97).abs() < 0.01);
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("abc"), None);
    }

    #[test]
    fn a_frame_decoded_to_rgb_is_the_rgb_of_its_planes() {
        // 960x540, BT.601: ffmpeg's fast conversion left it about a level dark.
        let video = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/udacity/solidWhiteRight.mp4"
        ));
        let first = |format| {
            let mut source = VideoSource::open_as(video, format).unwrap();
            source.next_frame().unwrap().unwrap().image
        };
        let (decoded, planes) = (first(PixelFormat::Rgb24), first(PixelFormat::Yuv420p));
        let ours = planes.yuv().expect("decoded as planes").to_rgb();
        let theirs = decoded.rgb();
        assert_eq!(theirs.dimensions(), ours.dimensions());
        let (mut worst, mut sum) = (0i32, 0i64);
        for (a, b) in theirs.as_raw().iter().zip(ours.as_raw()) {
            let d = i32::from(*a) - i32::from(*b);
            worst = worst.max(d.abs());
            sum += i64::from(d);
        }
        let bias = sum as f64 / ours.as_raw().len() as f64;
        assert!(
            worst <= 1 && bias.abs() < 0.05,
            "largest difference {worst} levels, mean {bias:.3}"
        );
    }
}
