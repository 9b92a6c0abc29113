//! Object detection: a `Detector` trait, and a YOLO detector that runs any backend.
//!
//! The YOLO detector is three pure steps around one inference: letterbox (with its
//! own inverse transform), `decode` for the model's output layout, class-aware NMS.

pub(crate) mod classes;
pub(crate) mod decode;
#[cfg(test)]
mod head_parity;
pub(crate) mod input_size;
pub(crate) mod layout;
pub(crate) mod letterbox;
pub(crate) mod nms;
pub(crate) mod riders;
pub(crate) mod timing;

use std::sync::Arc;

use crate::backend::{Backend, Tensor};
use crate::error::{Error, Result};
use crate::frame::Detection;
use crate::frame::Frame;
pub use decode::decode;
pub use input_size::InputSize;
pub use layout::OutputLayout;
pub use letterbox::{LetterboxTransform, Letterboxer};
pub use nms::nms;
pub use riders::{merge_riders, CYCLIST, MOTORCYCLIST};
pub use timing::DetectorTiming;

/// Finds objects in a frame. A detector is split at its pre-processing, so that a
/// threaded schedule can letterbox the next frame on another thread while this one
/// is in inference; [`Detector::detect`] runs both halves in turn.
pub trait Detector: Send {
    /// A pre-processor for this detector's input, to be moved to another thread.
    fn preprocessor(&self) -> Letterboxer;

    /// Inference and post-processing of an input prepared by the pre-processor.
    fn detect_prepared(&mut self, input: &[f32], transform: &LetterboxTransform) -> Result<Vec<Detection>>;

    /// Pre-processing, inference and post-processing of one frame.
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        let mut letterboxer = self.preprocessor();
        let transform = letterboxer.apply(&frame.image)?;
        self.detect_prepared(&letterboxer.tensor, &transform)
    }

    /// How many prepared inputs [`Detector::submit`] keeps in flight.
    fn max_in_flight(&self) -> usize {
        1
    }

    /// Starts a prepared input (which may be reused at once). Returns the detections
    /// of the oldest input in flight once [`Detector::max_in_flight`] are running;
    /// with one in flight, those of this input.
    fn submit(&mut self, input: &[f32], transform: &LetterboxTransform) -> Result<Option<Vec<Detection>>> {
        self.detect_prepared(input, transform).map(Some)
    }

    /// The detections of the oldest input still in flight, `None` when none is.
    fn drain_one(&mut self) -> Result<Option<Vec<Detection>>> {
        Ok(None)
    }

    /// What the user should know about how this detector runs (a model that runs
    /// at its own input size only, and why).
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
}

/// Thresholds and the class filter.
#[derive(Debug, Clone)]
pub struct DetectorConfig {
    /// Minimum score a box needs, 0..1.
    pub conf: f64,
    /// IoU above which NMS drops the lower-scoring of two same-class boxes.
    pub iou: f64,
    /// Class names to keep; `None` keeps every class.
    pub classes: Option<Vec<String>>,
    /// At most this many boxes per frame.
    pub max_detections: usize,
    /// The network input size, for models that run at more than one.
    pub imgsz: InputSize,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            conf: 0.25,
            iou: 0.45,
            classes: Some(classes::DEFAULT_ROAD_USERS.iter().map(|s| s.to_string()).collect()),
            max_detections: 300,
            imgsz: InputSize::default(),
        }
    }
}

/// A YOLO-family detector on any backend.
pub struct YoloDetector<B: Backend> {
    backend: B,
    layout: OutputLayout,
    names: Vec<Arc<str>>,
    keep: Vec<bool>,
    config: DetectorConfig,
    letterboxer: Letterboxer,
    output: Tensor,
    /// Transforms of the inputs in flight, oldest first.
    in_flight: std::collections::VecDeque<LetterboxTransform>,
}

impl<B: Backend> YoloDetector<B> {
    /// Wraps a loaded model. Class names come from the model's `names` metadata, or
    /// COCO-80 when it has none and scores 80 classes. `model_label` names the model
    /// in errors.
    pub fn new(backend: B, config: DetectorConfig, model_label: &str) -> Result<Self> {
        let info = backend.model_info().clone();
        let model_err = |reason: String| Error::Model {
            path: model_label.into(),
            reason,
        };
        let meta_names = info.metadata.get("names").and_then(|s| classes::parse_names(s));
        let declared: Option<Vec<usize>> = info.output_shape.iter().copied().collect();
        let layout = match &declared {
            Some(shape) => OutputLayout::from_shape(shape, meta_names.as_ref().map(Vec::len)).map_err(model_err)?,
            // Dynamic output dimensions: learn the layout from the first inference.
            None => OutputLayout::EndToEnd,
        };
        let names: Vec<Arc<str>> = match (meta_names, layout.num_classes()) {
            (Some(n), _) => n.into_iter().map(Arc::from).collect(),
            (None, Some(80)) | (None, None) => classes::COCO80.iter().map(|s| Arc::from(*s)).collect(),
            (None, Some(c)) => (0..c).map(|i| Arc::from(format!("class{i}"))).collect(),
        };
        if let Some(wanted) = &config.classes {
            let unknown: Vec<&String> = wanted
                .iter()
                .filter(|w| !names.iter().any(|n| &**n == w.as_str()))
                .collect();
            if !unknown.is_empty() {
                return Err(Error::setting(
                    "detector.classes",
                    format!(
                        "{unknown:?} are not classes of the model {model_label}; it knows: {}",
                        names.iter().map(|n| &**n).collect::<Vec<_>>().join(", ")
                    ),
                ));
            }
        }
        let keep = names
            .iter()
            .map(|n| config.classes.as_ref().is_none_or(|w| w.iter().any(|c| c == &**n)))
            .collect();
        let (h, w) = info.input_hw();
        let letterboxer = if backend.resizable() {
            Letterboxer::from_imgsz(config.imgsz)
        } else {
            Letterboxer::new(w as u32, h as u32)
        };
        let mut detector = YoloDetector {
            backend,
            layout,
            names,
            keep,
            config,
            letterboxer,
            output: Tensor::default(),
            in_flight: Default::default(),
        };
        if declared.is_none() {
            detector.learn_layout(model_label)?;
        }
        Ok(detector)
    }

