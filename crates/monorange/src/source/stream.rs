//! Network streams as live sources: RTSP, RTMP, HTTP(S) (MJPEG, MPEG-TS, HLS), UDP,
//! TCP and SRT, read by the ffmpeg program, which speaks them all. It hands over
//! YUV4MPEG (one connection: the frame size comes in its header, so nothing probes
//! the stream first, which a one-client server would refuse), after a short
//! analysis of the stream and with its own I/O timeout, so a server that goes silent ends the source
//! within the timeout rather than never.
//!
//! A URL's credentials (`rtsp://user:pass@host/...`) go to ffmpeg and nowhere else:
//! every name a stream is shown by (errors, the frame records, logs) is its
//! [`StreamUrl::redacted`] form.

use std::fmt;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, ChildStdout};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use super::{Frame, FrameSource, SourceKind};
use crate::error::{Error, Result};
use crate::ffmpeg;
use crate::picture::{ColorMatrix, Picture, PixelFormat, Pixels, Yuv420Image};

/// The URL schemes read as streams.
pub const SCHEMES: &[&str] = &["rtsp", "rtsps", "rtmp", "rtmps", "http", "https", "udp", "tcp", "srt"];

/// Where `user:password` comes from for a stream URL that has none in it, so that
/// it need not be written into a settings file or a command line.
pub const CREDENTIALS_ENV: &str = "MONORANGE_STREAM_CREDENTIALS";

/// A stream's address. Shown (`Display`, `Debug`) without its credentials.
#[derive(Clone, PartialEq, Eq)]
pub struct StreamUrl {
    url: String,
}

impl StreamUrl {
    /// `text` as a stream URL, when it is one of [`SCHEMES`] with somewhere to go.
    pub fn parse(text: &str) -> Option<StreamUrl> {
        let (scheme, rest) = text.split_once("://")?;
        let known = SCHEMES.contains(&scheme.to_ascii_lowercase().as_str());
        (known && !rest.is_empty()).then(|| StreamUrl { url: text.to_string() })
    }

    /// The scheme, lower case.
    pub fn scheme(&self) -> String {
        self.url.split("://").next().unwrap_or_default().to_ascii_lowercase()
    }

    /// The URL with any `user:password@` replaced by `***@`.
    pub fn redacted(&self) -> String {
        match self.userinfo_end() {
            Some((start, at)) => format!("{}***{}", &self.url[..start], &self.url[at..]),
            None => self.url.clone(),
        }
    }

    /// Byte offsets of the authority's start and of its last `@`, when it has one.
    fn userinfo_end(&self) -> Option<(usize, usize)> {
        let start = self.url.find("://")? + 3;
        let authority_end = self.url[start..]
            .find(['/', '?', '#'])
            .map_or(self.url.len(), |i| start + i);
        let at = self.url[start..authority_end].rfind('@')? + start;
        Some((start, at))
    }

    /// The URL ffmpeg is given: with `credentials` (`user:password`) put in when the
    /// URL has none of its own.
    fn with_credentials(&self, credentials: Option<&str>) -> String {
        match (self.userinfo_end(), credentials.filter(|c| !c.is_empty())) {
            (None, Some(c)) => {
                let start = self.url.find("://").map_or(0, |i| i + 3);
                format!("{}{c}@{}", &self.url[..start], &self.url[start..])
            }
            _ => self.url.clone(),
        }
    }
}

impl fmt::Display for StreamUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.redacted())
    }
}

impl fmt::Debug for StreamUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StreamUrl({})", self.redacted())
    }
}

/// How a stream is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamOptions {
    /// The first frame must come within this, and the stream may go silent for no
    /// longer.
    pub timeout: Duration,
    /// RTSP over UDP rather than TCP (which passes NAT and firewalls, and loses nothing).
    pub rtsp_udp: bool,
    /// Times in a row a lost stream is connected again (after 1 s, 2 s, 4 s ... up to
    /// 30 s) before it is given up; 0: never.
    pub reconnect: u32,
}

impl Default for StreamOptions {
    fn default() -> Self {
        StreamOptions {
            timeout: Duration::from_secs(10),
            rtsp_udp: false,
            reconnect: 0,
        }
    }
}

/// A stream connected again when it is lost, up to [`StreamOptions::reconnect`]
/// times in a row: each loss and each failed try is one error item (the caller
/// reports it and goes on), frames resume when the server is back, and frame
/// indices go on counting across the gaps.
pub struct Reconnecting {
    url: StreamUrl,
    options: StreamOptions,
    current: Option<StreamSource>,
    /// Tries in a row that found no stream.
    failures: u32,
    wait: Duration,
    /// Frames before the current connection.
    index_base: u64,
    /// When the stream was lost: the frames it would have sent meanwhile count in
    /// the frame numbers, so that `ts_ms` after its return keeps the wall clock's
    /// pace (tracking sees the time that passed, not a jump of its cars in no time).
    lost_at: Option<std::time::Instant>,
    given_up: bool,
}

