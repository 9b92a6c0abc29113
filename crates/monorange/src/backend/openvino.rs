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
        /// 32-bit floats throughout.
        F32 = "f32",
        /// bfloat16 where the CPU has it (AMX, AVX-512 BF16): about twice as fast.
        Bf16 = "bf16",
    }
}

/// Session settings.
#[derive(Debug, Clone, Default)]
pub struct OvOptions {
    /// Inference precision.
    pub precision: Precision,
    /// Threads for all inferences together; 0 lets OpenVINO choose.
    pub threads: usize,
    /// Inferences in flight at once: 0 or 1 for the LATENCY hint (one request, every
    /// thread on it), more for the THROUGHPUT hint with a stream per request, up to
    /// one per core.
    pub requests: usize,
    /// Where OpenVINO keeps compiled models, so that a second start does not
    /// compile again.
    pub cache_dir: Option<std::path::PathBuf>,
}

/// A model compiled by OpenVINO for the CPU.
pub struct OvBackend {
    // Field order is drop order: the requests before the model before the core.
    requests: Vec<InferRequest>,
    /// Requests started and not yet finished, oldest first.
    running: std::collections::VecDeque<usize>,
    _compiled: openvino::CompiledModel,
    _core: Core,
    info: ModelInfo,
    /// The precision the compiled model reports.
    precision: String,
    /// Outputs of the model: one, or a cut head's levels.
    outputs: usize,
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
        // The bytes are read for the metadata only and go before the model compiles.
        let metadata = read_metadata(&std::fs::read(model).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => {
                model_err("file not found; run scripts/setup for the default model, or pass --model PATH".into())
            }
            _ => Error::io(model, e),
        })?);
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
        let requests = options.requests.max(1);
        let mode = if requests > 1 { "THROUGHPUT" } else { "LATENCY" };
        core.set_property(&cpu, &RwPropertyKey::HintPerformanceMode, mode)
            .map_err(|e| model_err(text(e)))?;
        if requests > 1 {
            // A stream per core at most; requests beyond the streams wait inside
            // OpenVINO, so that a stream that finishes starts the next frame at once
            // instead of idling while the engine takes its result.
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let streams = requests.min(cores.max(1));
            core.set_property(&cpu, &RwPropertyKey::NumStreams, &streams.to_string())
                .map_err(|e| model_err(text(e)))?;
        }
        if let Some(dir) = options.cache_dir.as_ref().and_then(|d| d.to_str()) {
            // A cache that cannot be written only costs start-up time.
            if std::fs::create_dir_all(dir).is_ok() {
                core.set_property(&cpu, &RwPropertyKey::CacheDir, dir)
                    .map_err(|e| model_err(text(e)))?;
            }
        }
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
        let outputs = ov_model.get_outputs_len().map_err(|e| model_err(text(e)))?;
        let mut compiled = core.compile_model(&ov_model, cpu).map_err(|e| model_err(text(e)))?;
        let precision = compiled
            .get_property(&openvino::PropertyKey::Rw(RwPropertyKey::HintInferencePrecision))
            .map(|p| p.to_string())
            .unwrap_or_else(|_| "unknown".into());
        let requests = (0..requests)
            .map(|_| compiled.create_infer_request().map_err(|e| model_err(text(e))))
            .collect::<Result<Vec<_>>>()?;
        Ok(OvBackend {
            requests,
            running: Default::default(),
            _compiled: compiled,
            _core: core,
            info,
            precision,
            outputs,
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

fn inference_err(e: openvino::InferenceError) -> Error {
    Error::Inference(e.to_string())
}

/// Copies `input` into the request's input tensor, of shape [1, 3, h, w].
fn fill_input(request: &mut InferRequest, input: &[f32], (h, w): (usize, usize)) -> Result<()> {
    let dims = [1, 3, h as i64, w as i64];
    let mut tensor = request.get_input_tensor().map_err(inference_err)?;
    if tensor.get_shape().map_err(inference_err)?.get_dimensions() != dims.as_slice() {
        let shape = Shape::new(&dims).map_err(inference_err)?;
        tensor = openvino::Tensor::new(ElementType::F32, &shape).map_err(inference_err)?;
        request.set_input_tensor(&tensor).map_err(inference_err)?;
    }
    let dst = tensor.get_data_mut::<f32>().map_err(inference_err)?;
    if dst.len() != input.len() {
        return Err(Error::Inference(format!(
            "input has {} values, a {h}x{w} input takes {}",
            input.len(),
            dst.len()
        )));
    }
    dst.copy_from_slice(input);
    Ok(())
}

fn read_output(request: &InferRequest, outputs: usize, output: &mut Tensor) -> Result<()> {
    let tensors = (0..outputs)
        .map(|i| request.get_output_tensor_by_index(i).map_err(inference_err))
        .collect::<Result<Vec<_>>>()?;
    let mut parts = Vec::with_capacity(outputs);
    for t in &tensors {
        let shape = t.get_shape().map_err(inference_err)?;
        let dims = shape.get_dimensions().iter().map(|&d| d.max(0) as usize).collect();
        parts.push((dims, t.get_data::<f32>().map_err(inference_err)?));
    }
    output.set_outputs(&parts).map_err(Error::Inference)
}

impl Backend for OvBackend {
    fn name(&self) -> &str {
        "openvino"
    }

    fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    fn infer_at(&mut self, input: &[f32], input_hw: (usize, usize), output: &mut Tensor) -> Result<()> {
        self.start(input, input_hw)?;
        self.finish(output)
    }

    fn max_in_flight(&self) -> usize {
        self.requests.len()
    }

    fn start(&mut self, input: &[f32], input_hw: (usize, usize)) -> Result<()> {
        let n = self.requests.len();
        if self.running.len() >= n {
            return Err(Error::Inference(format!("all {n} inference requests are running")));
        }
        // Requests are used in turn, so the next free one follows the newest.
        let index = self.running.back().map_or(0, |&last| (last + 1) % n);
        let request = &mut self.requests[index];
        fill_input(request, input, input_hw)?;
        request.infer_async().map_err(inference_err)?;
        self.running.push_back(index);
        Ok(())
    }

    fn finish(&mut self, output: &mut Tensor) -> Result<()> {
        let index = self
            .running
            .pop_front()
            .ok_or_else(|| Error::Inference("no inference is running".into()))?;
        let request = &mut self.requests[index];
        // No inference of this model takes a minute; one that does has hung.
        request.wait(60_000).map_err(inference_err)?;
        read_output(request, self.outputs, output)
    }
}
