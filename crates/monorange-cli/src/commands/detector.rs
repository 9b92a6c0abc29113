//! Loading the detector the way every command does: model, runtime and thresholds.

use std::path::Path;

use anyhow::bail;
use monorange::backend::{Backend, OrtBackend, OrtOptions, OrtProvider, OvBackend, OvOptions, Precision};
use monorange::{assets, DetectorConfig, YoloDetector};

/// Runtimes `--backend` accepts.
/// `cuda` and `tensorrt` are ONNX Runtime with that execution provider.
pub const BACKENDS: &str = "auto, openvino, onnxruntime, cuda, tensorrt";

/// Which runtime `--backend` names; `auto` takes OpenVINO when it is installed (about
/// twice as fast as ONNX Runtime on x86 CPUs), else ONNX Runtime.
pub fn resolve_backend(name: Option<&str>) -> anyhow::Result<&'static str> {
    Ok(match name.unwrap_or("auto") {
        "auto" => {
            if assets::openvino_library().is_ok_and(|p| p.exists()) {
                "openvino"
            } else {
                "onnxruntime"
            }
        }
        "openvino" | "ov" => "openvino",
        "onnxruntime" | "ort" => "onnxruntime",
        "cuda" => "cuda",
        "tensorrt" | "trt" => "tensorrt",
        other => bail!("unknown --backend '{other}'; available: {BACKENDS}"),
    })
}

/// Parses `--precision`.
pub fn parse_precision(text: Option<&str>) -> anyhow::Result<Precision> {
    let text = text.unwrap_or("auto");
    Precision::parse(text).ok_or_else(|| anyhow::anyhow!("unknown --precision '{text}'; available: auto, f32, bf16"))
}

/// Loads a model on one runtime.
pub fn load_backend(
    model: &Path,
    backend: &str,
    precision: Precision,
    threads: usize,
) -> anyhow::Result<Box<dyn Backend>> {
    Ok(match backend {
        "openvino" => Box::new(OvBackend::load(
            model,
            &assets::openvino_library()?,
            &OvOptions { precision, threads },
        )?),
        _ => {
            if precision == Precision::Bf16 {
                bail!("--precision bf16 needs --backend openvino; ONNX Runtime runs this model in f32");
            }
            Box::new(OrtBackend::load(
                model,
                &assets::onnxruntime_library()?,
                &OrtOptions {
                    intra_threads: threads,
                    provider: OrtProvider::parse(backend).unwrap_or_default(),
                },
            )?)
        }
    })
}

/// Loads the detector model (the installed default unless given) on the chosen runtime.
pub fn load_detector(
    model: Option<&Path>,
    backend: Option<&str>,
    precision: Precision,
    threads: usize,
    config: DetectorConfig,
) -> anyhow::Result<YoloDetector<Box<dyn Backend>>> {
    let model_path = match model {
        Some(p) => p.to_path_buf(),
        None => assets::default_model()?,
    };
    let backend = load_backend(&model_path, resolve_backend(backend)?, precision, threads)?;
    Ok(YoloDetector::new(backend, config, &model_path.display().to_string())?)
}
