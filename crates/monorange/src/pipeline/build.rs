//! From settings to stages: the one place that knows how they are coupled (the
//! detector's threshold under tracking, class sizes for the estimator, the lane for
//! descriptions, which runtime `auto` means).

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::{Measure, Pipeline};
use crate::backend::{self, LoadOptions, SizedBackend};
use crate::camera::{Camera, CameraModel};
use crate::describe::prompt::DEFAULT_TEMPLATE;
use crate::describe::worker::DescribeStage;
use crate::describe::{VlmClient, VlmConfig};
use crate::detect::{Detector, YoloDetector};
use crate::distance::{EstimatorName, EstimatorSpec};
use crate::error::{Error, Result};
use crate::self_calibrate::SelfCalibration;
use crate::settings::{
    CameraSettings, DescribeSettings, DetectorSettings, OutputSettings, Schedule, Settings, TrackingSettings,
};
use crate::sink::{AnnotatedDir, JsonLines, Outputs, Sink, Unopened, VideoEncoder};
use crate::source::Input;
use crate::track::{ByteTracker, EgoSpeed, TrackerConfig, TrackingStage, WarningConfig};

const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mkv", "mov", "avi", "webm", "m4v"];

/// Loads the detector the settings name: the model (the installed default unless
/// given) on its runtime, with its thresholds, class filter and input size, one
/// inference in flight unless `requests` says more.
pub fn load_detector(settings: &DetectorSettings) -> Result<YoloDetector<SizedBackend>> {
    load_detector_cached(settings, crate::assets::cache_dir())
}

/// The same, with compiled and rewritten models kept in `cache_dir`.
pub fn load_detector_cached(
    settings: &DetectorSettings,
    cache_dir: Option<PathBuf>,
) -> Result<YoloDetector<SizedBackend>> {
    let model = match &settings.model {
        Some(p) => p.clone(),
        None => crate::assets::default_model()?,
    };
    let options = LoadOptions {
        choice: settings.backend,
        precision: settings.precision,
        threads: settings.threads,
        requests: settings.requests_in_flight(),
        cache_dir,
    };
    let backend = backend::load(&model, &options)?;
    YoloDetector::new(backend, settings.config(), &model.display().to_string())
}

/// A pipeline from settings, with optional parts of the caller's own.
pub struct PipelineBuilder {
    settings: Settings,
    detector: Option<Box<dyn Detector>>,
    sinks: Vec<Box<dyn Sink + Send>>,
}

impl PipelineBuilder {
    pub fn new(settings: &Settings) -> Self {
        PipelineBuilder {
            settings: settings.clone(),
            detector: None,
            sinks: Vec::new(),
        }
    }

    /// Uses this detector instead of loading the one the settings name. It should
    /// keep boxes down to the score [`PipelineBuilder::detector_conf`] says.
    pub fn with_detector(mut self, detector: Box<dyn Detector>) -> Self {
        self.detector = Some(detector);
        self
    }

    /// Another sink, after those of the output settings.
    pub fn with_sink(mut self, sink: Box<dyn Sink + Send>) -> Self {
        self.sinks.push(sink);
        self
    }

    /// The score the detector must keep boxes down to: tracking's second pass takes
    /// low-score boxes, and the tracking stage drops the untracked ones again.
    pub fn detector_conf(settings: &Settings) -> f64 {
        if settings.tracking.enabled {
            settings
                .detector
                .conf
                .min(f64::from(TrackerConfig::default().low_score))
        } else {
            settings.detector.conf
        }
    }

    /// Tunes `auto` settings for a run over these inputs: two inferences in flight
    /// where frames queue up for the detector (recorded inputs on the threaded
    /// schedule: 28 % more frames per second at 384x640 on two cores), one for
    /// cameras and real-time runs, where a second request would hold each frame's
    /// result back until the next frame arrives.
    pub fn for_inputs(mut self, inputs: &[Input]) -> Self {
        let s = &mut self.settings;
        let recorded = !inputs.iter().any(|i| matches!(i, Input::Camera(_)));
        if s.detector.requests == 0 && recorded && s.run.schedule == Schedule::Threaded && !s.run.realtime {
            s.detector.requests = 2;
        }
        self
    }

    pub fn build(self) -> Result<Pipeline> {
        let s = &self.settings;
        s.validate()?;
        let camera = camera_model(&s.camera)?;
        let mount_height_known = matches!(&camera, CameraModel::Calibrated(c) if c.mount_height_m.is_some());
        if s.distance.estimator == EstimatorSpec::Named(EstimatorName::Ground) && !mount_height_known {
            return Err(Error::setting(
                "distance.estimator",
                "ground needs the camera's height above the road: a camera file with mount_height_m",
            ));
        }
        let estimator = s.distance.estimator.build(&s.distance.class_sizes())?;
        let tracking = s
            .tracking
            .enabled
            .then(|| tracking_stage(&s.tracking, s.detector.conf))
            .transpose()?;
        let describing = describe_stage(&s.describe, &s.tracking)?;
        let mut outputs = output_sinks(&s.output)?;
        for sink in self.sinks {
            outputs.push(sink);
        }
        let detector = match self.detector {
            Some(d) => d,
            None => {
                let mut detector_settings = s.detector.clone();
                detector_settings.conf = Self::detector_conf(s);
                Box::new(load_detector(&detector_settings)?)
            }
        };
        let letterboxer = detector.preprocessor();
        Ok(Pipeline {
            measure: Measure {
                detector,
                estimator,
                camera,
                self_calibration: self.settings.camera.self_calibrate.then(SelfCalibration::new),
                tracking,
                describing,
            },
            letterboxer,
            outputs,
            settings: self.settings,
            stop: Default::default(),
            process_latencies: Default::default(),
        })
    }
}