    /// For models with dynamic output shapes: one inference on a blank input.
    fn learn_layout(&mut self, model_label: &str) -> Result<()> {
        self.infer()?;
        self.layout =
            OutputLayout::from_shape(&self.output.shape, Some(self.names.len())).map_err(|reason| Error::Model {
                path: model_label.into(),
                reason,
            })?;
        Ok(())
    }

    /// The output layout the model was found to have.
    pub fn layout(&self) -> OutputLayout {
        self.layout
    }

    /// Class names by id.
    pub fn class_names(&self) -> &[Arc<str>] {
        &self.names
    }

    /// The runtime backend.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// Letterboxes the frame into the detector's input buffer.
    pub fn preprocess(&mut self, frame: &Frame) -> Result<LetterboxTransform> {
        self.letterboxer.apply(&frame.image)
    }

    /// Runs the model on the prepared input.
    pub fn infer(&mut self) -> Result<()> {
        let (w, h) = self.letterboxer.dst_size();
        self.backend
            .infer_at(&self.letterboxer.tensor, (h as usize, w as usize), &mut self.output)
    }

    /// Decodes the last output, applies NMS, and maps boxes to the original frame.
    pub fn postprocess(&self, transform: &LetterboxTransform) -> Result<Vec<Detection>> {
        let keep = |c: usize| self.keep.get(c).copied().unwrap_or(false);
        let (data, shape, conf) = (&self.output.data, &self.output.shape, self.config.conf as f32);
        let candidates = match self.layout {
            // A rewritten model's head, cut before its decoding (see `backend::head`).
            OutputLayout::ChannelsFirst { num_classes } if shape.get(1) == Some(&decode::head_rows(num_classes)) => {
                let input_hw = (transform.dst_height as usize, transform.dst_width as usize);
                decode::decode_heads(data, shape, num_classes, input_hw, conf, &keep)
            }
            layout => decode::decode(layout, data, shape, conf, &keep),
        }
        .map_err(Error::Inference)?;
        let kept = if self.layout == OutputLayout::EndToEnd {
            let mut c = candidates;
            c.truncate(self.config.max_detections);
            c
        } else {
            nms::nms(candidates, self.config.iou as f32, self.config.max_detections)
        };
        Ok(kept
            .into_iter()
            .map(|c| Detection {
                bbox: transform.to_original(&c.bbox),
                score: c.score,
                class_id: c.class_id,
                class_name: self
                    .names
                    .get(c.class_id)
                    .cloned()
                    .unwrap_or_else(|| Arc::from("unknown")),
            })
            .filter(|d| d.bbox.area_px() > 0.0)
            .collect())
    }
}

impl<B: Backend> Detector for YoloDetector<B> {
    fn preprocessor(&self) -> Letterboxer {
        Letterboxer::from_imgsz(self.letterboxer.imgsz())
    }

    fn detect_prepared(&mut self, input: &[f32], transform: &LetterboxTransform) -> Result<Vec<Detection>> {
        self.backend.infer_at(input, transform.input_hw(), &mut self.output)?;
        self.postprocess(transform)
    }

    fn max_in_flight(&self) -> usize {
        self.backend.max_in_flight()
    }

    fn submit(&mut self, input: &[f32], transform: &LetterboxTransform) -> Result<Option<Vec<Detection>>> {
        if self.backend.max_in_flight() <= 1 {
            return self.detect_prepared(input, transform).map(Some);
        }
        self.backend.start(input, transform.input_hw())?;
        self.in_flight.push_back(*transform);
        if self.in_flight.len() < self.backend.max_in_flight() {
            return Ok(None);
        }
        self.drain_one()
    }

    fn drain_one(&mut self) -> Result<Option<Vec<Detection>>> {
        let Some(transform) = self.in_flight.pop_front() else {
            return Ok(None);
        };
        self.backend.finish(&mut self.output)?;
        self.postprocess(&transform).map(Some)
    }

    fn notes(&self) -> Vec<String> {
        self.backend.note().map(str::to_string).into_iter().collect()
    }

    /// Uses the detector's own input buffer: no allocation per frame.
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        let t = self.preprocess(frame)?;
        self.infer()?;
        self.postprocess(&t)
    }
}
