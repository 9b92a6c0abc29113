//! A video file's first video stream decoded to packed 4:2:0 planes, one frame at a
//! time, on the calling thread.

use std::path::Path;

use ff::util::error::EAGAIN;
use ffmpeg_next as ff;

use crate::picture::Yuv420Image;

/// H.264 decodes on one thread in less CPU time than on several (frame threads cost
/// a frame of latency each and wait on each other), and the pipeline already keeps
/// both cores busy: one thread decodes 720p at well over 200 frames a second.
const DECODE_THREADS: usize = 1;

/// The decoder of one file.
pub struct Decoder {
    input: ff::format::context::Input,
    decoder: ff::decoder::Video,
    stream: usize,
    frame: ff::frame::Video,
    width: u32,
    height: u32,
    /// The demuxer has no more packets and the decoder was told so.
    draining: bool,
    /// What went wrong so far, in order; decoding goes on past each.
    problems: Vec<String>,
    /// Frames the decoder marked as damaged (concealed).
    damaged: u64,
    /// Packets of the video stream read so far.
    packets: u64,
    /// The video packets an MP4 or MOV file's index lists, when it lists them.
    listed: Option<u64>,
}

impl Decoder {
    /// Opens `path`. `Ok(None)` when its video is not planar 8-bit 4:2:0 in limited
    /// range: such a stream needs a conversion, which the ffmpeg program does.
    pub fn open(path: &Path) -> Result<Option<Decoder>, String> {
        super::init()?;
        let input = ff::format::input(path).map_err(|e| e.to_string())?;
        let stream = input
            .streams()
            .best(ff::media::Type::Video)
            .ok_or_else(|| "no video stream".to_string())?;
        let index = stream.index();
        // An MP4's sample table counts every video packet, those an edit list trims
        // included; a file cut exactly between two of them reaches a clean end early.
        let indexed = input.format().name().split(',').any(|n| n == "mov" || n == "mp4");
        let listed = (indexed && stream.frames() > 0).then(|| stream.frames() as u64);
        let mut context =
            ff::codec::context::Context::from_parameters(stream.parameters()).map_err(|e| e.to_string())?;
        context.set_threading(ff::threading::Config {
            kind: ff::threading::Type::Frame,
            count: DECODE_THREADS,
            ..Default::default()
        });
        let decoder = context.decoder().video().map_err(|e| e.to_string())?;
        let full_range = decoder.color_range() == ff::color::Range::JPEG;
        if decoder.format() != ff::format::Pixel::YUV420P || full_range {
            return Ok(None);
        }
        let (width, height) = (decoder.width(), decoder.height());
        if width == 0 || height == 0 {
            return Ok(None);
        }
        Ok(Some(Decoder {
            input,
            decoder,
            stream: index,
            frame: ff::frame::Video::empty(),
            width,
            height,
            draining: false,
            problems: Vec::new(),
            damaged: 0,
            packets: 0,
            listed,
        }))
    }

    /// Frame width and height, pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// What went wrong so far: the decoder's and demuxer's errors, in order.
    pub fn problems(&self) -> &[String] {
        &self.problems
    }

    /// Frames the decoder concealed damage in.
    pub fn damaged_frames(&self) -> u64 {
        self.damaged
    }

    /// Decodes the next frame into `out` ([`Yuv420Image::byte_len`] bytes, the planes
    /// packed). `false` at the end of the stream. A frame of another size or format
    /// than the stream's first is skipped and counted as a problem.
    pub fn next_into(&mut self, out: &mut [u8]) -> bool {
        loop {
            match self.decoder.receive_frame(&mut self.frame) {
                Ok(()) => {
                    if self.frame.is_corrupt() {
                        self.damaged += 1;
                    }
                    match self.copy_frame(out) {
                        Ok(()) => return true,
                        Err(why) => self.problems.push(why),
                    }
                    continue;
                }
                Err(ff::Error::Eof) => return false,
                Err(ff::Error::Other { errno }) if errno == EAGAIN => {
                    if self.draining {
                        return false;
                    }
                }
                Err(e) => {
                    self.problems.push(format!("decoding: {e}"));
                    if self.draining {
                        return false;
                    }
                    continue;
                }
            }
            self.feed();
        }
    }

    /// Reads packets up to the next one of the video stream and sends it; at the end,
    /// or at a read error, tells the decoder to drain.
    fn feed(&mut self) {
        loop {
            // A fresh packet per read, released when it goes out of scope: the demuxer
            // overwrites a packet without releasing the buffer it still holds.
            let mut packet = ff::Packet::empty();
            match packet.read(&mut self.input) {
                Ok(()) if packet.stream() != self.stream => continue,
                Ok(()) => {
                    self.packets += 1;
                    if let Err(e) = self.decoder.send_packet(&packet) {
                        self.problems.push(format!("decoding: {e}"));
                    }
                    return;
                }
                Err(ff::Error::Eof) => self.check_all_read(),
                Err(e) => self.problems.push(format!("reading: {e}")),
            }
            self.draining = true;
            let _ = self.decoder.send_eof();
            return;
        }
    }

    /// At a clean end of the file: whether it held every video packet its index lists.
    fn check_all_read(&mut self) {
        if let Some(listed) = self.listed.filter(|&listed| self.packets < listed) {
            self.problems.push(format!(
                "the file ends after {} of the {listed} video frames its index lists",
                self.packets
            ));
        }
    }

