//! What a front end asks of the library besides running the pipeline: calibrate a
//! camera, score and fit distance models, benchmark the runtimes. Each is one function
//! over [`Settings`](crate::Settings) and a request, and owns its assembly (which
//! detector, which camera, which rows), so the command line, the server and the
//! bindings parse, call and print.
//!
//! Tasks sit above the pipeline: they load detectors through it and read inputs
//! through the sources. No stage imports them.

pub(crate) mod bench;
pub(crate) mod calibrate;
pub(crate) mod describe;
pub(crate) mod eval;
pub(crate) mod fit;
mod traffic;

pub use bench::{
    compare_precision, precision_json, precision_text, run_bench, BenchPlan, BenchReport, PrecisionReport,
};
pub use calibrate::{
    calibrate, camera_from_lens, focal_from_known_objects, Calibration, CalibrationRequest, Extent, FocalEstimate,
    Found, KnownObject, LensSpec, MeasuredPhoto, ReferencePhoto, WidthHeight,
};
pub use describe::Photo;
pub use eval::{evaluate, EvalRequest, Evaluation};
pub use fit::{fit, FitForm, FitOutcome, FitRequest, LearnedOptions};
pub use traffic::{collect_traffic, collect_traffic_with, Traffic};

use std::path::Path;

use crate::camera::Camera;
use crate::error::Result;
use crate::eval::dataset::Dataset;

/// A labelled CSV, with `camera` (a camera or KITTI calibration file) for rows
/// without intrinsics columns.
pub fn load_dataset(path: &Path, camera: Option<&Path>) -> Result<Dataset> {
    let camera = camera.map(Camera::from_file).transpose()?;
    Dataset::from_csv(path, camera.as_ref())
}
