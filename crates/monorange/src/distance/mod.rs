//! Distance estimators: from a detection and the camera to metres along the
//! camera's forward axis (depth, z), the longitudinal distance driver-assistance
//! functions use.

pub mod ground;
pub mod learned;
pub mod model_file;
mod pinhole;
pub mod regression;
mod sizes;
pub mod trees;

use std::path::Path;

use serde::Serialize;

pub use ground::GroundPlaneEstimator;
pub use learned::{LearnedEstimator, LearnedModel};
pub use pinhole::{PinholeEstimator, SizeCue};
pub use regression::{RegressionForm, RegressionModel, PAPER_FOCAL_PX};
pub use sizes::{ClassSizes, ObjectSize};

use crate::camera::Camera;
use crate::detect::Detection;
use crate::error::{Error, Result};

/// A distance with its one-sigma uncertainty and the method that produced it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Distance {
    pub meters: f64,
    /// One-sigma uncertainty, metres, where the method can tell.
    pub sigma_m: Option<f64>,
    /// Short name of the method, such as `pinhole-height`.
    pub method: &'static str,
}

/// Turns one detection into a distance. `None` when the method cannot say (unknown
/// class, a box too small, outside the method's valid range).
pub trait DistanceEstimator: Send + Sync {
    /// Name used on the command line and in reports.
    fn name(&self) -> &str;

    fn estimate(&self, detection: &Detection, camera: &Camera) -> Option<Distance>;
}

/// The estimator used when none is named.
pub const DEFAULT_ESTIMATOR: &str = "learned";

/// Names accepted by `--estimator`, with a line on each.
pub const ESTIMATOR_NAMES: &[(&str, &str)] = &[
    (
        "learned",
        "boosted trees on intrinsics-normalised box features, trained on KITTI (default)",
    ),
    (
        "pinhole",
        "triangle similarity on box height, width only where the height is cut off",
    ),
    ("pinhole-height", "triangle similarity on box height only"),
    (
        "pinhole-width",
        "triangle similarity on box width only (the second seed paper's form)",
    ),
    (
        "ground",
        "ground-plane geometry from the box's bottom edge and the camera's mount height",
    ),
    ("paper-eq2", "the first seed paper's equation (2), as printed, for cars"),
    (
        "paper-t1-m1",
        "the first paper's Table I, model 1 (up to m6; m6 is equation 2)",
    ),
];

/// The learned model shipped in the binary: trained with `monorange fit --form
/// learned` on all rows of the KITTI training-split labels.
const EMBEDDED_LEARNED_MODEL: &str = include_str!("../../models/learned-kitti.json");

/// The shipped learned estimator.
pub fn embedded_learned() -> Result<LearnedEstimator> {
    match model_file::parse(Path::new("<built-in learned-kitti model>"), EMBEDDED_LEARNED_MODEL)? {
        model_file::StoredModel::Learned(m) => Ok(LearnedEstimator::new(m)),
        model_file::StoredModel::Regression(_) => Err(Error::InvalidArgument(
            "the built-in model is not a learned model".into(),
        )),
    }
}

/// Builds a named estimator with the given class sizes; `None` for an unknown name.
pub fn estimator_by_name(name: &str, sizes: &ClassSizes) -> Option<Result<Box<dyn DistanceEstimator>>> {
    let boxed = |e: Box<dyn DistanceEstimator>| Some(Ok(e));
    match name {
        "learned" => Some(embedded_learned().map(|e| Box::new(e) as Box<dyn DistanceEstimator>)),
        "pinhole" => boxed(Box::new(PinholeEstimator::new(SizeCue::Auto, sizes.clone()))),
        "pinhole-height" => boxed(Box::new(PinholeEstimator::new(SizeCue::Height, sizes.clone()))),
        "pinhole-width" => boxed(Box::new(PinholeEstimator::new(SizeCue::Width, sizes.clone()))),
        "ground" => boxed(Box::new(GroundPlaneEstimator)),
        "paper-eq2" => boxed(Box::new(RegressionModel::paper_equation_2())),
        _ => {
            let k = name.strip_prefix("paper-t1-m")?.parse::<u8>().ok()?;
            RegressionModel::paper_table1(k).map(|m| Ok(Box::new(m) as Box<dyn DistanceEstimator>))
        }
    }
}

/// An estimator from a name or, when the text is no known name, a model file.
pub fn estimator_from_spec(spec: &str, sizes: &ClassSizes) -> Result<Box<dyn DistanceEstimator>> {
    if let Some(e) = estimator_by_name(spec, sizes) {
        return e;
    }
    let path = Path::new(spec);
    if path.exists() {
        return Ok(model_file::load(path)?.into_estimator());
    }
    let known: Vec<&str> = ESTIMATOR_NAMES.iter().map(|(n, _)| *n).collect();
    Err(Error::InvalidArgument(format!(
        "--estimator '{spec}' is neither an estimator name ({}, paper-t1-m1..m6) nor a model file",
        known.join(", ")
    )))
}
