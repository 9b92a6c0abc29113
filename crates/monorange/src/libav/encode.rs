//! Packed 4:2:0 frames encoded to H.264 by x264 and written to a file whose container
//! its name says (`.mp4`, `.mkv`, ...), with the same settings the ffmpeg program
//! gives x264 by default (CRF 23, the preset asked for), on one thread (see
//! [`ENCODE_THREADS`]).

use std::path::Path;

use ff::util::error::EAGAIN;
use ffmpeg_next as ff;

use crate::ffmpeg::AccessUnit;
use crate::picture::{ColorMatrix, Yuv420Image};

/// x264's threads. Its own choice on two cores is three frame threads; one runs the
/// default pipeline faster at the same file size, because the pipeline already keeps
/// both cores busy and the sink has a thread of its own, and it holds fewer frames.
pub const ENCODE_THREADS: usize = 1;

/// x264 opened for 4:2:0 frames of one size, one tick a frame.
struct X264 {
    encoder: ff::encoder::Video,
    frame: ff::frame::Video,
    packet: ff::Packet,
    /// One tick a frame.
    time_base: ff::Rational,
    next_pts: i64,
    width: u32,
    height: u32,
}

/// How x264 is opened.
struct X264Options<'a> {
    fps: f64,
    preset: &'a str,
    matrix: ColorMatrix,
    /// The stream headers once, for the container (MP4), instead of before every
    /// key frame.
    global_header: bool,
    /// Frames between key frames, and no B-frames (each packet one frame, in
    /// order); `None`: x264's own choice.
    gop: Option<u32>,
}

impl X264 {
    fn open((width, height): (u32, u32), o: &X264Options) -> Result<(X264, ff::Codec), String> {
        super::init()?;
        Yuv420Image::require_even_size(width, height)?;
        let codec = ff::encoder::find_by_name("libx264")
            .ok_or_else(|| "this ffmpeg has no x264 encoder (libx264)".to_string())?;
        let rate = frame_rate(o.fps);
        let time_base = ff::Rational::new(rate.denominator(), rate.numerator());
        let mut encoder = ff::codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()
            .map_err(|e| e.to_string())?;
        encoder.set_width(width);
        encoder.set_height(height);
        encoder.set_format(ff::format::Pixel::YUV420P);
        encoder.set_time_base(time_base);
        encoder.set_frame_rate(Some(rate));
        encoder.set_colorspace(color_space(o.matrix));
        encoder.set_threading(ff::threading::Config {
            kind: ff::threading::Type::Frame,
            count: ENCODE_THREADS,
            ..Default::default()
        });
        if o.global_header {
            encoder.set_flags(ff::codec::Flags::GLOBAL_HEADER);
        }
        if let Some(gop) = o.gop {
            encoder.set_gop(gop.max(1));
            encoder.set_max_b_frames(0);
        }
        let mut options = ff::Dictionary::new();
        options.set("preset", o.preset);
        let encoder = encoder
            .open_as_with(codec, options)
            .map_err(|e| format!("x264 did not start with preset {:?} ({e})", o.preset))?;
        let x264 = X264 {
            encoder,
            frame: ff::frame::Video::new(ff::format::Pixel::YUV420P, width, height),
            packet: ff::Packet::empty(),
            time_base,
            next_pts: 0,
            width,
            height,
        };
        Ok((x264, codec))
    }

    /// Hands one frame to x264: `planes` packed as [`Yuv420Image::as_raw`] lays them out.
    fn send(&mut self, planes: &[u8]) -> Result<(), String> {
        if planes.len() != Yuv420Image::byte_len(self.width, self.height) {
            return Err(format!(
                "a frame of {} bytes for a {}x{} video",
                planes.len(),
                self.width,
                self.height
            ));
        }
        // The encoder has let go of this frame's buffer: every packet it made was
        // taken, so it consumed the last frame inside `send_frame`.
        let mut rest = planes;
        for (plane, (w, h)) in Yuv420Image::plane_dims(self.width, self.height).into_iter().enumerate() {
            let (src, tail) = rest.split_at(w * h);
            let stride = self.frame.stride(plane);
            let dst = self.frame.data_mut(plane);
            for (row, src_row) in src.chunks_exact(w).enumerate() {
                dst[row * stride..row * stride + w].copy_from_slice(src_row);
            }
            rest = tail;
        }
        self.frame.set_pts(Some(self.next_pts));
        self.next_pts += 1;
        self.encoder
            .send_frame(&self.frame)
            .map_err(|e| format!("encoding: {e}"))
    }