/// The camera the settings name: a file, or a field of view.
pub fn camera_model(s: &CameraSettings) -> Result<CameraModel> {
    Ok(match &s.file {
        Some(path) => CameraModel::Calibrated(Camera::from_file(path)?),
        None => {
            // Check the field of view now rather than on the first frame.
            CameraModel::FieldOfView {
                hfov_deg: crate::camera::check_hfov_deg(s.hfov_deg)?,
            }
        }
    })
}

fn ego_speed(s: &TrackingSettings) -> Result<EgoSpeed> {
    Ok(match (&s.ego_speed_csv, s.ego_speed_kmh) {
        (Some(csv), _) => EgoSpeed::from_csv(csv)?,
        (None, Some(kmh)) => EgoSpeed::Constant { mps: kmh / 3.6 },
        (None, None) => EgoSpeed::Unknown,
    })
}

fn tracking_stage(s: &TrackingSettings, shown_conf: f64) -> Result<TrackingStage> {
    let tracker = ByteTracker::new(TrackerConfig {
        max_age_s: s.max_age_s,
        ..TrackerConfig::default()
    });
    let warnings = WarningConfig {
        lane_width_m: s.lane_width_m,
        fcw_ttc_s: s.fcw_ttc_s,
        min_headway_s: s.min_headway_s,
    };
    Ok(TrackingStage::new(Box::new(tracker), warnings, ego_speed(s)?).with_min_untracked_score(shown_conf as f32))
}

/// The client of the model the settings name, if any.
pub fn vlm_client(s: &DescribeSettings) -> Result<Option<VlmClient>> {
    let Some(url) = &s.vlm else { return Ok(None) };
    let mut config = VlmConfig::new(url, s.vlm_api, &s.vlm_model);
    config.timeout = Duration::from_secs_f64(s.vlm_timeout_s);
    config.retries = s.vlm_retries;
    Ok(Some(VlmClient::new(config)?))
}

/// The prompt template the settings name, or the built-in one.
pub fn prompt_template(s: &DescribeSettings) -> Result<String> {
    match &s.prompt {
        Some(p) => std::fs::read_to_string(p).map_err(|e| Error::io(p, e)),
        None => Ok(DEFAULT_TEMPLATE.to_string()),
    }
}

fn describe_stage(s: &DescribeSettings, tracking: &TrackingSettings) -> Result<Option<DescribeStage>> {
    let Some(every_s) = s.every_s else {
        if s.vlm.is_some() {
            return Err(Error::setting(
                "describe.vlm",
                "a model in a run needs describe.every_s, how often to describe a frame",
            ));
        }
        return Ok(None);
    };
    let stage = DescribeStage::new(every_s, vlm_client(s)?, prompt_template(s)?)
        .with_ego_speed(tracking.ego_speed_kmh.map(|k| k / 3.6))
        .with_lane_width(tracking.lane_width_m);
    Ok(Some(stage))
}

fn is_video_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The outputs the settings name. One that cannot be opened is reported when the
/// first frame comes, and the others go on; when none of them can be opened, the run
/// would write nothing, so that is an error now.
fn output_sinks(s: &OutputSettings) -> Result<Outputs> {
    let mut opened: Vec<Result<Box<dyn Sink + Send>>> = Vec::new();
    if let Some(out) = &s.out {
        // Any image file name, and a GIF, which sources do not read but people name.
        let gif = out.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"));
        if crate::source::is_image_path(out) || gif {
            return Err(Error::Output {
                path: out.clone(),
                reason: "an annotated output is a folder (one image or video per input) or a video file such as out.mp4, not an image file".into(),
            });
        }
        opened.push(if is_video_path(out) {
            Ok(Box::new(VideoEncoder::to_file(out)))
        } else {
            AnnotatedDir::new(out).map(|d| Box::new(d) as Box<dyn Sink + Send>)
        });
    }
    if let Some(json) = &s.json {
        opened.push(JsonLines::create(json).map(|j| Box::new(j) as Box<dyn Sink + Send>));
    }
    if !opened.is_empty() && opened.iter().all(|o| o.is_err()) {
        if let Some(Err(e)) = opened.into_iter().next() {
            return Err(e);
        }
        return Ok(Outputs::default());
    }
    let mut outputs = Outputs::default();
    for o in opened {
        outputs.push(o.unwrap_or_else(|e| Box::new(Unopened::new(e))));
    }
    Ok(outputs)
}
