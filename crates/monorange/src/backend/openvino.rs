//! OpenVINO through the `openvino` crate, loading `libopenvino_c.so` at run time.
//! On CPUs with AVX-512 BF16 or AMX, OpenVINO runs in bf16 by default; the precision
//! is selectable because bf16 moves boxes and scores slightly (see the README).

use std::path::Path;

use openvino::{Core, DeviceType, ElementType, InferRequest, RwPropertyKey, Shape};

use super::onnx_meta::read_metadata;
use super::{Backend, ModelInfo, Tensor};
use crate::error::{Error, Result};

named_enum! {
    /// Inference precision on the CPU.
    #[derive(Default)]
    pub enum Precision("precision") {
        /// The runtime's choice: bf16 where the CPU has it, else f32.
        #[default]
        Auto = "auto",
        F32 = "f32",
        Bf16 = "bf16",
    }
}

/// Session settings.
#[derive(Debug, Clone, Default)]
pub struct OvOptions {
    pub precision: Precision,
    /// Threads for one inference; 0 lets OpenVINO choose.
    pub threads: usize,
}

pub struct OvBackend {
    // Field order is drop order: the request before the model before the core.
    request: InferRequest,
    _compiled: openvino::CompiledModel,
    _core: Core,
    info: ModelInfo,
    input_dims: Vec<i64>,
    /// The precision the compiled model reports.
    precision: String,
}

fn ov_err(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |reason| Error::Model {
        path: path.to_path_buf(),
        reason: crate::error::one_line(&reason),
    }
}

impl OvBackend {
    /// Loads an ONNX `model` with the OpenVINO C library at `library`.
    pub fn load(model: &Path, library: &Path, options: &OvOptions) -> Result<OvBackend> {
        if !library.exists() {
            return Err(Error::Runtime {
                runtime: "OpenVINO",
                path: library.to_path_buf(),
                reason: "file not found; run scripts/setup, or set MONORANGE_OPENVINO_LIB".into(),
            });
        }
        openvino_sys::library::load_from(library).map_err(|reason| Error::Runtime {
            runtime: "OpenVINO",
            path: library.to_path_buf(),
            reason: format!("cannot load it ({reason})"),
        })?;
        let model_err = ov_err(model);
        let bytes = std::fs::read(model).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => {
                model_err("file not found; run scripts/setup for the default model, or pass --model PATH".into())
            }
            _ => Error::io(model, e),
        })?;
        let metadata = read_metadata(&bytes);
        let mut core = Core::new().map_err(|e| Error::Runtime {
            runtime: "OpenVINO",
            path: library.to_path_buf(),
            reason: e.to_string(),
        })?;
        let cpu = DeviceType::CPU;
        let text = |e: openvino::InferenceError| e.to_string();
        if options.precision != Precision::Auto {
            core.set_property(&cpu, &RwPropertyKey::HintInferencePrecision, options.precision.as_str())
                .map_err(|e| model_err(text(e)))?;
        }
        core.set_property(&cpu, &RwPropertyKey::HintPerformanceMode, "LATENCY")
            .map_err(|e| model_err(text(e)))?;
        if options.threads > 0 {
            core.set_property(&cpu, &RwPropertyKey::InferenceNumThreads, &options.threads.to_string())
                .map_err(|e| model_err(text(e)))?;
        }
        let path_text = model
            .to_str()
            .ok_or_else(|| model_err("the path is not UTF-8".into()))?;
        let ov_model = core
            .read_model_from_file(path_text, "")
            .map_err(|e| model_err(format!("not a model OpenVINO can read ({e})")))?;
        let info = model_info(&ov_model, metadata).map_err(&model_err)?;
        let mut compiled = core.compile_model(&ov_model, cpu).map_err(|e| model_err(text(e)))?;
        let precision = compiled
            .get_property(&openvino::PropertyKey::Rw(RwPropertyKey::HintInferencePrecision))
            .map(|p| p.to_string())
            .unwrap_or_else(|_| "unknown".into());
        let request = compiled.create_infer_request().map_err(|e| model_err(text(e)))?;
        let input_dims: Vec<i64> = info.input_shape.iter().map(|&d| d as i64).collect();
        Ok(OvBackend {
            request,
            _compiled: compiled,
            _core: core,
            info,
            input_dims,
            precision,
        })
    }

    /// The inference precision the compiled model runs at, as OpenVINO names it.
    pub fn precision(&self) -> &str {
        &self.precision
    }
}

fn model_info(
    model: &openvino::Model,
    metadata: std::collections::HashMap<String, String>,
) -> std::result::Result<ModelInfo, String> {
    let shape_of = |node: openvino::Node| -> std::result::Result<Vec<i64>, String> {
        let ps = node.get_partial_shape().map_err(|e| e.to_string())?;
        Ok(ps
            .get_dimensions()
            .iter()
            .map(|d| if d.is_dynamic() { -1 } else { d.get_min() })
            .collect())
    };
    let input = shape_of(
        model
            .get_input_by_index(0)
            .map_err(|e| format!("the model has no inputs ({e})"))?,
    )?;
    let output = shape_of(
        model
            .get_output_by_index(0)
            .map_err(|e| format!("the model has no outputs ({e})"))?,
    )?;
    ModelInfo::from_declared(&input, &output, metadata)
}

impl Backend for OvBackend {
    fn name(&self) -> &str {
        "openvino"
    }

    fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    fn infer(&mut self, input: &[f32], output: &mut Tensor) -> Result<()> {
        let err = |e: openvino::InferenceError| Error::Inference(e.to_string());
        let mut tensor = self.request.get_input_tensor().map_err(err)?;
        if tensor.get_shape().map_err(err)?.get_dimensions() != self.input_dims.as_slice() {
            let shape = Shape::new(&self.input_dims).map_err(err)?;
            tensor = openvino::Tensor::new(ElementType::F32, &shape).map_err(err)?;
            self.request.set_input_tensor(&tensor).map_err(err)?;
        }
        let dst = tensor.get_data_mut::<f32>().map_err(err)?;
        if dst.len() != input.len() {
            return Err(Error::Inference(format!(
                "input has {} values, the model takes {}",
                input.len(),
                dst.len()
            )));
        }
        dst.copy_from_slice(input);
        self.request.infer().map_err(err)?;
        let out = self.request.get_output_tensor_by_index(0).map_err(err)?;
        let shape = out.get_shape().map_err(err)?;
        output.shape.clear();
        output
            .shape
            .extend(shape.get_dimensions().iter().map(|&d| d.max(0) as usize));
        output.data.clear();
        output.data.extend_from_slice(out.get_data::<f32>().map_err(err)?);
        Ok(())
    }
}
