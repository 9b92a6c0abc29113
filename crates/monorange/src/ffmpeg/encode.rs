//! Packed 4:2:0 frames written to the ffmpeg program on a pipe, which encodes them to
//! H.264 with x264: the same interface and settings as [`crate::libav::Encoder`].

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Stdio};

use crate::picture::{ColorMatrix, Yuv420Image};

/// One ffmpeg process writing one file.
pub struct Encoder {
    path: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
    frame_bytes: usize,
}

impl Encoder {
    /// Starts ffmpeg writing `path` from `width` x `height` frames (both even) at
    /// `fps`, encoded with x264 `preset`, tagged with `matrix`.
    pub fn create(
        path: &Path,
        (width, height): (u32, u32),
        fps: f64,
        preset: &str,
        matrix: ColorMatrix,
    ) -> Result<Encoder, String> {
        Yuv420Image::require_even_size(width, height)?;
        let mut child = super::command("ffmpeg")
            .args(["-nostdin", "-hide_banner", "-v", "error", "-y"])
            .args([
                "-f",
                "rawvideo",
                "-pix_fmt",
                "yuv420p",
                "-s",
                &format!("{width}x{height}"),
            ])
            .args(["-r", &format!("{fps}"), "-i", "-"])
            // One x264 thread, as in this process (the `ENCODE_THREADS` of
            // `libav/encode.rs` says why).
            .args([
                "-c:v", "libx264", "-threads", "1", "-preset", preset, "-pix_fmt", "yuv420p",
            ])
            .args(["-colorspace", matrix.as_str()])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("ffmpeg did not start ({e}); {}", super::FFMPEG_HINT))?;
        let frame_bytes = Yuv420Image::byte_len(width, height);
        let stdin = child.stdin.take();
        if let Some(pipe) = &stdin {
            super::widen_pipe(pipe, frame_bytes);
        }
        Ok(Encoder {
            path: path.to_path_buf(),
            child,
            stdin,
            frame_bytes,
        })
    }

    /// Hands one frame to ffmpeg: `planes` packed as [`Yuv420Image::as_raw`] lays
    /// them out.
    pub fn write(&mut self, planes: &[u8]) -> Result<(), String> {
        if planes.len() != self.frame_bytes {
            return Err(format!("a frame of {} bytes, not {}", planes.len(), self.frame_bytes));
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err("ffmpeg has stopped".into());
        };
        if let Err(e) = stdin.write_all(planes) {
            // ffmpeg died; its own message says why.
            self.stdin = None;
            return Err(self.said().unwrap_or_else(|| e.to_string()));
        }
        Ok(())
    }

    /// Closes the pipe and waits for ffmpeg to finish the file.
    pub fn finish(mut self) -> Result<(), String> {
        self.stdin = None;
        match self.said() {
            Some(why) => Err(why),
            None => Ok(()),
        }
    }

    /// Waits for ffmpeg; what it said, when it failed, without the file's name (the
    /// error names it once).
    fn said(&mut self) -> Option<String> {
        super::failure(&mut self.child, &self.path, "the file")
    }
}

impl Drop for Encoder {
    fn drop(&mut self) {
        self.stdin = None;
        let _ = self.child.wait();
    }
}
