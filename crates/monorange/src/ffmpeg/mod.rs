//! Running the ffmpeg command-line tools: what the video source needs to start them,
//! and the encoder that writes annotated video through the program (where monorange
//! is built without ffmpeg's libraries, as its Python package is), and the clips cut
//! from encoded frames.

#[cfg(not(feature = "libav"))]
mod encode;
mod h264;

#[cfg(not(feature = "libav"))]
pub use encode::Encoder;
#[cfg(not(feature = "libav"))]
pub use h264::PacketEncoder;
pub use h264::{AccessUnit, ClipWriter};

use std::os::fd::AsFd;
use std::process::Command;

/// What to do when ffmpeg or ffprobe is missing.
pub const FFMPEG_HINT: &str = "install ffmpeg (scripts/setup does it with apt-get)";

/// What of monorange's environment ffmpeg is given: where programs and libraries
/// are, the locale and the time zone. Nothing else, so that no secret of ours (the
/// server's `MONORANGE_TOKEN`, a stream's credentials) reaches a child process.
const PASSED_ENV: [&str; 8] = [
    "PATH",
    "HOME",
    "LANG",
    "LC_ALL",
    "LC_CTYPE",
    "TZ",
    "TMPDIR",
    "LD_LIBRARY_PATH",
];

/// `program` (ffmpeg, ffprobe) in a process group of its own, so that a Ctrl-C at the
/// terminal reaches only monorange, which then finishes the frame, closes the outputs
/// and ends ffmpeg; with a clean environment ([`PASSED_ENV`]).
pub fn command(program: &str) -> Command {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(program);
    cmd.process_group(0).env_clear();
    for name in PASSED_ENV {
        if let Some(value) = std::env::var_os(name) {
            cmd.env(name, value);
        }
    }
    cmd
}

/// Waits for `child` (its stdin closed by the caller); what it said on stderr when
/// it failed, on one line, with `path` (the file it wrote, which the caller's error
/// names once) said as `instead`.
pub(crate) fn failure(child: &mut std::process::Child, path: &std::path::Path, instead: &str) -> Option<String> {
    use std::io::Read;
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    match child.wait() {
        Ok(status) if status.success() => None,
        Err(e) => Some(e.to_string()),
        Ok(status) => {
            let path_text = path.to_string_lossy();
            let said = stderr
                .lines()
                .map(|l| l.trim().trim_start_matches(&*path_text).trim_start_matches(':').trim())
                .collect::<Vec<_>>()
                .join("\n")
                .replace(&*path_text, instead);
            Some(match said.trim() {
                "" => format!("ffmpeg failed ({status})"),
                said => crate::error::one_line(said),
            })
        }
    }
}

/// Grows a pipe to carry `bytes` (a frame) at once, as far as the system allows: a
/// 720p frame through the default 64 KiB pipe wakes reader and writer some twenty
/// times each. A pipe that stays small only costs those wake-ups.
pub fn widen_pipe(pipe: impl AsFd, bytes: usize) {
    let max = std::fs::read_to_string("/proc/sys/fs/pipe-max-size")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .unwrap_or(1 << 20);
    let _ = rustix::pipe::fcntl_setpipe_size(pipe, bytes.min(max).max(1 << 16));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_gets_only_the_environment_it_needs() {
        // Whatever this process holds (a token, credentials), the child sees only
        // the names passed on.
        let out = command("env").output().expect("env runs");
        let names: Vec<String> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_once('=').map(|(k, _)| k.to_string()))
            .collect();
        assert!(names.iter().any(|n| n == "PATH"), "{names:?}");
        for name in &names {
            assert!(PASSED_ENV.contains(&name.as_str()), "{name} reached the child");
        }
    }
}
