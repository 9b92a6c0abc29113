//! What the builder decides: the settings say what the user asked ("auto", "the
//! default"), the plan what a run over given inputs will do. Every "auto" rule lives
//! here, once, and `--print-config --resolved` prints the answer.

use serde::Serialize;

use crate::backend::BackendChoice;
use crate::settings::{Schedule, Settings};
use crate::source::Input;
use crate::track::TrackerConfig;

/// The resolved plan of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// The detector as it will be loaded.
    pub detector: DetectorPlan,
}

/// The detector as it will be loaded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectorPlan {
    /// The runtime `auto` stands for here: OpenVINO when installed, else ONNX Runtime.
    pub backend: BackendChoice,
    /// Inferences in flight at once.
    pub requests: usize,
    /// The score the detector keeps boxes down to (lower than `detector.conf` under
    /// tracking, whose second pass takes low-score boxes).
    pub conf: f64,
    /// The network input for the first input's frames, `HEIGHTxWIDTH`, when its
    /// frame size is known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub network_input: Option<String>,
}

impl Plan {
    /// The plan for a run of `settings` over `inputs` (frame sizes are read only by
    /// [`Plan::with_frame_size`]).
    pub fn resolve(settings: &Settings, inputs: &[Input]) -> Plan {
        Plan {
            detector: DetectorPlan {
                backend: settings.detector.backend.resolve(),
                requests: requests_in_flight(settings, inputs),
                conf: detector_conf(settings),
                network_input: None,
            },
        }
    }

    /// The plan for tasks that run the detector frame by frame, without the frame
    /// loop's overlap (calibration, evaluation, benchmarks).
    pub fn for_detector(settings: &Settings) -> Plan {
        Plan::resolve(settings, &[])
    }

    /// With the network input a frame of this size gets.
    pub fn with_frame_size(mut self, settings: &Settings, width: u32, height: u32) -> Plan {
        let (w, h) = settings.detector.imgsz.for_frame(width, height);
        self.detector.network_input = Some(format!("{h}x{w} for {width}x{height} frames"));
        self
    }

    /// With the network input of the first input's first frame, when it can be read
    /// (a camera or an unreadable input leaves it unsaid).
    pub fn with_first_frame(self, settings: &Settings, inputs: &[Input]) -> Plan {
        let first = inputs
            .iter()
            // A camera or a stream is not opened twice (a stream's server may take
            // one client only).
            .find(|i| !i.is_live())
            .and_then(|i| i.open().ok())
            .and_then(|mut source| source.next_frame().ok().flatten());
        match first {
            Some(frame) => self.with_frame_size(settings, frame.width(), frame.height()),
            None => self,
        }
    }

    /// The plan as TOML, under a `[resolved]` heading.
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct Resolved<'a> {
            resolved: &'a Plan,
        }
        toml::to_string(&Resolved { resolved: self }).unwrap_or_default()
    }
}

/// Inferences in flight: `detector.requests` when given; for `auto` (0), four where
/// frames queue up for the detector (recorded inputs on the threaded schedule: two
/// streams on two cores, each with a frame waiting behind it, so that a stream that
/// finishes starts the next frame at once), one for cameras,
/// real-time runs and frame-by-frame tasks, where a second request would hold each
/// frame's result back until the next frame arrives.
fn requests_in_flight(settings: &Settings, inputs: &[Input]) -> usize {
    let recorded = !inputs.is_empty() && !inputs.iter().any(Input::is_live);
    match settings.detector.requests {
        0 if recorded && settings.run.schedule == Schedule::Threaded && !settings.run.realtime => 4,
        0 => 1,
        n => n,
    }
}

/// The score the detector must keep boxes down to: tracking's second pass takes
/// low-score boxes, and the tracking stage drops the untracked ones again.
fn detector_conf(settings: &Settings) -> f64 {
    if settings.tracking.enabled {
        // The tracker's threshold is an f32: its binary tail rounded away (0.1, not 0.10000000149).
        let low_score = (f64::from(TrackerConfig::default().low_score) * 1e6).round() / 1e6;
        settings.detector.conf.min(low_score)
    } else {
        settings.detector.conf
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn auto_requests_are_four_for_recordings_on_threads_and_one_otherwise_and_the_settings_keep_auto() {
        let s = Settings::default();
        let video = [Input::Video(PathBuf::from("drive.mp4"))];
        let camera = [Input::Camera(PathBuf::from("/dev/video0"))];
        assert_eq!(Plan::resolve(&s, &video).detector.requests, 4);
        assert_eq!(Plan::resolve(&s, &camera).detector.requests, 1);
        assert_eq!(Plan::for_detector(&s).detector.requests, 1);
        let mut realtime = s.clone();
        realtime.run.realtime = true;
        assert_eq!(Plan::resolve(&realtime, &video).detector.requests, 1);
        let mut sequential = s.clone();
        sequential.run.schedule = Schedule::Sequential;
        assert_eq!(Plan::resolve(&sequential, &video).detector.requests, 1);
        let mut three = s.clone();
        three.detector.requests = 3;
        assert_eq!(Plan::resolve(&three, &camera).detector.requests, 3);
        // What was asked stays asked.
        assert_eq!(s.detector.requests, 0);
    }

    #[test]
    fn tracking_lowers_the_detectors_threshold_and_the_plan_prints_as_toml() {
        let mut s = Settings::default();
        s.detector.conf = 0.4;
        assert_eq!(Plan::for_detector(&s).detector.conf, 0.4);
        s.tracking.enabled = true;
        assert_eq!(Plan::for_detector(&s).detector.conf, 0.1);
        let toml = Plan::for_detector(&s).with_frame_size(&s, 1280, 720).to_toml();
        assert!(toml.starts_with("[resolved.detector]"), "{toml}");
        assert!(
            toml.contains("requests = 1") && toml.contains("384x640 for 1280x720 frames"),
            "{toml}"
        );
    }
}
