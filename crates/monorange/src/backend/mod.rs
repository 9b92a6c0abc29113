//! Inference runtimes behind one trait. A backend runs an image model with one NCHW
//! f32 input and hands back its first output tensor.

pub(crate) mod head;
mod onnx_fields;
mod onnx_meta;
mod onnxruntime;
mod openvino;
mod proto;
pub(crate) mod resize;
#[cfg(test)]
mod resize_parity;
mod sized;

use std::collections::HashMap;

pub use onnxruntime::{OrtBackend, OrtOptions, OrtProvider};
pub use openvino::{OvBackend, OvOptions, Precision};
pub use sized::SizedBackend;

use crate::error::Result;

named_enum! {
    /// Which inference runtime runs the detector.
    #[derive(Default)]
    pub enum BackendChoice("backend") {
        /// OpenVINO when it is installed (about twice as fast as ONNX Runtime on x86
        /// CPUs), else ONNX Runtime.
        #[default]
        Auto = "auto",
        /// OpenVINO on the CPU.
        OpenVino = "openvino" | "ov",
        /// ONNX Runtime on the CPU.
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

/// How to load a model.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Which runtime: `auto` resolves to OpenVINO when installed, else ONNX Runtime.
    pub choice: BackendChoice,
    /// Inference precision on OpenVINO.
    pub precision: Precision,
    /// Inference threads; 0 lets the runtime choose.
    pub threads: usize,
    /// Inferences in flight at once (OpenVINO); 0 or 1 for one at a time.
    pub requests: usize,
    /// Where compiled models and rewritten copies are kept between runs.
    pub cache_dir: Option<std::path::PathBuf>,
}

/// Loads a model on the chosen runtime (`auto` resolved first) at every input size
/// it can run at. ONNX Runtime runs this family of models in f32 only, so bf16 is
/// refused there rather than ignored.
pub fn load(model: &std::path::Path, options: &LoadOptions) -> Result<SizedBackend> {
    check_onnx(model)?;
    let choice = options.choice.resolve();
    if choice.ort_provider().is_some() && options.precision == Precision::Bf16 {
        return Err(crate::error::Error::setting(
            "detector.precision",
            format!("bf16 needs the openvino backend; {choice} runs this model in f32"),
        ));
    }
    let o = options.clone();
    let loader: sized::Loader = Box::new(move |file| load_one(file, choice, &o));
    let rewrites = options.cache_dir.as_ref().map(|d| d.join("models"));
    SizedBackend::load(model, loader, rewrites)
}

/// One model file, at its own size, on a resolved runtime.
fn load_one(model: &std::path::Path, choice: BackendChoice, o: &LoadOptions) -> Result<Box<dyn Backend>> {
    match choice.ort_provider() {
        None => Ok(Box::new(OvBackend::load(
            model,
            &crate::assets::openvino_library()?,
            &OvOptions {
                precision: o.precision,
                threads: o.threads,
                requests: o.requests,
                cache_dir: o.cache_dir.as_ref().map(|d| d.join("openvino")),
            },
        )?)),
        Some(provider) => Ok(Box::new(OrtBackend::load(
            model,
            &crate::assets::onnxruntime_library()?,
            &OrtOptions {
                intra_threads: o.threads,
                provider,
            },
        )?)),
    }
}

/// A dense f32 tensor: its shape and row-major data.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<f32>,
}

impl Tensor {
    /// Becomes the outputs of one inference, each a shape and its values. One output
    /// is copied as it is. Several are the levels of a cut detection head (see
    /// `backend::head`), each `[1, C, h, w]`: they are joined as `[1, C, sum of h x w]`, each
    /// channel's row holding the levels' rows in turn, as the export's own reshape
    /// and concatenation joined them.
    pub fn set_outputs(&mut self, parts: &[(Vec<usize>, &[f32])]) -> std::result::Result<(), String> {
        self.shape.clear();
        self.data.clear();
        match parts {
            [] => Err("the model gave no output".into()),
            [(shape, data)] => {
                self.shape.extend_from_slice(shape);
                self.data.extend_from_slice(data);
                Ok(())
            }
            _ => {
                let mut channels = None;
                let mut cells = Vec::with_capacity(parts.len());
                for (shape, data) in parts {
                    let &[1, c, h, w] = shape.as_slice() else {
                        return Err(format!("a head output has shape {shape:?}, not [1, C, h, w]"));
                    };
                    if *channels.get_or_insert(c) != c || data.len() != c * h * w {
                        return Err(format!(
                            "head outputs of {channels:?} and {c} channels ({shape:?}) do not join"
                        ));
                    }
                    cells.push(h * w);
                }
                let c = channels.unwrap_or(0);
                for row in 0..c {
                    for ((_, data), &n) in parts.iter().zip(&cells) {
                        self.data.extend_from_slice(&data[row * n..(row + 1) * n]);
                    }
                }
                self.shape.extend([1, c, cells.iter().sum()]);
                Ok(())
            }
        }
    }
}

