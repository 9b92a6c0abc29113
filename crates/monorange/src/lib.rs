//! # monorange
//!
//! How far away are the cars, trucks, people and cyclists in front of one ordinary
//! camera? monorange finds them with a YOLO-family ONNX detector and turns each box
//! into metres with the camera's intrinsics.
//!
//! One way in: describe what you want in [`Settings`] (every knob, with the same
//! defaults as the command line), build a [`Pipeline`] from it, and run inputs
//! through it or hand it frames one at a time:
//!
//! ```no_run
//! use monorange::{Input, Pipeline, Settings};
//! let mut settings = Settings::default();
//! settings.tracking.enabled = true;
//! settings.output.json = Some("results.jsonl".into());
//! let mut pipeline = Pipeline::from_settings(&settings)?;
//! pipeline.run(&[Input::from_path("dashcam.mp4".as_ref())?], &mut |_| {})?;
//! # Ok::<(), monorange::Error>(())
//! ```
//!
//! The pipeline is built from small stages, each a trait with one verb:
//! [`source::FrameSource`] yields frames, [`detect::Detector`] finds objects,
//! [`distance::DistanceEstimator`] measures them, [`track::Tracker`] follows them,
//! [`sink::Sink`] writes results. They all speak the types of [`frame`].
//!
//! ## Conventions
//! - Pixels: origin top-left, boxes `[x1, y1, x2, y2]` in the original frame.
//! - Camera frame: x right, y down, z forward (OpenCV). Distances are depth along z.
//! - Units are in names: `distance_m`, `focal_px`, `ts_ms`.
//! - Library functions never panic on bad input; they return [`Error`], which names
//!   the input and what to do.

#![warn(missing_docs)]

#[macro_use]
mod macros;

pub(crate) mod assets;
pub mod backend;
pub mod camera;
pub mod describe;
pub mod detect;
pub mod distance;
pub mod error;
pub mod eval;
mod ffmpeg;
pub mod fit;
pub mod footprint;
pub mod frame;
#[cfg(test)]
mod fuzz;
pub mod geometry;
pub mod latency;
#[cfg(feature = "libav")]
mod libav;
pub mod mount;
pub mod picture;
pub mod pipeline;
pub(crate) mod plots;
pub mod road;
pub mod settings;
pub mod sink;
pub mod source;
pub(crate) mod stats;
pub mod tasks;
pub mod track;
pub mod units;

pub use assets::{installed, Installed};
pub use camera::{Camera, CameraChoice};
pub use detect::{Detection, Detector, DetectorConfig, YoloDetector};
pub use distance::{Distance, DistanceEstimator};
pub use error::{Error, Result};
pub use frame::{Frame, FrameResult, MeasuredObject};
pub use geometry::BBox;
pub use pipeline::{Pipeline, RunStats};
pub use settings::Settings;
pub use source::{FrameSource, Input};
