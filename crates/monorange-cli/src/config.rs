//! The `run` configuration: a TOML file (`--config`), overridden by flags.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Detector model (ONNX); default: the model installed by scripts/setup.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// Inference runtime: `auto`, `openvino` or `onnxruntime`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
    /// Inference precision (OpenVINO): `auto`, `f32` or `bf16`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub precision: Option<String>,
    /// Camera TOML or KITTI calibration file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<PathBuf>,
    /// Horizontal field of view when there is no camera file, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hfov_deg: Option<f64>,
    /// Distance estimator name.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimator: Option<String>,
    /// Classes to detect; `["all"]` for every class the model knows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub classes: Option<Vec<String>>,
    /// Minimum detection score.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conf: Option<f64>,
    /// NMS IoU threshold.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iou: Option<f64>,
    /// Real-size overrides, `CLASS=HEIGHTxWIDTH` in metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sizes: Option<Vec<String>>,
    /// Inference threads (0 = one per core).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
}

impl RunConfig {
    pub fn from_file(path: &Path) -> anyhow::Result<RunConfig> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read config", path.display()))?;
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: invalid config: {}", path.display(), e.message()))
    }

    /// Values of `over` replace those of `self` where set.
    pub fn merged(self, over: RunConfig) -> RunConfig {
        RunConfig {
            model: over.model.or(self.model),
            backend: over.backend.or(self.backend),
            precision: over.precision.or(self.precision),
            camera: over.camera.or(self.camera),
            hfov_deg: over.hfov_deg.or(self.hfov_deg),
            estimator: over.estimator.or(self.estimator),
            classes: over.classes.or(self.classes),
            conf: over.conf.or(self.conf),
            iou: over.iou.or(self.iou),
            sizes: over.sizes.or(self.sizes),
            threads: over.threads.or(self.threads),
        }
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_file_and_unknown_keys_are_refused() {
        let file: RunConfig = toml::from_str("conf = 0.5\niou = 0.6\n").unwrap();
        let flags = RunConfig {
            conf: Some(0.3),
            ..Default::default()
        };
        let m = file.merged(flags);
        assert_eq!((m.conf, m.iou), (Some(0.3), Some(0.6)));
        assert!(toml::from_str::<RunConfig>("confidence = 0.5\n").is_err());
    }
}
