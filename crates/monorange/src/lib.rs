//! # monorange
//!
//! How far away are the cars, trucks, people and cyclists in front of one ordinary
//! camera? monorange finds them with a YOLO-family ONNX detector and turns each box
//! into metres with the camera's intrinsics; it also finds the lanes, tracks objects
//! and warns, and describes a scene in words.
//!
//! ## The way in
//!
//! Describe what you want in [`Settings`] (every knob, with the same defaults as the
//! command line), build a [`Pipeline`] from it, and run inputs through it or hand it
//! frames one at a time. Each frame gives a [`FrameResult`], the record `monorange run
//! --json` writes:
//!
//! ```no_run
//! use monorange::{Input, Pipeline, Settings};
//! let mut settings = Settings::default();
//! settings.tracking.enabled = true;
//! settings.output.json = Some("results.jsonl".into());
//! let mut pipeline = Pipeline::from_settings(&settings)?;
//! pipeline.run(&[Input::from_path("dashcam.mp4".as_ref())?], &mut |event| {
//!     if let monorange::pipeline::Event::Frame { frame, result } = event {
//!         println!("frame {}: {} objects", frame.index, result.objects.len());
//!     }
//! })?;
//! # Ok::<(), monorange::Error>(())
//! ```
//!
//! The other commands are one call each in [`tasks`]: `calibrate`, `evaluate`, `fit`,
//! `run_bench`, and `Photo` to measure and describe one photo.
//!
//! ## A distance without a detector
//!
//! The stages can be used on their own. A car box 50 px tall, seen through a lens of
//! 1000 px focal length, is 1.53 m (a car's typical height) × 1000 / 50 away:
//!
//! ```
//! use monorange::distance::{ClassSizes, PinholeEstimator, SizeCue};
//! use monorange::{BBox, Camera, Detection, DistanceEstimator};
//!
//! let camera = Camera::centred(1280, 720, 1000.0);
//! let car = Detection { bbox: BBox::new(600.0, 400.0, 660.0, 450.0), score: 0.9, class_id: 2, class_name: "car".into() };
//! let pinhole = PinholeEstimator::new(SizeCue::Height, ClassSizes::default());
//! let distance = pinhole.estimate(&car, &camera).expect("a car has a size");
//! assert!((distance.meters - 30.6).abs() < 0.01);
//! assert!(distance.sigma_m.is_some());
//! ```
//!
//! ## What is stable
//!
//! These are what the command line, the server and the Python package are built on,
//! and what a minor version keeps (fields may be added, never renamed):
//!
//! - [`Settings`] and its sections; [`Pipeline`] (`from_settings`, `builder`, `run`,
//!   `process`, `plan`) and [`pipeline::Event`];
//! - [`tasks`]: the other commands as functions;
//! - the frame record: [`Frame`], [`FrameResult`], [`MeasuredObject`] and the types of
//!   [`frame`];
//! - the stage traits, to bring your own: [`DistanceEstimator`] (with [`Distance`]),
//!   [`Detector`] (with [`Detection`]), [`FrameSource`] and [`sink::Sink`];
//! - [`Camera`], [`BBox`], [`Error`] and [`Result`].
//!
//! Everything else public is public so that the front ends and the benches can reach
//! it, and may change in any minor version before 1.0.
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
#[cfg(test)]
mod surface_tests;
pub mod tasks;
pub mod track;
pub mod units;

pub use assets::{installed, Installed};
pub use camera::Camera;
pub use detect::{Detector, DetectorConfig, YoloDetector};
pub use distance::DistanceEstimator;
pub use error::{Error, Result};
pub use frame::{Detection, Distance, Frame, FrameResult, MeasuredObject};
pub use geometry::BBox;
pub use pipeline::{Pipeline, RunStats};
pub use settings::Settings;
pub use source::{FrameSource, Input};