    fn copy_frame(&self, out: &mut [u8]) -> Result<(), String> {
        let f = &self.frame;
        if f.format() != ff::format::Pixel::YUV420P || (f.width(), f.height()) != (self.width, self.height) {
            return Err(format!(
                "a frame of {}x{} {:?} in a {}x{} YUV420P video was skipped",
                f.width(),
                f.height(),
                f.format(),
                self.width,
                self.height
            ));
        }
        if out.len() != Yuv420Image::byte_len(self.width, self.height) {
            return Err("frame buffer size mismatch".into());
        }
        let mut rest = out;
        for (plane, (w, h)) in Yuv420Image::plane_dims(self.width, self.height).into_iter().enumerate() {
            let (dst, tail) = rest.split_at_mut(w * h);
            let (src, stride) = (f.data(plane), f.stride(plane));
            for (row, dst_row) in dst.chunks_exact_mut(w).enumerate() {
                let start = row * stride;
                let src_row = src
                    .get(start..start + w)
                    .ok_or_else(|| format!("plane {plane} of a frame is short"))?;
                dst_row.copy_from_slice(src_row);
            }
            rest = tail;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> std::path::PathBuf {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/udacity")).join(name)
    }

    /// Every frame the ffmpeg program decodes `path` to, as packed planes.
    fn program_frames(path: &Path) -> Vec<u8> {
        let out = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-i"])
            .arg(path)
            .args([
                "-map",
                "0:v:0",
                "-fps_mode",
                "passthrough",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "yuv420p",
                "-",
            ])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    }

    #[test]
    fn frames_decoded_in_process_are_the_programs_frames() {
        // A video with sound: its audio packets are read past, not decoded.
        for name in ["test_video.mp4", "solidWhiteRight.mp4"] {
            let path = fixture(name);
            let mut decoder = Decoder::open(&path).unwrap().expect("8-bit 4:2:0");
            let (w, h) = decoder.size();
            let mut ours = Vec::new();
            let mut frame = vec![0u8; Yuv420Image::byte_len(w, h)];
            while decoder.next_into(&mut frame) {
                ours.extend_from_slice(&frame);
            }
            let theirs = program_frames(&path);
            assert_eq!(ours.len(), theirs.len(), "{name}: frame count");
            assert!(ours == theirs, "{name}: frames differ");
            assert!(decoder.problems().is_empty(), "{name}: {:?}", decoder.problems());
            assert_eq!(decoder.damaged_frames(), 0);
        }
    }

    #[test]
    fn a_cut_file_yields_its_whole_frames_then_says_what_went_wrong() {
        let bytes = std::fs::read(fixture("test_video.mp4")).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cut = dir.path().join("cut.mp4");
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let mut decoder = Decoder::open(&cut).unwrap().unwrap();
        let mut frame = vec![0u8; Yuv420Image::byte_len(1280, 720)];
        let mut frames = 0;
        while decoder.next_into(&mut frame) {
            frames += 1;
        }
        assert!((10..38).contains(&frames), "{frames} frames");
        assert!(!decoder.problems().is_empty(), "the cut went unnoticed");
        assert!(!decoder.next_into(&mut frame), "the end stays the end");
    }

    #[test]
    fn a_file_cut_between_two_frames_is_reported_and_a_trimmed_one_is_not() {
        // Where each video packet starts in the file, as ffprobe reads the index.
        let path = fixture("test_video.mp4");
        let out = std::process::Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-select_streams",
                "v:0",
                "-show_entries",
                "packet=pos",
                "-of",
                "csv=p=0",
            ])
            .arg(&path)
            .output()
            .unwrap();
        let starts: Vec<usize> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| l.trim().parse().unwrap())
            .collect();
        assert_eq!(starts.len(), 38);
        let bytes = std::fs::read(&path).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cut = dir.path().join("cut.mp4");
        // Cut exactly where frame 20's data starts: the demuxer meets a clean end.
        std::fs::write(&cut, &bytes[..starts[20]]).unwrap();
        let decode_all = |path: &Path| {
            let mut decoder = Decoder::open(path).unwrap().unwrap();
            let mut frame = vec![0u8; Yuv420Image::byte_len(1280, 720)];
            let mut frames = 0;
            while decoder.next_into(&mut frame) {
                frames += 1;
            }
            (frames, decoder.problems().to_vec())
        };
        let (frames, problems) = decode_all(&cut);
        assert_eq!(frames, 20);
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert!(problems[0].contains("20 of the 38"), "{}", problems[0]);
        // A copy trimmed by an edit list decodes fewer frames than it holds, and is whole.
        let trimmed = dir.path().join("trimmed.mp4");
        let made = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-ss", "0.5", "-i"])
            .arg(&path)
            .args(["-c", "copy"])
            .arg(&trimmed)
            .status()
            .unwrap();
        assert!(made.success());
        let (frames, problems) = decode_all(&trimmed);
        assert!(frames < 38, "{frames} frames: the edit list trims the start");
        assert!(problems.is_empty(), "{problems:?}");
    }

    #[test]
    fn what_is_not_a_video_is_an_error_and_full_range_is_left_to_the_program() {
        let dir = tempfile::tempdir().unwrap();
        let text = dir.path().join("notes.mp4");
        std::fs::write(&text, "not a video").unwrap();
        assert!(Decoder::open(&text).is_err());
        let jpeg_range = dir.path().join("full.mp4");
        let made = std::process::Command::new("ffmpeg")
            .args([
                "-v",
                "error",
                "-f",
                "lavfi",
                "-i",
                "testsrc=size=64x48:rate=5",
                "-frames:v",
                "3",
            ])
            .args(["-pix_fmt", "yuvj420p", "-c:v", "libx264"])
            .arg(&jpeg_range)
            .status()
            .unwrap();
        assert!(made.success());
        assert!(Decoder::open(&jpeg_range).unwrap().is_none());
    }
}
