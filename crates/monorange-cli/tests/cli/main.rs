//! Integration tests: the real `monorange` binary with the real model, ONNX Runtime,
//! OpenVINO and ffmpeg (installed by scripts/setup), on the committed road photos and
//! video. One test binary, one module per command.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod bad_input;
mod common;
mod conventions;
mod describe;
mod distance;
mod events;
mod frame_path;
mod input_size;
mod perf;
mod recording;
mod road;
mod run;
mod serve;
mod streams;
mod track;
