//! Inference runtimes behind one trait. A backend runs an image model with one NCHW
//! f32 input and hands back its first output tensor.

mod onnx_meta;
mod onnxruntime;
mod openvino;

use std::collections::HashMap;

pub use onnxruntime::{OrtBackend, OrtOptions, OrtProvider};
pub use openvino::{OvBackend, OvOptions, Precision};

use crate::error::Result;

named_enum! {
    /// Which inference runtime runs the detector.
    #[derive(Default)]
    pub enum BackendChoice("backend") {
        /// OpenVINO when it is installed (about twice as fast as ONNX Runtime on x86
        /// CPUs), else ONNX Runtime.
        #[default]
        Auto = "auto",
        OpenVino = "openvino" | "ov",
        OnnxRuntime = "onnxruntime" | "ort",
        /// ONNX Runtime with its CUDA execution provider (GPU builds only).
        Cuda = "cuda",
        /// ONNX Runtime with its TensorRT execution provider (GPU builds only).
        TensorRt = "tensorrt" | "trt",
    }
}

impl BackendChoice {
    /// `auto` made concrete: OpenVINO where its runtime is installed.
    pub fn resolve(self) -> BackendChoice {
        match self {
            BackendChoice::Auto if crate::assets::openvino_library().is_ok_and(|p| p.exists()) => {
                BackendChoice::OpenVino
            }
            BackendChoice::Auto => BackendChoice::OnnxRuntime,
            other => other,
        }
    }

    /// The ONNX Runtime execution provider, for the choices that run on ONNX Runtime.
    pub fn ort_provider(self) -> Option<OrtProvider> {
        match self {
            BackendChoice::OnnxRuntime => Some(OrtProvider::Cpu),
            BackendChoice::Cuda => Some(OrtProvider::Cuda),
            BackendChoice::TensorRt => Some(OrtProvider::TensorRt),
            BackendChoice::Auto | BackendChoice::OpenVino => None,
        }
    }
}

/// Loads a model on the chosen runtime (`auto` resolved first). ONNX Runtime runs
/// this family of models in f32 only, so bf16 is refused there rather than ignored.
pub fn load(
    model: &std::path::Path,
    choice: BackendChoice,
    precision: Precision,
    threads: usize,
) -> Result<Box<dyn Backend>> {
    check_onnx(model)?;
    let choice = choice.resolve();
    match choice.ort_provider() {
        None => Ok(Box::new(OvBackend::load(
            model,
            &crate::assets::openvino_library()?,
            &OvOptions { precision, threads },
        )?)),
        Some(provider) => {
            if precision == Precision::Bf16 {
                return Err(crate::error::Error::setting(
                    "detector.precision",
                    format!("bf16 needs the openvino backend; {choice} runs this model in f32"),
                ));
            }
            Ok(Box::new(OrtBackend::load(
                model,
                &crate::assets::onnxruntime_library()?,
                &OrtOptions {
                    intra_threads: threads,
                    provider,
                },
            )?))
        }
    }
}

/// A dense f32 tensor: its shape and row-major data.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// What the model declares about itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// Input tensor shape `[N, C, H, W]`; dynamic dimensions already resolved.
    pub input_shape: [usize; 4],
    /// Declared output shape; `None` marks a dynamic dimension.
    pub output_shape: Vec<Option<usize>>,
    /// Custom metadata (Ultralytics exports carry `names`, `imgsz`, `stride`, ...).
    pub metadata: HashMap<String, String>,
}

