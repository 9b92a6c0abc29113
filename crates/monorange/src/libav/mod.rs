//! Video decoded and encoded by ffmpeg's own libraries inside this process, as OpenCV
//! does: no ffmpeg program, no pipes. A 720p frame through a pipe is written, copied
//! into the kernel and out again, a page at a time, twice a frame (decoder to
//! monorange, monorange to encoder): about 1 s of CPU per 600 frames each way on the
//! reference machine, time the two cores otherwise spend on inference.
//!
//! Only planar 8-bit 4:2:0 crosses this boundary, tightly packed (the layout of
//! [`crate::picture::Yuv420Image`]); anything else is the ffmpeg program's job
//! ([`crate::ffmpeg`]), which converts.

mod decode;
mod encode;

pub use decode::Decoder;
pub use encode::{Encoder, PacketEncoder};

use ffmpeg_next as ff;

/// Registers ffmpeg's formats and silences its log: what goes wrong is returned as
/// errors, and a library does not write to its caller's terminal.
fn init() -> Result<(), String> {
    static INIT: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    INIT.get_or_init(|| {
        ff::init().map_err(|e| format!("ffmpeg's libraries did not start ({e})"))?;
        ff::util::log::set_level(ff::util::log::Level::Quiet);
        Ok(())
    })
    .clone()
}