    /// Gives `each` every packet x264 has ready.
    fn drain(&mut self, mut each: impl FnMut(&mut ff::Packet) -> Result<(), String>) -> Result<(), String> {
        loop {
            match self.encoder.receive_packet(&mut self.packet) {
                Ok(()) => each(&mut self.packet)?,
                Err(ff::Error::Other { errno }) if errno == EAGAIN => return Ok(()),
                Err(ff::Error::Eof) => return Ok(()),
                Err(e) => return Err(format!("encoding: {e}")),
            }
        }
    }
}

/// An open H.264 file.
pub struct Encoder {
    output: ff::format::context::Output,
    x264: X264,
    /// What the container counts time in (the muxer's choice).
    stream_time_base: ff::Rational,
}

impl Encoder {
    /// Creates `path` for `width` x `height` frames (both even) at `fps`, encoded with
    /// x264 `preset`, tagged with `matrix` so that players do not guess the colours.
    pub fn create(
        path: &Path,
        size: (u32, u32),
        fps: f64,
        preset: &str,
        matrix: ColorMatrix,
    ) -> Result<Encoder, String> {
        super::init()?;
        Yuv420Image::require_even_size(size.0, size.1)?;
        let mut output = ff::format::output(path).map_err(|e| e.to_string())?;
        let global_header = output.format().flags().contains(ff::format::Flags::GLOBAL_HEADER);
        let options = X264Options {
            fps,
            preset,
            matrix,
            global_header,
            gop: None,
        };
        let (x264, codec) = X264::open(size, &options)?;
        let mut stream = output.add_stream(codec).map_err(|e| e.to_string())?;
        stream.set_parameters(&x264.encoder);
        stream.set_time_base(x264.time_base);
        stream.set_avg_frame_rate(frame_rate(fps));
        output.write_header().map_err(|e| format!("writing the header: {e}"))?;
        let stream_time_base = output.stream(0).map_or(x264.time_base, |s| s.time_base());
        Ok(Encoder {
            output,
            x264,
            stream_time_base,
        })
    }

    /// Encodes one frame: `planes` packed as [`Yuv420Image::as_raw`] lays them out.
    pub fn write(&mut self, planes: &[u8]) -> Result<(), String> {
        self.x264.send(planes)?;
        self.drain()
    }

    /// Flushes the encoder and writes the container's index.
    pub fn finish(mut self) -> Result<(), String> {
        self.x264.encoder.send_eof().map_err(|e| format!("encoding: {e}"))?;
        self.drain()?;
        self.output
            .write_trailer()
            .map_err(|e| format!("writing the index: {e}"))
    }

    /// Writes every packet the encoder has ready.
    fn drain(&mut self) -> Result<(), String> {
        let (from, to, output) = (self.x264.time_base, self.stream_time_base, &mut self.output);
        self.x264.drain(|packet| {
            packet.set_stream(0);
            packet.rescale_ts(from, to);
            packet.write_interleaved(output).map_err(|e| format!("writing: {e}"))
        })
    }
}

/// H.264 encoded into memory, one access unit a frame in the order given (no
/// B-frames), a key frame every `gop` frames, each key frame led by the stream's
/// headers (Annex B): any stretch from a key frame on is a stream a player opens.
pub struct PacketEncoder {
    x264: X264,
}

impl PacketEncoder {
    /// x264 for `width` x `height` frames (both even) at `fps`, with `preset`, tagged
    /// with `matrix`, a key frame every `gop` frames.
    pub fn create(size: (u32, u32), fps: f64, preset: &str, matrix: ColorMatrix, gop: u32) -> Result<Self, String> {
        let options = X264Options {
            fps,
            preset,
            matrix,
            global_header: false,
            gop: Some(gop),
        };
        Ok(PacketEncoder {
            x264: X264::open(size, &options)?.0,
        })
    }

    /// Encodes one frame; the access units ready so far come back.
    pub fn write(&mut self, planes: &[u8]) -> Result<Vec<AccessUnit>, String> {
        self.x264.send(planes)?;
        self.ready()
    }

    /// Flushes x264: the access units it still held.
    pub fn finish(mut self) -> Result<Vec<AccessUnit>, String> {
        self.x264.encoder.send_eof().map_err(|e| format!("encoding: {e}"))?;
        self.ready()
    }

    fn ready(&mut self) -> Result<Vec<AccessUnit>, String> {
        let mut units = Vec::new();
        self.x264.drain(|packet| {
            units.push(AccessUnit {
                data: packet.data().map(<[u8]>::to_vec).unwrap_or_default(),
                key: packet.is_key(),
            });
            Ok(())
        })?;
        Ok(units)
    }
}

