//! Inference runtimes behind one trait. A backend runs an image model with one NCHW
//! f32 input and hands back its first output tensor.

mod onnx_meta;
mod onnxruntime;
mod openvino;

use std::collections::HashMap;

pub use onnxruntime::{OrtBackend, OrtOptions, OrtProvider};
pub use openvino::{OvBackend, OvOptions, Precision};

use crate::error::Result;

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
}
