//! Distance estimators: from a detection and the camera to metres along the
//! camera's forward axis (depth, z), the longitudinal distance driver-assistance
//! functions use.

mod paper;
mod pinhole;
mod sizes;

use serde::Serialize;

pub use paper::{PaperEquation2, PAPER_FOCAL_PX};
pub use pinhole::{PinholeEstimator, SizeCue};
pub use sizes::{ClassSizes, ObjectSize};

use crate::camera::Camera;
use crate::detect::Detection;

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

/// Names accepted by `--estimator`, with a line on each.
pub const ESTIMATOR_NAMES: &[(&str, &str)] = &[
    (
        "pinhole",
        "triangle similarity on box height, width only where the height is cut off (default)",
    ),
    ("pinhole-height", "triangle similarity on box height only"),
    (
        "pinhole-width",
        "triangle similarity on box width only (the second seed paper's form)",
    ),
    ("paper-eq2", "the first seed paper's equation (2), as printed, for cars"),
];

/// Builds a named estimator with the given class sizes.
pub fn estimator_by_name(name: &str, sizes: &ClassSizes) -> Option<Box<dyn DistanceEstimator>> {
    Some(match name {
        "pinhole" => Box::new(PinholeEstimator::new(SizeCue::Auto, sizes.clone())),
        "pinhole-height" => Box::new(PinholeEstimator::new(SizeCue::Height, sizes.clone())),
        "pinhole-width" => Box::new(PinholeEstimator::new(SizeCue::Width, sizes.clone())),
        "paper-eq2" => Box::new(PaperEquation2),
        _ => return None,
    })
}