impl Reconnecting {
    /// Connects now: a stream that is not there at the start is an error at once.
    pub fn open(url: &StreamUrl, options: &StreamOptions) -> Result<Reconnecting> {
        Ok(Reconnecting {
            url: url.clone(),
            options: *options,
            current: Some(StreamSource::open(url, options)?),
            failures: 0,
            wait: Duration::from_secs(1),
            index_base: 0,
            lost_at: None,
            given_up: false,
        })
    }

    fn lost(&mut self, e: Error) -> Result<Option<Frame>> {
        if let Some(source) = self.current.take() {
            self.index_base += source.next_index;
        }
        self.lost_at.get_or_insert_with(std::time::Instant::now);
        self.failures += 1;
        if self.failures > self.options.reconnect {
            self.given_up = true;
            return Err(e);
        }
        Err(Error::Video {
            path: PathBuf::from(self.url.redacted()),
            reason: format!(
                "{e}; connecting again in {} s (try {} of {})",
                self.wait.as_secs(),
                self.failures,
                self.options.reconnect
            ),
        })
    }
}

impl FrameSource for Reconnecting {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.given_up {
            return Ok(None);
        }
        let source = match self.current.as_mut() {
            Some(source) => source,
            None => {
                std::thread::sleep(self.wait);
                self.wait = (self.wait * 2).min(Duration::from_secs(30));
                match StreamSource::open(&self.url, &self.options) {
                    Ok(source) => self.current.insert(source),
                    Err(e) => return self.lost(e),
                }
            }
        };
        match source.next_frame() {
            Ok(Some(mut frame)) => {
                (self.failures, self.wait) = (0, Duration::from_secs(1));
                if let Some(lost_at) = self.lost_at.take() {
                    self.index_base += (lost_at.elapsed().as_secs_f64() * source.fps).round() as u64;
                }
                frame.index += self.index_base;
                frame.ts_ms = frame.index as f64 * 1000.0 / source.fps;
                Ok(Some(frame))
            }
            Ok(None) => Ok(None),
            Err(e) => self.lost(e),
        }
    }

    fn is_live(&self) -> bool {
        true
    }

    fn recycle(&mut self, pixels: Pixels) {
        if let Some(source) = self.current.as_mut() {
            source.recycle(pixels);
        }
    }
}

/// ffmpeg's input options for `url`: the transport, the I/O timeout in the option
/// each protocol reads, and no buffering ahead of the decoder.
fn input_args(url: &StreamUrl, options: &StreamOptions) -> Vec<String> {
    let micros = options.timeout.as_micros().max(1).to_string();
    let scheme = url.scheme();
    let mut args = Vec::new();
    if scheme.starts_with("rtsp") {
        let transport = if options.rtsp_udp { "udp" } else { "tcp" };
        args.extend(["-rtsp_transport".to_string(), transport.to_string()]);
    }
    // rtsp, udp and srt read `timeout` as an I/O timeout; the others take the generic
    // `rw_timeout` (for http, `timeout` would be something else).
    let timeout = if matches!(scheme.as_str(), "rtsp" | "rtsps" | "udp" | "srt") {
        "-timeout"
    } else {
        "-rw_timeout"
    };
    args.extend([timeout.to_string(), micros]);
    // A second of analysis rather than five: the first frame sooner. (`-fflags
    // nobuffer` and `-flags low_delay` lost every frame of an H.264 MPEG-TS stream.)
    args.extend(["-analyzeduration", "1000000"].map(String::from));
    args
}

