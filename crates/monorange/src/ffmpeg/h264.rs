//! H.264 as access units (one frame's NAL units, Annex B), and clips made of them by
//! the ffmpeg program without a second encode: what an event clip is cut from.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Stdio};

/// One encoded frame: its NAL units, each after a start code (Annex B).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AccessUnit {
    /// The bytes, start codes included.
    pub data: Vec<u8>,
    /// A key frame (IDR): a stream may start here.
    pub key: bool,
}

/// The NAL unit types this module looks for.
#[cfg(any(test, not(feature = "libav")))]
const NAL_IDR: u8 = 5;
#[cfg(any(test, not(feature = "libav")))]
const NAL_AUD: u8 = 9;

/// The type of each NAL unit of `data`, in order.
#[cfg(any(test, not(feature = "libav")))]
fn nal_types(data: &[u8]) -> impl Iterator<Item = u8> + '_ {
    data.windows(4).filter(|w| w[..3] == [0, 0, 1]).map(|w| w[3] & 0x1f)
}

#[cfg(any(test, not(feature = "libav")))]
impl AccessUnit {
    /// `data` as one access unit, key when it holds an IDR slice.
    pub fn new(data: Vec<u8>) -> Self {
        let key = nal_types(&data).any(|t| t == NAL_IDR);
        AccessUnit { data, key }
    }
}

/// Splits an Annex B byte stream whose access units each begin with a delimiter
/// (x264's `aud=1`) into access units, as the bytes come.
#[cfg(any(test, not(feature = "libav")))]
#[derive(Debug, Default)]
pub struct AnnexBSplitter {
    buf: Vec<u8>,
    /// Where the current access unit starts in `buf`, once its delimiter was seen.
    unit_start: Option<usize>,
    /// Bytes of `buf` already searched for start codes.
    scanned: usize,
}

#[cfg(any(test, not(feature = "libav")))]
impl AnnexBSplitter {
    /// Takes more of the stream; the access units it completed come back.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<AccessUnit> {
        self.buf.extend_from_slice(bytes);
        let mut done = Vec::new();
        let mut i = self.scanned.saturating_sub(3);
        while i + 3 < self.buf.len() {
            if self.buf[i..i + 3] == [0, 0, 1] && self.buf[i + 3] & 0x1f == NAL_AUD {
                // A four-byte start code's leading zero belongs to this unit.
                let begin = if i > 0 && self.buf[i - 1] == 0 { i - 1 } else { i };
                if let Some(start) = self.unit_start.filter(|&s| s < begin) {
                    done.push(AccessUnit::new(self.buf[start..begin].to_vec()));
                }
                self.unit_start = Some(begin);
                i += 4;
            } else {
                i += 1;
            }
        }
        self.scanned = self.buf.len();
        // What was handed out is dropped; nothing before the first delimiter is
        // a frame.
        let keep_from = self.unit_start.unwrap_or(self.buf.len().saturating_sub(4));
        self.buf.drain(..keep_from);
        self.scanned -= keep_from;
        self.unit_start = self.unit_start.map(|_| 0);
        done
    }

    /// The last access unit, at the stream's end.
    pub fn finish(self) -> Option<AccessUnit> {
        let start = self.unit_start?;
        (self.buf.len() > start).then(|| AccessUnit::new(self.buf[start..].to_vec()))
    }
}

/// H.264 from the ffmpeg program on a pipe: the same interface and settings as
/// [`crate::libav::PacketEncoder`], the access units read back by a thread.
#[cfg(not(feature = "libav"))]
pub struct PacketEncoder {
    child: Child,
    stdin: Option<ChildStdin>,
    units: std::sync::mpsc::Receiver<AccessUnit>,
    reader: Option<std::thread::JoinHandle<()>>,
    frame_bytes: usize,
}

#[cfg(not(feature = "libav"))]
impl PacketEncoder {
    /// ffmpeg encoding `width` x `height` frames (both even) at `fps` with x264
    /// `preset`, tagged with `matrix`, a key frame every `gop` frames.
    pub fn create(
        (width, height): (u32, u32),
        fps: f64,
        preset: &str,
        matrix: crate::picture::ColorMatrix,
        gop: u32,
    ) -> Result<Self, String> {
        crate::picture::Yuv420Image::require_even_size(width, height)?;
        let mut child = super::command("ffmpeg")
            .args(["-nostdin", "-hide_banner", "-v", "error"])
            .args(["-f", "rawvideo", "-pix_fmt", "yuv420p"])
            .args(["-s", &format!("{width}x{height}"), "-r", &format!("{fps}"), "-i", "-"])
            .args([
                "-c:v", "libx264", "-threads", "1", "-preset", preset, "-pix_fmt", "yuv420p",
            ])
            .args(["-g", &gop.max(1).to_string(), "-bf", "0", "-x264-params", "aud=1"])
            .args(["-colorspace", matrix.as_str(), "-f", "h264", "-"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("ffmpeg did not start ({e}); {}", super::FFMPEG_HINT))?;
        let frame_bytes = crate::picture::Yuv420Image::byte_len(width, height);
        let stdin = child.stdin.take();
        if let Some(pipe) = &stdin {
            super::widen_pipe(pipe, frame_bytes);
        }
        let mut stdout = child.stdout.take().ok_or("ffmpeg gave no output pipe")?;
        let (tx, units) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            use std::io::Read;
            let mut splitter = AnnexBSplitter::default();
            let mut chunk = vec![0u8; 1 << 16];
            while let Ok(n) = stdout.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                for unit in splitter.push(&chunk[..n]) {
                    let _ = tx.send(unit);
                }
            }
            if let Some(unit) = splitter.finish() {
                let _ = tx.send(unit);
            }
        });
        Ok(PacketEncoder {
            child,
            stdin,
            units,
            reader: Some(reader),
            frame_bytes,
        })
    }

    /// Hands one frame to ffmpeg; the access units that came back so far.
    pub fn write(&mut self, planes: &[u8]) -> Result<Vec<AccessUnit>, String> {
        if planes.len() != self.frame_bytes {
            return Err(format!("a frame of {} bytes, not {}", planes.len(), self.frame_bytes));
        }
        let stdin = self.stdin.as_mut().ok_or("ffmpeg has stopped")?;
        stdin.write_all(planes).map_err(|e| {
            self.stdin = None;
            format!("ffmpeg stopped encoding ({e})")
        })?;
        Ok(self.units.try_iter().collect())
    }

    /// Closes the pipe: every access unit still to come.
    pub fn finish(mut self) -> Result<Vec<AccessUnit>, String> {
        self.stdin = None;
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
        let units = self.units.try_iter().collect();
        match self.child.wait() {
            Ok(status) if status.success() => Ok(units),
            Ok(status) => Err(format!("ffmpeg failed ({status})")),
            Err(e) => Err(e.to_string()),
        }
    }
}

