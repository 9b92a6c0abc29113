//! Datasets of boxes with true distances, and the metrics to score estimators on them.

pub mod dataset;
pub mod folds;
pub mod labelled_images;
pub mod metrics;
pub mod photos;
pub mod precision;
pub mod report;
pub mod score;
