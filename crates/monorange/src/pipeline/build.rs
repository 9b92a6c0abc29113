//! From settings to stages: the one place that knows how they are coupled (the
//! detector's threshold under tracking, class sizes for the estimator, the lane for
//! descriptions, which runtime `auto` means).

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::plan::{DetectorPlan, Plan};
use super::{Pipeline, Stages};
use crate::backend::{self, LoadOptions, SizedBackend};
use crate::camera::{Camera, CameraChoice};
use crate::describe::prompt::DEFAULT_TEMPLATE;
use crate::describe::worker::DescribeStage;
use crate::describe::{VlmClient, VlmConfig};
use crate::detect::{Detector, YoloDetector};
use crate::distance::{ClassSizes, EstimatorName, EstimatorSpec};
use crate::error::{Error, Result};
use crate::mount::SelfCalibration;
use crate::road::LaneCalibration;
use crate::road::LaneStage;
use crate::settings::{
    CameraSettings, DescribeSettings, DetectorSettings, OutputSettings, RoadCalibrate, Settings, TrackingSettings,
};
use crate::sink::{AnnotatedDir, EventClips, JsonLines, McapRecorder, Outputs, Sink, VideoEncoder};
use crate::source::Input;
use crate::track::{ByteTracker, EgoSpeed, TrackerConfig, TrackingStage, WarningConfig};
use crate::units::kmh_to_mps;

const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mkv", "mov", "avi", "webm", "m4v"];

/// Loads the detector the settings name: the model (the installed default unless
/// given) with its class filter and input size, on the runtime, with the threshold
/// and the inferences in flight, that the plan resolved.
pub fn load_detector(settings: &DetectorSettings, plan: &DetectorPlan) -> Result<YoloDetector<SizedBackend>> {
    load_detector_cached(settings, plan, crate::assets::cache_dir())
}

/// The same, with compiled and rewritten models kept in `cache_dir`.
pub(crate) fn load_detector_cached(
    settings: &DetectorSettings,
    plan: &DetectorPlan,
    cache_dir: Option<PathBuf>,
) -> Result<YoloDetector<SizedBackend>> {
    let model = match &settings.model {
        Some(p) => p.clone(),
        None => crate::assets::default_model()?,
    };
    let options = LoadOptions {
        choice: plan.backend,
        precision: settings.precision,
        threads: settings.threads,
        requests: plan.requests,
        cache_dir,
    };
    let backend = backend::load(&model, &options)?;
    let mut config = settings.config();
    config.conf = plan.conf;
    YoloDetector::new(backend, config, &model.display().to_string())
}

/// A pipeline from settings, with optional parts of the caller's own.
pub struct PipelineBuilder {
    settings: Settings,
    plan: Plan,
    detector: Option<Box<dyn Detector>>,
    sinks: Vec<Box<dyn Sink + Send>>,
    describe_in_loop: bool,
}

impl PipelineBuilder {
    /// A builder for frames given one at a time (see [`PipelineBuilder::for_inputs`]).
    pub fn new(settings: &Settings) -> Self {
        PipelineBuilder {
            settings: settings.clone(),
            plan: Plan::resolve(settings, &[]),
            detector: None,
            sinks: Vec::new(),
            describe_in_loop: true,
        }
    }

    /// Builds no description stage: the caller describes frames itself (one photo,
    /// with the model of the description settings), so those settings need no
    /// interval of the frame loop.
    pub fn without_descriptions(mut self) -> Self {
        self.describe_in_loop = false;
        self
    }

    /// Uses this detector instead of loading the one the settings name. It should
    /// keep boxes down to the score the plan's `detector.conf` says.
    pub fn with_detector(mut self, detector: Box<dyn Detector>) -> Self {
        self.detector = Some(detector);
        self
    }

    /// Another sink, after those of the output settings.
    pub fn with_sink(mut self, sink: Box<dyn Sink + Send>) -> Self {
        self.sinks.push(sink);
        self
    }

    /// Plans for a run over these inputs (see [`Plan::resolve`]); the settings keep
    /// what was asked.
    pub fn for_inputs(mut self, inputs: &[Input]) -> Self {
        self.plan = Plan::resolve(&self.settings, inputs);
        self
    }

    /// What the builder decided.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Assembles the pipeline; a setting that cannot be used is an error naming its key.
    pub fn build(self) -> Result<Pipeline> {
        let s = &self.settings;
        s.validate()?;
        let camera = camera_choice(&s.camera)?;
        let mount_height_known = matches!(&camera, CameraChoice::Calibrated(c) if c.mount_height_m.is_some());
        if s.distance.estimator == EstimatorSpec::Named(EstimatorName::Ground) && !mount_height_known {
            return Err(Error::setting(
                "distance.estimator",
                "ground needs the camera's height above the road: a camera file with mount_height_m",
            ));
        }
        let sizes = s.distance.class_sizes();
        let estimator = s.distance.estimator.build(&sizes)?;
        let tracking = s
            .tracking
            .enabled
            .then(|| tracking_stage(&s.tracking, s.detector.conf))
            .transpose()?;
        let describing = match self.describe_in_loop {
            true => describe_stage(&s.describe, &s.tracking)?,
            false => None,
        };
        let mut outputs = output_sinks(&s.output, &camera, &sizes)?;
        for sink in self.sinks {
            outputs.push(sink);
        }
        let detector = match self.detector {
            Some(d) => d,
            None => Box::new(load_detector(&s.detector, &self.plan.detector)?),
        };
        let letterboxer = detector.preprocessor();
        // The road's estimate of the camera, where nothing else gives its height.
        let road_auto =
            self.settings.road.camera_estimate == RoadCalibrate::Auto && !self.settings.camera.self_calibrate;
        Ok(Pipeline {
            stages: Stages {
                detector,
                estimator,
                camera,
                self_calibration: (self.settings.camera.self_calibrate || road_auto).then(SelfCalibration::new),
                traffic_asked: self.settings.camera.self_calibrate,
                lane_calibration: road_auto.then(|| LaneCalibration::new(self.settings.road.lane_width_prior_m)),
                tracking,
                lanes: self.settings.road.lanes.then(LaneStage::default),
                corridor_width_m: self.settings.tracking.lane_width_m,
                merge_riders: self.settings.detector.merge_riders,
                describing,
            },
            letterboxer,
            outputs,
            settings: self.settings,
            plan: self.plan,
            stop: Default::default(),
            process_latencies: Default::default(),
        })
    }
}

