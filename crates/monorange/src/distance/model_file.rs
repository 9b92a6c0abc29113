//! Fitted distance models as versioned JSON files.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::learned::{LearnedEstimator, LearnedModel};
use super::regression::RegressionModel;
use super::DistanceEstimator;
use crate::error::{Error, Result};

pub const MODEL_FORMAT: &str = "monorange-distance-model";
pub const MODEL_VERSION: u32 = 1;

/// The model inside a file.
#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum StoredModel {
    /// A regression form with its coefficients.
    Regression(RegressionModel),
    /// The learned form.
    Learned(LearnedModel),
}

impl StoredModel {
    /// The model as an estimator; `label` names it in the error a learned model
    /// whose trees are not trees gets (`parse` has refused those already).
    pub fn into_estimator(self, label: &Path) -> Result<Box<dyn DistanceEstimator>> {
        Ok(match self {
            StoredModel::Regression(m) => Box::new(m),
            StoredModel::Learned(m) => Box::new(LearnedEstimator::new(m).map_err(|reason| Error::ModelFile {
                path: label.to_path_buf(),
                reason: format!("invalid trees: {reason}"),
            })?),
        })
    }
}

#[derive(Serialize, Deserialize)]
struct Envelope<M> {
    format: String,
    version: u32,
    model: M,
}

/// Writes a model file.
pub fn save(path: &Path, model: &StoredModel) -> Result<()> {
    let envelope = Envelope {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        model,
    };
    let text = serde_json::to_string(&envelope).map_err(|e| Error::ModelFile {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// Reads a model from JSON text; `label` names it in errors.
pub fn parse(label: &Path, text: &str) -> Result<StoredModel> {
    let err = |reason: String| Error::ModelFile {
        path: label.to_path_buf(),
        reason,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| err(format!("not a monorange model file (invalid JSON: {e})")))?;
    let format = value.get("format").and_then(|v| v.as_str()).unwrap_or("");
    if format != MODEL_FORMAT {
        return Err(err(format!(
            "not a monorange model file (format '{format}', expected '{MODEL_FORMAT}')"
        )));
    }
    let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
    if version != MODEL_VERSION as u64 {
        return Err(err(format!(
            "model format version {version}, but this monorange reads version {MODEL_VERSION}; refit it with `monorange fit`"
        )));
    }
    let envelope: Envelope<StoredModel> =
        serde_json::from_value(value).map_err(|e| err(format!("invalid model: {e}")))?;
    if let StoredModel::Learned(m) = &envelope.model {
        m.trees
            .validate(super::learned::FEATURE_NAMES.len())
            .map_err(|e| err(format!("invalid trees: {e}")))?;
    }
    Ok(envelope.model)
}

/// Reads a model file.
pub fn load(path: &Path) -> Result<StoredModel> {
    let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::NotFound {
            path: path.to_path_buf(),
        },
        _ => Error::io(path, e),
    })?;
    parse(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn fuzz_model_files_never_panic_and_errors_name_the_file(text in crate::fuzz::text_like(&[
            include_str!("../../models/learned-kitti.json").get(..4000).unwrap_or_default(),
            r#"{"format_version": 1, "kind": "regression", "model": {"name": "fit-inverse", "form": "inverse", "coefficients": [0.5, 1300.0], "focal_px": 721.5, "meters_per_unit": 1.0, "classes": ["car"], "residual_se_m": 2.0}}"#,
        ])) {
            if let Err(e) = parse(Path::new("fuzz-model.json"), &text) {
                proptest::prop_assert!(e.to_string().contains("fuzz-model.json"), "{}", e);
            }
        }
    }
    use crate::distance::regression::RegressionModel;

    #[test]
    fn round_trips_and_refuses_other_versions() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        save(&path, &StoredModel::Regression(RegressionModel::paper_equation_2())).unwrap();
        match load(&path).unwrap() {
            StoredModel::Regression(m) => assert_eq!(m, RegressionModel::paper_equation_2()),
            StoredModel::Learned(_) => panic!("wrong kind"),
        }
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("\"version\":1", "\"version\":2");
        let err = parse(&path, &text).unwrap_err().to_string();
        assert!(err.contains("version 2") && err.contains("m.json"), "{err}");
        let err = parse(&path, "{\"a\": 1}").unwrap_err().to_string();
        assert!(err.contains("not a monorange model file"), "{err}");
    }
}