/// What the model declares about itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// Input tensor shape `[N, C, H, W]`; dynamic dimensions already resolved.
    pub input_shape: [usize; 4],
    /// The input's height and width are dynamic: the runtime takes any size.
    pub dynamic_size: bool,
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
            dynamic_size: input[2] <= 0 || input[3] <= 0,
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

    /// The model's declared input and output shapes and metadata.
    fn model_info(&self) -> &ModelInfo;

    /// Runs the model on `input` (NCHW, the shape of `model_info().input_shape`)
    /// and writes the first output into `output`, reusing its allocation.
    fn infer(&mut self, input: &[f32], output: &mut Tensor) -> Result<()> {
        let hw = self.model_info().input_hw();
        self.infer_at(input, hw, output)
    }

    /// Runs the model on an input of `input_hw` (height, width) pixels: any size
    /// when [`Backend::resizable`], else the declared one.
    fn infer_at(&mut self, input: &[f32], input_hw: (usize, usize), output: &mut Tensor) -> Result<()>;

    /// Whether the model runs at input sizes other than its declared one.
    fn resizable(&self) -> bool {
        self.model_info().dynamic_size
    }

    /// Why the model runs at its declared size only, when it could not be made to
    /// run at others.
    fn note(&self) -> Option<&str> {
        None
    }

    /// How many inferences [`Backend::start`] may have running at once; with 1,
    /// callers use [`Backend::infer_at`].
    fn max_in_flight(&self) -> usize {
        1
    }

    /// Starts an inference and returns while it runs; [`Backend::finish`] collects
    /// the results in the order they were started. `input` may be reused at once.
    fn start(&mut self, _input: &[f32], _input_hw: (usize, usize)) -> Result<()> {
        Err(crate::error::Error::Inference(format!(
            "{} runs one inference at a time",
            self.name()
        )))
    }

    /// Waits for the oldest inference started and writes its first output.
    fn finish(&mut self, _output: &mut Tensor) -> Result<()> {
        Err(crate::error::Error::Inference("no inference is running".into()))
    }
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

    fn resizable(&self) -> bool {
        (**self).resizable()
    }

    fn note(&self) -> Option<&str> {
        (**self).note()
    }

    fn infer_at(&mut self, input: &[f32], input_hw: (usize, usize), output: &mut Tensor) -> Result<()> {
        (**self).infer_at(input, input_hw, output)
    }

    fn max_in_flight(&self) -> usize {
        (**self).max_in_flight()
    }

    fn start(&mut self, input: &[f32], input_hw: (usize, usize)) -> Result<()> {
        (**self).start(input, input_hw)
    }

    fn finish(&mut self, output: &mut Tensor) -> Result<()> {
        (**self).finish(output)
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
    fn head_levels_join_channel_by_channel_and_one_output_stays_as_it_is() {
        let (fine, coarse) = ([1.0, 2.0, 3.0, 4.0], [5.0, 6.0]);
        let mut t = Tensor::default();
        t.set_outputs(&[(vec![1, 2, 1, 2], &fine[..]), (vec![1, 2, 1, 1], &coarse[..])])
            .unwrap();
        assert_eq!(t.shape, [1, 2, 3]);
        assert_eq!(t.data, [1.0, 2.0, 5.0, 3.0, 4.0, 6.0]);
        t.set_outputs(&[(vec![1, 6], &[0.5; 6][..])]).unwrap();
        assert_eq!((t.shape.as_slice(), t.data.len()), (&[1, 6][..], 6));
        let err = t
            .set_outputs(&[(vec![1, 2, 1, 2], &fine[..]), (vec![1, 1, 1, 2], &coarse[..])])
            .unwrap_err();
        assert!(err.contains("do not join"), "{err}");
        assert!(t.set_outputs(&[]).is_err());
    }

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
        assert!(info.dynamic_size);
        assert_eq!(info.output_shape, vec![Some(1), Some(84), None]);
        let err = ModelInfo::from_declared(&[1, 3, 640], &[1], HashMap::new()).unwrap_err();
        assert!(err.contains("[1, 3, 640]"), "{err}");
        assert!(ModelInfo::from_declared(&[2, 3, 640, 640], &[1], HashMap::new()).is_err());
    }
}
