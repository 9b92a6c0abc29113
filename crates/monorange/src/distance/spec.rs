//! The estimator factory: a name or a model file to a [`DistanceEstimator`].

use std::path::{Path, PathBuf};

use super::{
    model_file, ClassSizes, DistanceEstimator, GroundPlaneEstimator, LearnedEstimator, PinholeEstimator,
    RegressionModel, SizeCue,
};
use crate::error::{Error, Result};

named_enum! {
    /// The estimators known by name.
    #[derive(Default)]
    pub enum EstimatorName("estimator") {
        /// Boosted trees on intrinsics-normalised box features, trained on KITTI.
        /// Combined with the ground-contact cue by their uncertainties where the
        /// camera's mount height is known.
        #[default]
        Learned = "learned",
        /// The learned trees alone, never combined with the ground cue.
        LearnedTrees = "learned-trees",
        /// Triangle similarity on box height, width only where the height is cut off.
        Pinhole = "pinhole",
        /// Triangle similarity on box height only.
        PinholeHeight = "pinhole-height",
        /// Triangle similarity on box width only (the second seed paper's form).
        PinholeWidth = "pinhole-width",
        /// Ground-plane geometry from the box's bottom edge and the camera's mount height.
        Ground = "ground",
        /// The first seed paper's equation (2), as printed, for cars (Table I, m6).
        PaperEq2 = "paper-eq2",
        /// The first seed paper's Table I, model 1.
        PaperT1M1 = "paper-t1-m1",
        /// Table I, model 2.
        PaperT1M2 = "paper-t1-m2",
        /// Table I, model 3.
        PaperT1M3 = "paper-t1-m3",
        /// Table I, model 4.
        PaperT1M4 = "paper-t1-m4",
        /// Table I, model 5.
        PaperT1M5 = "paper-t1-m5",
        /// Table I, model 6.
        PaperT1M6 = "paper-t1-m6",
    }
}

/// An estimator: a known name, or a model file written by `monorange fit`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EstimatorSpec {
    /// One of the built-in estimators.
    Named(EstimatorName),
    /// A model file written by `monorange fit`.
    File(PathBuf),
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        EstimatorSpec::Named(EstimatorName::default())
    }
}

impl std::str::FromStr for EstimatorSpec {
    type Err = String;
    /// A known name, else a path to a model file (checked when it is loaded).
    fn from_str(text: &str) -> std::result::Result<Self, String> {
        match text.parse::<EstimatorName>() {
            Ok(name) => Ok(EstimatorSpec::Named(name)),
            Err(_) if text.trim().is_empty() => Err("an estimator name or model file is needed".into()),
            Err(_) => Ok(EstimatorSpec::File(PathBuf::from(text))),
        }
    }
}

impl std::fmt::Display for EstimatorSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EstimatorSpec::Named(n) => f.write_str(n.as_str()),
            EstimatorSpec::File(p) => write!(f, "{}", p.display()),
        }
    }
}

impl serde::Serialize for EstimatorSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for EstimatorSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

impl EstimatorSpec {
    /// Builds the estimator with the given class sizes.
    pub fn build(&self, sizes: &ClassSizes) -> Result<Box<dyn DistanceEstimator>> {
        match self {
            EstimatorSpec::Named(name) => estimator_by_name(*name, sizes),
            EstimatorSpec::File(path) if path.exists() => model_file::load(path)?.into_estimator(path),
            EstimatorSpec::File(path) => Err(Error::InvalidArgument(format!(
                "estimator '{}' is neither an estimator name ({}) nor an existing model file",
                path.display(),
                EstimatorName::NAMES.join(", ")
            ))),
        }
    }
}

/// The learned model shipped in the binary: trained with `monorange fit --form
/// learned` on all rows of the KITTI training-split labels.
const EMBEDDED_LEARNED_MODEL: &str = include_str!("../../models/learned-kitti.json");

/// The shipped learned estimator.
pub fn embedded_learned() -> Result<LearnedEstimator> {
    let label = Path::new("<built-in learned-kitti model>");
    match model_file::parse(label, EMBEDDED_LEARNED_MODEL)? {
        model_file::StoredModel::Learned(m) => LearnedEstimator::new(m).map_err(|reason| Error::ModelFile {
            path: label.to_path_buf(),
            reason,
        }),
        model_file::StoredModel::Regression(_) => Err(Error::InvalidArgument(
            "the built-in model is not a learned model".into(),
        )),
    }
}

/// Builds a named estimator with the given class sizes.
pub fn estimator_by_name(name: EstimatorName, sizes: &ClassSizes) -> Result<Box<dyn DistanceEstimator>> {
    let paper = |k: u8| {
        RegressionModel::paper_table1(k)
            .map(|m| Box::new(m) as Box<dyn DistanceEstimator>)
            .ok_or_else(|| Error::InvalidArgument(format!("the first paper's Table I has no model {k}")))
    };
    Ok(match name {
        EstimatorName::Learned => Box::new(embedded_learned()?),
        EstimatorName::LearnedTrees => Box::new(embedded_learned()?.trees_only()),
        EstimatorName::Pinhole => Box::new(PinholeEstimator::new(SizeCue::Auto, sizes.clone())),
        EstimatorName::PinholeHeight => Box::new(PinholeEstimator::new(SizeCue::Height, sizes.clone())),
        EstimatorName::PinholeWidth => Box::new(PinholeEstimator::new(SizeCue::Width, sizes.clone())),
        EstimatorName::Ground => Box::new(GroundPlaneEstimator),
        EstimatorName::PaperEq2 => Box::new(RegressionModel::paper_equation_2()),
        EstimatorName::PaperT1M1 => paper(1)?,
        EstimatorName::PaperT1M2 => paper(2)?,
        EstimatorName::PaperT1M3 => paper(3)?,
        EstimatorName::PaperT1M4 => paper(4)?,
        EstimatorName::PaperT1M5 => paper(5)?,
        EstimatorName::PaperT1M6 => paper(6)?,
    })
}