impl ModelInfo {
    /// From the shapes a runtime declares (a dynamic dimension is negative) and the
    /// model's metadata. Dynamic input dimensions are resolved: batch 1, 3 channels,
    /// and the size from Ultralytics' `imgsz` (640 x 640 without it).
    pub fn from_declared(
        input: &[i64],
        output: &[i64],
        metadata: HashMap<String, String>,
    ) -> std::result::Result<ModelInfo, String> {
        if input.len() != 4 {
            return Err(format!("expected an image input [N, 3, H, W], got shape {input:?}"));
        }
        let (meta_h, meta_w) = metadata.get("imgsz").and_then(|s| parse_imgsz(s)).unwrap_or((640, 640));
        let dim = |v: i64, fallback: usize| if v > 0 { v as usize } else { fallback };
        let input_shape = [
            dim(input[0], 1),
            dim(input[1], 3),
            dim(input[2], meta_h),
            dim(input[3], meta_w),
        ];
        if input_shape[0] != 1 || input_shape[1] != 3 {
            return Err(format!(
                "expected an input of batch 1 with 3 channels, got shape {input:?}"
            ));
        }
        Ok(ModelInfo {
            input_shape,
            output_shape: output.iter().map(|&d| (d > 0).then_some(d as usize)).collect(),
            metadata,
        })
    }

    /// Input height and width in pixels.
    pub fn input_hw(&self) -> (usize, usize) {
        (self.input_shape[2], self.input_shape[3])
    }
}

/// One inference runtime with a loaded model.
pub trait Backend: Send {
    /// Short name for logs and reports, such as `onnxruntime`.
    fn name(&self) -> &str;

    fn model_info(&self) -> &ModelInfo;

    /// Runs the model on `input` (NCHW, the shape of `model_info().input_shape`)
    /// and writes the first output into `output`, reusing its allocation.
    fn infer(&mut self, input: &[f32], output: &mut Tensor) -> Result<()>;
}

/// A backend chosen at run time.
impl Backend for Box<dyn Backend> {
    fn name(&self) -> &str {
        (**self).name()
    }

    fn model_info(&self) -> &ModelInfo {
        (**self).model_info()
    }

    fn infer(&mut self, input: &[f32], output: &mut Tensor) -> Result<()> {
        (**self).infer(input, output)
    }
}

/// An ONNX file is a protobuf `ModelProto` whose first field is `ir_version` (tag
/// 0x08): anything else is refused before a runtime tries and fails at length.
fn check_onnx(model: &std::path::Path) -> Result<()> {
    use std::io::Read;
    let mut first = [0u8; 1];
    let read = std::fs::File::open(model).and_then(|mut f| f.read(&mut first));
    match read {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(crate::error::Error::Model {
            path: model.to_path_buf(),
            reason: "file not found; run scripts/setup for the default model, or name another".into(),
        }),
        Err(e) => Err(crate::error::Error::io(model, e)),
        Ok(n) if n == 0 || first[0] != 0x08 => Err(crate::error::Error::Model {
            path: model.to_path_buf(),
            reason: "not an ONNX model (an ONNX file starts with its IR version)".into(),
        }),
        Ok(_) => Ok(()),
    }
}

/// Parses Ultralytics' `imgsz` metadata: `[640, 640]` or `640`.
pub fn parse_imgsz(text: &str) -> Option<(usize, usize)> {
    let nums: Vec<usize> = text
        .trim_matches(|c| c == '[' || c == ']' || c == '(' || c == ')')
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    match nums.as_slice() {
        [s] => Some((*s, *s)),
        [h, w] => Some((*h, *w)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imgsz_forms() {
        assert_eq!(parse_imgsz("[640, 640]"), Some((640, 640)));
        assert_eq!(parse_imgsz("[384, 640]"), Some((384, 640)));
        assert_eq!(parse_imgsz("512"), Some((512, 512)));
        assert_eq!(parse_imgsz("x"), None);
    }

    #[test]
    fn declared_shapes_resolve_dynamic_dimensions_and_refuse_non_images() {
        let meta: HashMap<String, String> = [("imgsz".to_string(), "[384, 640]".to_string())].into();
        let info = ModelInfo::from_declared(&[-1, 3, -1, -1], &[1, 84, -1], meta).unwrap();
        assert_eq!(info.input_shape, [1, 3, 384, 640]);
        assert_eq!(info.output_shape, vec![Some(1), Some(84), None]);
        let err = ModelInfo::from_declared(&[1, 3, 640], &[1], HashMap::new()).unwrap_err();
        assert!(err.contains("[1, 3, 640]"), "{err}");
        assert!(ModelInfo::from_declared(&[2, 3, 640, 640], &[1], HashMap::new()).is_err());
    }
}
