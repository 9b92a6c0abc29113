//! # monorange
//!
//! How far away are the cars, trucks, people and cyclists in front of one ordinary
//! camera? monorange finds them with a YOLO-family ONNX detector and turns each box
//! into metres with the camera's intrinsics.
//!
//! The crate is built from small stages, each a trait with one verb:
//! [`source::FrameSource`] yields frames, [`detect::Detector`] finds objects,
//! [`distance::DistanceEstimator`] measures them, [`sink::Sink`] writes results;
//! [`pipeline::Pipeline`] wires them together.
//!
//! ## Conventions
//! - Pixels: origin top-left, boxes `[x1, y1, x2, y2]` in the original frame.
//! - Camera frame: x right, y down, z forward (OpenCV). Distances are depth along z.
//! - Units are in names: `distance_m`, `focal_px`, `ts_ms`.
//! - Library functions never panic on bad input; they return [`Error`], which names
//!   the input and what to do.

pub mod assets;
pub mod backend;
pub mod camera;
pub mod describe;
pub mod detect;
pub mod distance;
pub mod engine;
pub mod error;
pub mod eval;
pub mod fit;
pub mod geometry;
pub mod pipeline;
pub mod sink;
pub mod source;
pub mod track;

pub use camera::{Camera, CameraModel};
pub use detect::{Detection, Detector, DetectorConfig, YoloDetector};
pub use distance::{Distance, DistanceEstimator};
pub use error::{Error, Result};
pub use geometry::BBox;
pub use pipeline::{Pipeline, RunStats};
pub use source::{Frame, FrameSource, Input};
