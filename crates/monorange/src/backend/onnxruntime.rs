//! ONNX Runtime through the `ort` crate, loading `libonnxruntime.so` at run time.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;

use super::{Backend, ModelInfo, Tensor};
use crate::error::{Error, Result};

/// ONNX Runtime allows one environment per process; the first library loaded wins.
static ENVIRONMENT: OnceLock<std::result::Result<Environment, String>> = OnceLock::new();

fn environment(library: &Path) -> Result<&'static Environment> {
    let env = ENVIRONMENT.get_or_init(|| {
        if !library.exists() {
            return Err("file not found; run scripts/setup, or set MONORANGE_ORT_LIB".into());
        }
        ort::init_from(library)
            .map_err(|e| format!("cannot load it ({e}); run scripts/setup to install onnxruntime 1.31"))?
            .with_name("monorange")
            .build()
            .map_err(|e| e.to_string())
    });
    env.as_ref().map_err(|reason| Error::Runtime {
        runtime: "ONNX Runtime",
        path: library.to_path_buf(),
        reason: reason.clone(),
    })
}

/// Where ONNX Runtime runs the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OrtProvider {
    /// The CPU.
    #[default]
    Cpu,
    /// NVIDIA GPU through CUDA; needs the GPU build of ONNX Runtime
    /// (`onnxruntime-gpu`'s `libonnxruntime.so`, via `MONORANGE_ORT_LIB`) and CUDA/cuDNN.
    Cuda,
    /// NVIDIA TensorRT (falls back to CUDA, then CPU, for unsupported nodes); needs
    /// TensorRT's libraries as well. The first run builds an engine, which takes minutes.
    TensorRt,
}

/// Session settings.
#[derive(Debug, Clone, Default)]
pub struct OrtOptions {
    /// Threads for one inference; 0 lets ONNX Runtime choose (one per core).
    pub intra_threads: usize,
    /// Where the session runs.
    pub provider: OrtProvider,
}

/// A model on ONNX Runtime.
pub struct OrtBackend {
    session: Session,
    input_name: String,
    info: ModelInfo,
}

impl OrtBackend {
    /// Loads `model` with the ONNX Runtime library at `library`.
    pub fn load(model: &Path, library: &Path, options: &OrtOptions) -> Result<OrtBackend> {
        let env = environment(library)?;
        let model_err = |reason: String| Error::Model {
            path: model.to_path_buf(),
            reason: crate::error::one_line(&reason),
        };
        if !model.exists() {
            return Err(model_err(
                "file not found; run scripts/setup for the default model, or pass --model PATH".into(),
            ));
        }
        let mut builder = Session::builder(env)
            .map_err(|e| model_err(e.to_string()))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| model_err(e.to_string()))?;
        let gpu = match options.provider {
            OrtProvider::Cpu => vec![],
            OrtProvider::Cuda => vec![ort::ep::CUDA::default().build().error_on_failure()],
            OrtProvider::TensorRt => vec![
                ort::ep::TensorRT::default().build().error_on_failure(),
                ort::ep::CUDA::default().build(),
            ],
        };
        if !gpu.is_empty() {
            builder = builder.with_execution_providers(gpu).map_err(|e| Error::Runtime {
        runtime: "ONNX Runtime",
                path: library.to_path_buf(),
                reason: format!(
                    "cannot start the {:?} execution provider ({e}); it needs the GPU build of ONNX Runtime and the NVIDIA libraries",
                    options.provider
                ),
            })?;
        }
        if options.intra_threads > 0 {
            builder = builder
                .with_intra_threads(options.intra_threads)
                .map_err(|e| model_err(e.to_string()))?;
        }
        let session = builder
            .commit_from_file(model)
            .map_err(|e| model_err(format!("not a valid ONNX model ({e})")))?;
        let (input_name, info) = read_model_info(&session).map_err(model_err)?;
        Ok(OrtBackend {
            session,
            input_name,
            info,
        })
    }

    /// Path-free constructor for callers that located files themselves.
    pub fn load_default(model: &Path) -> Result<OrtBackend> {
        let library: PathBuf = crate::assets::onnxruntime_library()?;
        Self::load(model, &library, &OrtOptions::default())
    }
}

/// The input's name and what the model declares.
fn read_model_info(session: &Session) -> std::result::Result<(String, ModelInfo), String> {
    let input = session.inputs().first().ok_or("the model has no inputs")?;
    let output = session.outputs().first().ok_or("the model has no outputs")?;
    let mut metadata = HashMap::new();
    if let Ok(meta) = session.metadata() {
        for key in meta.custom_keys().unwrap_or_default() {
            if let Some(value) = meta.custom(&key) {
                metadata.insert(key, value);
            }
        }
    }
    let in_shape: Vec<i64> = input
        .dtype()
        .tensor_shape()
        .map(|s| s.to_vec())
        .ok_or("the model's input is not a tensor")?;
    let out_shape: Vec<i64> = output
        .dtype()
        .tensor_shape()
        .map(|s| s.to_vec())
        .ok_or("the model's output is not a tensor")?;
    Ok((
        input.name().to_string(),
        ModelInfo::from_declared(&in_shape, &out_shape, metadata)?,
    ))
}

impl Backend for OrtBackend {
    fn name(&self) -> &str {
        "onnxruntime"
    }

    fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    fn infer_at(&mut self, input: &[f32], (h, w): (usize, usize), output: &mut Tensor) -> Result<()> {
        let tensor = TensorRef::from_array_view(([1, 3, h, w], input)).map_err(|e| Error::Inference(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => tensor])
            .map_err(|e| Error::Inference(e.to_string()))?;
        let mut parts = Vec::with_capacity(outputs.len());
        for i in 0..outputs.len() {
            let (shape, data) = outputs[i]
                .try_extract_tensor::<f32>()
                .map_err(|e| Error::Inference(format!("output is not an f32 tensor: {e}")))?;
            parts.push((shape.iter().map(|&d| d.max(0) as usize).collect(), data));
        }
        output.set_outputs(&parts).map_err(Error::Inference)
    }
}