/// A YUV4MPEG header's frame size and rate: `YUV4MPEG2 W1280 H720 F30:1 ...`.
fn parse_header(line: &str) -> Option<(u32, u32, f64)> {
    let mut fields = line.split_whitespace();
    if fields.next()? != "YUV4MPEG2" {
        return None;
    }
    let (mut w, mut h, mut fps) = (None, None, 30.0);
    for field in fields {
        let (tag, value) = field.split_at(1);
        match tag {
            "W" => w = value.parse().ok(),
            "H" => h = value.parse().ok(),
            "F" => {
                if let Some((n, d)) = value.split_once(':') {
                    if let (Ok(n), Ok(d)) = (n.parse::<f64>(), d.parse::<f64>()) {
                        if n > 0.0 && d > 0.0 {
                            fps = n / d;
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Some((w.filter(|&v| v > 0)?, h.filter(|&v| v > 0)?, fps))
}

/// A live network stream, frame by frame.
pub struct StreamSource {
    url: StreamUrl,
    child: Option<Child>,
    stdout: Option<BufReader<ChildStdout>>,
    stderr_lines: Arc<Mutex<Vec<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
    width: u32,
    height: u32,
    fps: f64,
    next_index: u64,
    finished: bool,
    free_buffers: Vec<Vec<u8>>,
}

impl StreamSource {
    /// Connects (credentials from [`CREDENTIALS_ENV`] when the URL has none) and
    /// waits for the stream's first header within the timeout.
    pub fn open(url: &StreamUrl, options: &StreamOptions) -> Result<StreamSource> {
        let credentials = std::env::var(CREDENTIALS_ENV).ok();
        let mut command = ffmpeg::command("ffmpeg");
        command
            .args(["-nostdin", "-hide_banner", "-v", "error", "-threads", "1"])
            .args(input_args(url, options))
            .arg("-i")
            .arg(url.with_credentials(credentials.as_deref()))
            .args(["-map", "0:v:0", "-fps_mode", "passthrough"])
            .args(["-f", "yuv4mpegpipe", "-pix_fmt", "yuv420p", "-"]);
        let mut child = super::video::spawn_piped(&mut command)?;
        let (stderr_lines, stderr_thread) = super::video::collect_stderr(&mut child);
        let mut source = StreamSource {
            url: url.clone(),
            child: None,
            stdout: None,
            stderr_lines,
            stderr_thread,
            width: 0,
            height: 0,
            fps: 30.0,
            next_index: 0,
            finished: false,
            free_buffers: Vec::new(),
        };
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(source.failed("ffmpeg gave no output"));
        };
        // The header is read on a thread of its own, so that a server that never
        // sends a frame is given up on at the timeout whatever ffmpeg does.
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut line = String::new();
            let read = reader.read_line(&mut line).map(|_| line);
            let _ = tx.send((reader, read));
        });
        let wait = options.timeout + Duration::from_secs(2);
        match rx.recv_timeout(wait) {
            Ok((reader, Ok(line))) if !line.is_empty() => {
                let Some((w, h, fps)) = parse_header(line.trim_end()) else {
                    let _ = child.kill();
                    return Err(source.failed("ffmpeg's output is not YUV4MPEG"));
                };
                (source.width, source.height, source.fps) = (w, h, fps);
                source.stdout = Some(reader);
                source.child = Some(child);
                Ok(source)
            }
            Ok(_) => {
                let _ = child.wait();
                Err(source.failed(&format!(
                    "no video came from it within {} s",
                    options.timeout.as_secs_f64()
                )))
            }
            Err(_) => {
                let _ = child.kill();
                let _ = child.wait();
                Err(source.failed(&format!(
                    "no frame within {} s (a silent or unreachable server)",
                    options.timeout.as_secs_f64()
                )))
            }
        }
    }

    /// The stream's size and rate, from its header.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The error for this stream: `what`, and the first of ffmpeg's own words.
    fn failed(&mut self, what: &str) -> Error {
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        let lines = self.stderr_lines.lock().map(|v| v.clone()).unwrap_or_default();
        let mut reason = what.to_string();
        if let Some(first) = lines.first() {
            reason.push_str(&format!("; ffmpeg: {}", self.scrub(first)));
        }
        Error::Video {
            path: PathBuf::from(self.url.redacted()),
            reason,
        }
    }

    /// ffmpeg's line with the URL (and so its credentials) in it replaced by the
    /// redacted form.
    fn scrub(&self, line: &str) -> String {
        let credentials = std::env::var(CREDENTIALS_ENV).ok();
        let mut line = line.replace(&self.url.with_credentials(credentials.as_deref()), &self.url.redacted());
        if let Some(c) = credentials.filter(|c| !c.is_empty()) {
            line = line.replace(&c, "***");
        }
        if let Some((start, at)) = self.url.userinfo_end() {
            line = line.replace(&self.url.url[start..at], "***");
        }
        line
    }

    fn end(&mut self) -> Result<Option<Frame>> {
        self.finished = true;
        self.stdout = None;
        // Ended, or gone wrong mid-frame: either way ffmpeg is done with.
        super::video::stop_child(&mut self.child);
        let frames = self.next_index;
        Err(self.failed(&format!("the stream ended or went silent after {frames} frame(s)")))
    }
}

impl FrameSource for StreamSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.finished {
            return Ok(None);
        }
        let Some(stdout) = self.stdout.as_mut() else {
            return self.end();
        };
        // Each frame: a `FRAME` line (it may carry parameters), then the planes.
        let mut marker = String::new();
        match stdout.read_line(&mut marker) {
            Ok(n) if n > 0 && marker.starts_with("FRAME") => {}
            _ => return self.end(),
        }
        let bytes = PixelFormat::Yuv420p.frame_bytes(self.width, self.height);
        let mut buf = match self.free_buffers.pop() {
            Some(b) if b.len() == bytes => b,
            _ => vec![0u8; bytes],
        };
        if stdout.read_exact(&mut buf).is_err() {
            return self.end();
        }
        let image = Yuv420Image::from_raw(self.width, self.height, buf, ColorMatrix::from_tag(""))
            .map(Picture::from)
            .ok_or_else(|| self.failed("frame buffer size mismatch"))?;
        let index = self.next_index;
        self.next_index += 1;
        Ok(Some(Frame {
            image,
            source: self.url.redacted(),
            index,
            // The stream's own clock, as a file's: its frames at its rate.
            ts_ms: index as f64 * 1000.0 / self.fps,
            kind: SourceKind::Video { fps: self.fps },
        }))
    }

    fn is_live(&self) -> bool {
        true
    }

    fn recycle(&mut self, pixels: Pixels) {
        if self.free_buffers.len() < 8 {
            if let Pixels::Yuv420(i) = pixels {
                self.free_buffers.push(i.into_raw());
            }
        }
    }
}

impl Drop for StreamSource {
    fn drop(&mut self) {
        super::video::stop_child(&mut self.child);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_urls_are_known_by_their_scheme_and_shown_without_credentials() {
        assert!(StreamUrl::parse("drive.mp4").is_none());
        assert!(StreamUrl::parse("file:///x.mp4").is_none());
        assert!(StreamUrl::parse("rtsp://").is_none());
        let url = StreamUrl::parse("rtsp://admin:p%40ss@192.168.1.9:554/live?x=@y").unwrap();
        assert_eq!(url.scheme(), "rtsp");
        assert_eq!(url.redacted(), "rtsp://***@192.168.1.9:554/live?x=@y");
        assert_eq!(url.to_string(), url.redacted());
        assert!(!format!("{url:?}").contains("p%40ss"));
        let plain = StreamUrl::parse("TCP://127.0.0.1:29000").unwrap();
        assert_eq!(plain.redacted(), "TCP://127.0.0.1:29000");
        assert_eq!(plain.scheme(), "tcp");
    }

    #[test]
    fn credentials_from_the_environment_go_in_only_where_the_url_has_none() {
        let bare = StreamUrl::parse("rtsp://cam.local/live").unwrap();
        assert_eq!(bare.with_credentials(Some("u:p")), "rtsp://u:p@cam.local/live");
        assert_eq!(bare.with_credentials(None), "rtsp://cam.local/live");
        let own = StreamUrl::parse("rtsp://a:b@cam.local/live").unwrap();
        assert_eq!(own.with_credentials(Some("u:p")), "rtsp://a:b@cam.local/live");
    }

    #[test]
    fn each_protocol_gets_its_timeout_option_and_rtsp_its_transport() {
        let o = StreamOptions {
            timeout: Duration::from_secs(3),
            ..StreamOptions::default()
        };
        let args = |u: &str| input_args(&StreamUrl::parse(u).unwrap(), &o).join(" ");
        assert!(args("rtsp://h/x").starts_with("-rtsp_transport tcp -timeout 3000000"));
        assert!(args("udp://127.0.0.1:5000").starts_with("-timeout 3000000"));
        assert!(args("tcp://127.0.0.1:5000").starts_with("-rw_timeout 3000000"));
        assert!(args("http://h/x.ts").starts_with("-rw_timeout 3000000"));
        let udp = StreamOptions { rtsp_udp: true, ..o };
        assert!(input_args(&StreamUrl::parse("rtsp://h/x").unwrap(), &udp)
            .join(" ")
            .contains("udp"));
    }

    #[test]
    fn yuv4mpeg_headers_give_the_size_and_rate() {
        assert_eq!(
            parse_header("YUV4MPEG2 W1280 H720 F30000:1001 Ip A1:1 C420jpeg"),
            Some((1280, 720, 30000.0 / 1001.0))
        );
        assert_eq!(parse_header("YUV4MPEG2 W640 H0 F25:1"), None);
        assert_eq!(parse_header("RIFF"), None);
    }
}
