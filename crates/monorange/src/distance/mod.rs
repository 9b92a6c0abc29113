//! Distance estimators: from a detection and the camera to metres along the
//! camera's forward axis (depth, z), the longitudinal distance driver-assistance
//! functions use. The trait is here; [`EstimatorSpec`] builds one by name or file.

pub(crate) mod fusion;
pub(crate) mod ground;
pub(crate) mod learned;
pub(crate) mod model_file;
mod pinhole;
pub(crate) mod regression;
mod sizes;
mod spec;
pub(crate) mod trees;

pub use fusion::{fuse, ground_cue, Cue};
pub use ground::{ContactNoise, GroundPlaneEstimator};
pub use learned::{LearnedEstimator, LearnedModel};
pub use model_file::StoredModel;
pub use pinhole::{PinholeEstimator, SizeCue};
pub use regression::{RegressionForm, RegressionModel, PAPER_FOCAL_PX};
pub use sizes::{parse_size_override, ClassSizes, ObjectSize, SizeOverride};
pub use spec::{embedded_learned, estimator_by_name, EstimatorName, EstimatorSpec};
pub use trees::{CompactTree, Forest, TreeEnsemble, LEAF};

use crate::camera::Camera;
use crate::frame::{Detection, Distance};

/// Turns one detection into a distance. `None` when the method cannot say (unknown
/// class, a box too small, outside the method's valid range).
pub trait DistanceEstimator: Send + Sync {
    /// Name used on the command line and in reports.
    fn name(&self) -> &str;

    /// The distance of `detection` seen by `camera`, when this method can say.
    fn estimate(&self, detection: &Detection, camera: &Camera) -> Option<Distance>;
}
