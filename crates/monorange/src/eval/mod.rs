//! Datasets of boxes with true distances, and the metrics to score estimators on them.

pub(crate) mod dataset;
pub(crate) mod folds;
pub(crate) mod labelled_images;
pub(crate) mod metrics;
pub(crate) mod objects;
pub(crate) mod page;
pub(crate) mod photos;
pub(crate) mod report;
pub(crate) mod score;
pub(crate) mod self_calibrate;

pub use dataset::{Dataset, Sample};
pub use folds::{select, Fold, FoldGroup, FoldItem};
pub use labelled_images::LabelledImage;
pub use metrics::{LateralErrors, Report};
pub use objects::{write_csv as write_objects_csv, OBJECTS_HEADER};
pub use page::html as report_page;
pub use photos::Recall;
