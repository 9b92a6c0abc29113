//! The flags every detecting command takes: model, runtime and precision, and the
//! camera, estimator and detection settings that turn boxes into metres.

use std::path::PathBuf;

use clap::Args;

use crate::config::RunConfig;

#[derive(Args, Debug, Clone, Default)]
pub struct RuntimeArgs {
    /// Detector model (ONNX). Default: yolov12n.onnx installed by scripts/setup.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Inference runtime: auto (OpenVINO when installed, else ONNX Runtime), openvino,
    /// onnxruntime, cuda or tensorrt (ONNX Runtime GPU builds; see the README).
    #[arg(long)]
    pub backend: Option<String>,
    /// Inference precision on OpenVINO: auto (bf16 where the CPU has it), f32, bf16.
    #[arg(long)]
    pub precision: Option<String>,
}

#[derive(Args, Debug, Clone, Default)]
pub struct MeasureArgs {
    /// Camera TOML file, or a KITTI calibration file (its P2 row is used).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Horizontal field of view in degrees, when there is no camera file [default: 65.5].
    #[arg(long, value_name = "DEG")]
    pub hfov: Option<f64>,
    /// Distance estimator name or model file: learned (default), pinhole, pinhole-height,
    /// pinhole-width, ground, paper-eq2, paper-t1-m1..m6, or a file written by `monorange fit`.
    #[arg(long, value_name = "NAME|FILE")]
    pub estimator: Option<String>,
    /// Comma-separated classes to detect, or `all` [default: car,truck,bus,motorcycle,bicycle,person].
    #[arg(long, value_name = "LIST")]
    pub classes: Option<String>,
    /// Minimum detection score [default: 0.25].
    #[arg(long, value_name = "F")]
    pub conf: Option<f64>,
}

impl MeasureArgs {
    /// These flags and the runtime's as a configuration (unset fields stay unset).
    pub fn config(&self, runtime: &RuntimeArgs) -> RunConfig {
        RunConfig {
            model: runtime.model.clone(),
            backend: runtime.backend.clone(),
            precision: runtime.precision.clone(),
            camera: self.camera.clone(),
            hfov_deg: self.hfov,
            estimator: self.estimator.clone(),
            classes: self.classes.as_ref().map(|c| {
                c.split(',')
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect()
            }),
            conf: self.conf,
            ..RunConfig::default()
        }
    }
}
