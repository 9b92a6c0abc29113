//! The detector flags every detecting command takes: model, runtime, precision.

use std::path::PathBuf;

use clap::Args;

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
