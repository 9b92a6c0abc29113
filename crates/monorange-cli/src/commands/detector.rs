//! Loading the detector the way every command does: model, runtime and thresholds.

use std::path::Path;

use anyhow::bail;
use monorange::backend::{OrtBackend, OrtOptions};
use monorange::{assets, DetectorConfig, YoloDetector};

/// Loads the detector model (the installed default unless given) on the chosen runtime.
pub fn load_detector(
    model: Option<&Path>,
    backend: Option<&str>,
    threads: usize,
    config: DetectorConfig,
) -> anyhow::Result<YoloDetector<OrtBackend>> {
    match backend.unwrap_or("auto") {
        "auto" | "onnxruntime" | "ort" => {}
        other => bail!("unknown --backend '{other}'; available: auto, onnxruntime"),
    }
    let model_path = match model {
        Some(p) => p.to_path_buf(),
        None => assets::default_model()?,
    };
    let library = assets::onnxruntime_library()?;
    let backend = OrtBackend::load(&model_path, &library, &OrtOptions { intra_threads: threads })?;
    Ok(YoloDetector::new(backend, config, &model_path.display().to_string())?)
}