/// `fps` as a fraction: whole rates as themselves, NTSC rates over 1001, others in
/// thousandths.
fn frame_rate(fps: f64) -> ff::Rational {
    let fps = if fps.is_finite() && fps > 0.0 { fps } else { 30.0 };
    let close = |num: f64, den: f64| (num / den - fps).abs() < 1e-6 * fps;
    if close(fps.round(), 1.0) {
        return ff::Rational::new(fps.round() as i32, 1);
    }
    let ntsc = (fps * 1001.0).round();
    if close(ntsc, 1001.0) {
        return ff::Rational::new(ntsc as i32, 1001);
    }
    ff::Rational::new((fps * 1000.0).round() as i32, 1000).reduce()
}

fn color_space(matrix: ColorMatrix) -> ff::color::Space {
    match matrix {
        ColorMatrix::Bt601 => ff::color::Space::SMPTE170M,
        ColorMatrix::Bt709 => ff::color::Space::BT709,
        ColorMatrix::Bt2020 => ff::color::Space::BT2020NCL,
        ColorMatrix::Smpte240 => ff::color::Space::SMPTE240M,
        ColorMatrix::Fcc => ff::color::Space::FCC,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `frames` frames of a moving gradient, 64x48, packed.
    fn frames(frames: usize) -> Vec<Vec<u8>> {
        let (w, h) = (64usize, 48usize);
        (0..frames)
            .map(|t| {
                let mut f = vec![128u8; Yuv420Image::byte_len(64, 48)];
                for y in 0..h {
                    for x in 0..w {
                        f[y * w + x] = (16 + (x * 3 + y * 2 + t * 7) % 220) as u8;
                    }
                }
                f
            })
            .collect()
    }

    fn decoded(path: &Path) -> Vec<u8> {
        let out = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", "yuv420p", "-"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    }

    #[test]
    fn encodes_what_the_ffmpeg_program_encodes_with_the_same_settings() {
        let dir = tempfile::tempdir().unwrap();
        let input = frames(12);
        let ours = dir.path().join("ours.mp4");
        let mut enc = Encoder::create(&ours, (64, 48), 30000.0 / 1001.0, "ultrafast", ColorMatrix::Bt709).unwrap();
        for f in &input {
            enc.write(f).unwrap();
        }
        enc.finish().unwrap();
        let raw = dir.path().join("in.yuv");
        std::fs::write(&raw, input.concat()).unwrap();
        let theirs = dir.path().join("theirs.mp4");
        let status = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", "64x48"])
            .args(["-r", "30000/1001", "-i"])
            .arg(&raw)
            .args([
                "-c:v",
                "libx264",
                "-threads",
                "1",
                "-preset",
                "ultrafast",
                "-pix_fmt",
                "yuv420p",
                "-colorspace",
                "bt709",
            ])
            .arg(&theirs)
            .status()
            .unwrap();
        assert!(status.success());
        let (a, b) = (decoded(&ours), decoded(&theirs));
        assert_eq!(a.len(), input.concat().len(), "every frame is in the file");
        assert!(a == b, "the same frames as the program's encoding");
        let probe = std::process::Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-show_entries",
                "stream=avg_frame_rate,color_space",
                "-of",
                "csv=p=0",
            ])
            .arg(&ours)
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "bt709,30000/1001");
    }

    #[test]
    fn odd_sizes_wrong_frames_and_unknown_containers_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.mp4");
        let odd = Encoder::create(&path, (63, 48), 30.0, "ultrafast", ColorMatrix::Bt601);
        assert!(odd.err().unwrap().contains("63x48"));
        let mut enc = Encoder::create(&path, (64, 48), 30.0, "ultrafast", ColorMatrix::Bt601).unwrap();
        assert!(enc.write(&[0u8; 10]).unwrap_err().contains("10 bytes"));
        let unknown = Encoder::create(
            &dir.path().join("v.notacontainer"),
            (64, 48),
            30.0,
            "ultrafast",
            ColorMatrix::Bt601,
        );
        assert!(unknown.is_err());
        let preset = Encoder::create(&dir.path().join("p.mp4"), (64, 48), 30.0, "warp9", ColorMatrix::Bt601);
        assert!(preset.err().unwrap().contains("warp9"));
    }

    #[test]
    fn frame_rates_are_exact_fractions() {
        let pair = |r: ff::Rational| (r.numerator(), r.denominator());
        assert_eq!(pair(frame_rate(30.0)), (30, 1));
        assert_eq!(pair(frame_rate(30000.0 / 1001.0)), (30000, 1001));
        assert_eq!(pair(frame_rate(12.5)), (25, 2));
        assert_eq!(pair(frame_rate(f64::NAN)), (30, 1));
    }
}