/// The camera the settings name: a file, or a field of view.
pub fn camera_choice(s: &CameraSettings) -> Result<CameraChoice> {
    Ok(match &s.file {
        Some(path) => CameraChoice::Calibrated(Camera::from_file(path)?),
        None => {
            // Check the field of view now rather than on the first frame.
            CameraChoice::FieldOfView {
                hfov_deg: crate::camera::check_hfov_deg(s.hfov_deg)?,
            }
        }
    })
}

fn ego_speed(s: &TrackingSettings) -> Result<EgoSpeed> {
    Ok(match (&s.ego_speed_csv, s.ego_speed_kmh) {
        (Some(csv), _) => EgoSpeed::from_csv(csv)?,
        (None, Some(kmh)) => EgoSpeed::Constant { mps: kmh_to_mps(kmh) },
        (None, None) => EgoSpeed::Unknown,
    })
}

fn tracking_stage(s: &TrackingSettings, shown_conf: f64) -> Result<TrackingStage> {
    let tracker = ByteTracker::new(TrackerConfig {
        max_age_s: s.max_age_s,
        ..TrackerConfig::default()
    });
    let warnings = WarningConfig {
        fcw_ttc_s: s.fcw_ttc_s,
        min_headway_s: s.min_headway_s,
        hmw_alert_s: s.hmw_alert_s,
        alert_hold_s: s.alert_hold_s,
        ldw_min_speed_mps: crate::units::kmh_to_mps(s.ldw_min_speed_kmh),
        ..WarningConfig::default()
    };
    Ok(TrackingStage::new(Box::new(tracker), warnings, ego_speed(s)?).with_min_untracked_score(shown_conf as f32))
}

/// The client of the model the settings name, if any.
pub(crate) fn vlm_client(s: &DescribeSettings) -> Result<Option<VlmClient>> {
    let Some(url) = &s.vlm else { return Ok(None) };
    let mut config = VlmConfig::new(url, s.vlm_api, &s.vlm_model);
    config.timeout = Duration::from_secs_f64(s.vlm_timeout_s);
    config.retries = s.vlm_retries;
    Ok(Some(VlmClient::new(config)?))
}

/// The prompt template the settings name, or the built-in one.
pub(crate) fn prompt_template(s: &DescribeSettings) -> Result<String> {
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
    let stage =
        DescribeStage::new(every_s, vlm_client(s)?, prompt_template(s)?).with_ego_speed(tracking.ego_speed_mps());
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
fn output_sinks(s: &OutputSettings, camera: &CameraChoice, sizes: &ClassSizes) -> Result<Outputs> {
    let mut opened: Vec<(PathBuf, Result<Box<dyn Sink + Send>>)> = Vec::new();
    if let Some(out) = &s.out {
        // Any image file name, and a GIF, which sources do not read but people name.
        let gif = out.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"));
        if crate::source::is_image_path(out) || gif {
            return Err(Error::Output {
                path: out.clone(),
                reason: "an annotated output is a folder (one image or video per input) or a video file such as out.mp4, not an image file".into(),
            });
        }
        let sink = if is_video_path(out) {
            Ok(Box::new(VideoEncoder::to_file(out)) as Box<dyn Sink + Send>)
        } else {
            AnnotatedDir::new(out).map(|d| Box::new(d) as Box<dyn Sink + Send>)
        };
        opened.push((out.clone(), sink));
    }
    if let Some(json) = &s.json {
        opened.push((
            json.clone(),
            JsonLines::create(json).map(|j| Box::new(j) as Box<dyn Sink + Send>),
        ));
    }
    if let Some(mcap) = &s.mcap {
        let recorder = McapRecorder::create(mcap, camera.clone(), sizes.clone());
        opened.push((mcap.clone(), recorder.map(|r| Box::new(r) as Box<dyn Sink + Send>)));
    }
    if let Some((dir, config)) = s.event_clips() {
        let clips = EventClips::create(&dir, config);
        opened.push((dir, clips.map(|c| Box::new(c) as Box<dyn Sink + Send>)));
    }
    if !opened.is_empty() && opened.iter().all(|(_, o)| o.is_err()) {
        if let Some((_, Err(e))) = opened.into_iter().next() {
            return Err(e);
        }
        return Ok(Outputs::default());
    }
    let mut outputs = Outputs::default();
    for (path, o) in opened {
        outputs.push_file(path, o);
    }
    Ok(outputs)
}