#[cfg(not(feature = "libav"))]
impl Drop for PacketEncoder {
    fn drop(&mut self) {
        self.stdin = None;
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An MP4 file written by the ffmpeg program from access units, copied as they are.
/// It is written as `NAME.part` and takes its name only when complete, so that a
/// clip that is there is whole.
pub struct ClipWriter {
    path: PathBuf,
    part: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
}

impl ClipWriter {
    /// Starts ffmpeg writing `path` from a stream at `fps` that starts with a key frame.
    pub fn create(path: &Path, fps: f64) -> Result<Self, String> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let mut child = super::command("ffmpeg")
            .args(["-nostdin", "-hide_banner", "-v", "error", "-y"])
            .args(["-f", "h264", "-framerate", &format!("{fps}"), "-i", "-"])
            .args(["-c", "copy", "-f", "mp4", "-movflags", "+faststart"])
            .arg(&part)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("ffmpeg did not start ({e}); {}", super::FFMPEG_HINT))?;
        let stdin = child.stdin.take();
        Ok(ClipWriter {
            path: path.to_path_buf(),
            part,
            child,
            stdin,
        })
    }

    /// Appends one access unit.
    pub fn write(&mut self, unit: &AccessUnit) -> Result<(), String> {
        let stdin = self.stdin.as_mut().ok_or("ffmpeg has stopped")?;
        if let Err(e) = stdin.write_all(&unit.data) {
            self.stdin = None;
            return Err(self.said().unwrap_or_else(|| e.to_string()));
        }
        Ok(())
    }

    /// Ends the stream, waits for ffmpeg, and gives the file its name.
    pub fn finish(mut self) -> Result<PathBuf, String> {
        self.stdin = None;
        if let Some(why) = self.said() {
            let _ = std::fs::remove_file(&self.part);
            return Err(why);
        }
        std::fs::rename(&self.part, &self.path).map_err(|e| format!("naming the clip: {e}"))?;
        Ok(self.path.clone())
    }

    /// Waits for ffmpeg; what it said, when it failed, on one line.
    fn said(&mut self) -> Option<String> {
        super::failure(&mut self.child, &self.part, "the clip")
    }
}

impl Drop for ClipWriter {
    fn drop(&mut self) {
        if self.stdin.take().is_some() {
            // Dropped unfinished (the run stopped): the part file goes.
            let _ = self.child.kill();
            let _ = self.child.wait();
            let _ = std::fs::remove_file(&self.part);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An AUD, then NAL units of the given types with a byte of payload each.
    fn unit(types: &[u8]) -> Vec<u8> {
        let mut v = vec![0, 0, 0, 1, NAL_AUD, 0xf0];
        for t in types {
            v.extend_from_slice(&[0, 0, 1, 0x60 | t, 0xaa]);
        }
        v
    }

    #[test]
    fn a_stream_split_anywhere_gives_the_same_access_units() {
        let units = [unit(&[7, 8, 5]), unit(&[1]), unit(&[1]), unit(&[7, 8, 5]), unit(&[1])];
        let stream: Vec<u8> = units.concat();
        for chunk in [1, 2, 3, 5, 7, 64] {
            let mut split = AnnexBSplitter::default();
            let mut got: Vec<AccessUnit> = stream.chunks(chunk).flat_map(|c| split.push(c)).collect();
            got.extend(split.finish());
            let data: Vec<&[u8]> = got.iter().map(|u| u.data.as_slice()).collect();
            let want: Vec<&[u8]> = units.iter().map(Vec::as_slice).collect();
            assert_eq!(data, want, "chunks of {chunk}");
            let keys: Vec<bool> = got.iter().map(|u| u.key).collect();
            assert_eq!(keys, [true, false, false, true, false]);
        }
    }

    #[test]
    fn the_bytes_before_the_first_delimiter_are_no_frame() {
        let mut split = AnnexBSplitter::default();
        let mut stream = vec![0, 0, 1, 0x66, 1, 2, 3];
        stream.extend(unit(&[5]));
        assert!(split.push(&stream).is_empty());
        assert_eq!(split.finish().unwrap().data, unit(&[5]));
        assert!(AnnexBSplitter::default().finish().is_none());
    }
}
