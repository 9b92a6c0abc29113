//! Every knob of a pipeline in one serde type, in sections, with the stages' own
//! defaults. A settings file is TOML with the same sections (unknown keys are
//! refused); front ends parse their flags into the same type, over a file's values.
//!
//! ```toml
//! [detector]
//! conf = 0.3
//! [tracking]
//! enabled = true
//! ego_speed_kmh = 90.0
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::backend::{BackendChoice, Precision};
use crate::camera::DEFAULT_HFOV_DEG;
use crate::describe::WireFormat;
use crate::detect::{DetectorConfig, InputSize};
use crate::distance::{ClassSizes, EstimatorSpec, SizeOverride};
use crate::error::{Error, Result};
use crate::picture::PixelFormat;
use crate::track::{TrackerConfig, WarningConfig};

mod serve;
pub use serve::ServeSettings;

/// Every knob of the library, with the command line's defaults; one TOML file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// The detector: model, runtime, thresholds, classes.
    pub detector: DetectorSettings,
    /// The camera: a file or a field of view.
    pub camera: CameraSettings,
    /// The distance estimator and class sizes.
    pub distance: DistanceSettings,
    /// Tracking, time to collision and warnings.
    pub tracking: TrackingSettings,
    /// The lane markings.
    pub road: RoadSettings,
    /// Scene descriptions.
    pub describe: DescribeSettings,
    /// How the frame loop runs.
    pub run: RunSettings,
    /// Where results are written.
    pub output: OutputSettings,
    /// The HTTP server.
    pub serve: ServeSettings,
}

/// The model, the runtime it runs on, and what it keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorSettings {
    /// ONNX model; unset: the model installed by scripts/setup.
    pub model: Option<PathBuf>,
    /// Inference runtime.
    pub backend: BackendChoice,
    /// OpenVINO inference precision.
    pub precision: Precision,
    /// Inference threads; 0: one per core.
    pub threads: usize,
    /// Minimum detection score, 0..1.
    pub conf: f64,
    /// NMS IoU threshold, 0..1.
    pub iou: f64,
    /// Class names to keep; `["all"]` keeps every class the model knows.
    pub classes: Vec<String>,
    /// Boxes kept per frame after NMS.
    pub max_detections: usize,
    /// Network input size: the long side (the short one fitted to each frame,
    /// Ultralytics' `rect`), or HEIGHTxWIDTH.
    pub imgsz: InputSize,
    /// Inferences in flight at once (OpenVINO); 0 (auto): as the run's plan
    /// resolves it (see [`crate::pipeline::Plan`]).
    pub requests: usize,
    /// A person on a bicycle or a motorcycle is one road user, a `cyclist` or a
    /// `motorcyclist`, in the union of the two boxes.
    pub merge_riders: bool,
}

impl Default for DetectorSettings {
    fn default() -> Self {
        let d = DetectorConfig::default();
        DetectorSettings {
            model: None,
            backend: BackendChoice::default(),
            precision: Precision::default(),
            threads: 0,
            conf: d.conf,
            iou: d.iou,
            classes: d.classes.unwrap_or_else(|| vec![ALL_CLASSES.to_string()]),
            max_detections: d.max_detections,
            imgsz: d.imgsz,
            requests: 0,
            merge_riders: true,
        }
    }
}

/// The class list entry that keeps every class.
pub const ALL_CLASSES: &str = "all";

/// A comma-separated list of class names, as `--classes` gives it (blanks dropped).
pub fn class_list(text: &str) -> Vec<String> {
    text.split(',')
        .map(|c| c.trim().to_string())
        .filter(|c| !c.is_empty())
        .collect()
}

impl TrackingSettings {
    /// Our own constant speed, metres per second, when one is given.
    pub fn ego_speed_mps(&self) -> Option<f64> {
        self.ego_speed_kmh.map(crate::units::kmh_to_mps)
    }
}

impl DescribeSettings {
    /// A note when a hosted service will likely refuse the request: an OpenAI-style
    /// server off this machine and no key in the environment.
    pub fn missing_key_note(&self) -> Option<String> {
        let url = self.vlm.as_ref()?;
        let env = crate::describe::vlm::API_KEY_ENV;
        let key = std::env::var(env).unwrap_or_default();
        let local = url.contains("localhost") || url.contains("127.0.0.1");
        (key.is_empty() && self.vlm_api == crate::describe::WireFormat::OpenAi && !local)
            .then(|| format!("no {env} set; a hosted service will refuse the request"))
    }
}

impl DetectorSettings {
    /// The detector's thresholds and class filter.
    pub fn config(&self) -> DetectorConfig {
        DetectorConfig {
            conf: self.conf,
            iou: self.iou,
            classes: (!self.classes.iter().any(|c| c == ALL_CLASSES)).then(|| self.classes.clone()),
            max_detections: self.max_detections,
            imgsz: self.imgsz,
        }
    }
}

/// The camera's intrinsics: a file, or a field of view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSettings {
    /// Camera TOML or KITTI calibration file; unset: the field of view below.
    pub file: Option<PathBuf>,
    /// Horizontal field of view when there is no file, degrees.
    pub hfov_deg: f64,
    /// Estimate the camera's mount height and pitch from the cars it sees while it
    /// runs, and measure with them once there are enough (see `self_calibrate`).
    pub self_calibrate: bool,
}

impl Default for CameraSettings {
    fn default() -> Self {
        CameraSettings {
            file: None,
            hfov_deg: DEFAULT_HFOV_DEG,
            self_calibrate: false,
        }
    }
}

/// A class's real size, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SizeSetting {
    /// Height, metres.
    pub height_m: f64,
    /// Width, metres.
    pub width_m: f64,
}

/// How boxes become metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceSettings {
    /// An estimator name or a model file from `monorange fit`.
    pub estimator: EstimatorSpec,
    /// Real sizes by class (the built-in table; entries here replace its rows).
    pub sizes: BTreeMap<String, SizeSetting>,
}

impl Default for DistanceSettings {
    fn default() -> Self {
        DistanceSettings {
            estimator: EstimatorSpec::default(),
            sizes: ClassSizes::default()
                .iter()
                .map(|(class, s)| {
                    (
                        class.to_string(),
                        SizeSetting {
                            height_m: s.height_m,
                            width_m: s.width_m,
                        },
                    )
                })
                .collect(),
        }
    }
}

impl DistanceSettings {
    /// Sets a class's size from text such as `car=1.50x1.80`; a height alone keeps
    /// the class's width (a new class takes its height as width).
    pub fn set_size(&mut self, o: &SizeOverride) {
        let width_m = o
            .width_m
            .or(self.sizes.get(&o.class).map(|r| r.width_m))
            .unwrap_or(o.height_m);
        self.sizes.insert(
            o.class.clone(),
            SizeSetting {
                height_m: o.height_m,
                width_m,
            },
        );
    }

    /// The built-in sizes with these settings' rows in place of theirs.
    pub fn class_sizes(&self) -> ClassSizes {
        self.sizes.iter().fold(ClassSizes::default(), |sizes, (class, s)| {
            sizes.with_dimensions(class, s.height_m, s.width_m)
        })
    }
}

/// Tracking, closing speed, time to collision and warnings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingSettings {
    /// Track objects across frames.
    pub enabled: bool,
    /// A track without a detection for this long is dropped, seconds of source time.
    pub max_age_s: f64,
    /// Width of the straight corridor that stands for our lane where no lane
    /// markings are found, metres.
    pub lane_width_m: f64,
    /// Forward collision warning below this time to collision, seconds.
    pub fcw_ttc_s: f64,
    /// Following-distance warning below this time headway, seconds; the headway
    /// advisory too.
    pub min_headway_s: f64,
    /// Headway alert (the chime) below this time headway, seconds.
    pub hmw_alert_s: f64,
    /// A started alert stays on at least this long, seconds.
    pub alert_hold_s: f64,
    /// No lane departure alerts below this speed, when our speed is known, km/h.
    pub ldw_min_speed_kmh: f64,
    /// Our own speed, km/h; unset: unknown (no headway check).
    pub ego_speed_kmh: Option<f64>,
    /// Our own speed per frame: a CSV with ts_ms and speed_mps (or speed_kmh).
    pub ego_speed_csv: Option<PathBuf>,
}

impl Default for TrackingSettings {
    fn default() -> Self {
        let t = TrackerConfig::default();
        let w = WarningConfig::default();
        TrackingSettings {
            enabled: false,
            max_age_s: t.max_age_s,
            lane_width_m: crate::road::DEFAULT_LANE_WIDTH_M,
            fcw_ttc_s: w.fcw_ttc_s,
            min_headway_s: w.min_headway_s,
            hmw_alert_s: w.hmw_alert_s,
            alert_hold_s: w.alert_hold_s,
            ldw_min_speed_kmh: crate::units::mps_to_kmh(w.ldw_min_speed_mps),
            ego_speed_kmh: None,
            ego_speed_csv: None,
        }
    }
}

/// The lane markings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadSettings {
    /// Find the lane markings in every frame (with a camera height), for each
    /// object's lane and the lead vehicle; off: the corridor decides.
    pub lanes: bool,
    /// Where no camera file gives the camera's height (and `--self-calibrate` is
    /// not asked): `auto` estimates the height, pitch and yaw from the lane lines
    /// and the traffic as a video goes; `off` leaves the camera as it is.
    pub camera_estimate: RoadCalibrate,
    /// The lane width that scales the camera height read off the lanes, metres.
    pub lane_width_prior_m: f64,
}

impl Default for RoadSettings {
    fn default() -> Self {
        RoadSettings {
            lanes: true,
            camera_estimate: RoadCalibrate::Auto,
            lane_width_prior_m: crate::road::LANE_WIDTH_PRIOR_M,
        }
    }
}

named_enum! {
    /// Whether the camera's mount is estimated from the road when nothing gives it.
    #[derive(Default)]
    pub enum RoadCalibrate("road.camera_estimate") {
        /// When no camera file gives the height and `--self-calibrate` is not asked.
        #[default]
        Auto = "auto",
        /// Never.
        Off = "off",
    }
}

/// Scene descriptions: the template narrator, and a vision-language model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DescribeSettings {
    /// Describe a frame every this many seconds of source time; unset: never (in runs).
    pub every_s: Option<f64>,
    /// Base URL of a vision-language model server; unset: the template narrator only.
    pub vlm: Option<String>,
    /// Wire format of the model server.
    pub vlm_api: WireFormat,
    /// Model name on the server.
    pub vlm_model: String,
    /// Give up on one request after this many seconds.
    pub vlm_timeout_s: f64,
    /// Extra attempts after a connection failure, timeout or server error.
    pub vlm_retries: u32,
    /// Prompt template file (`{objects}`, `{count}`); unset: the built-in prompt.
    pub prompt: Option<PathBuf>,
}

impl Default for DescribeSettings {
    fn default() -> Self {
        use crate::describe::vlm::{DEFAULT_MODEL, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S};
        DescribeSettings {
            every_s: None,
            vlm: None,
            vlm_api: WireFormat::default(),
            vlm_model: DEFAULT_MODEL.to_string(),
            vlm_timeout_s: DEFAULT_TIMEOUT_S,
            vlm_retries: DEFAULT_RETRIES,
            prompt: None,
        }
    }
}

named_enum! {
    /// How the frame loop is laid on threads.
    #[derive(Default)]
    pub enum Schedule("schedule") {
        /// Decode, pre-processing, inference and the outputs each on a thread of their own.
        #[default]
        Threaded = "threaded",
        /// Every stage in turn on one thread (the baseline of the threaded one).
        Sequential = "sequential",
    }
}

/// How the frame loop runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSettings {
    /// Play video files at their own frame rate, like a camera (frames dropped when behind).
    pub realtime: bool,
    /// How the frame loop is laid on threads.
    pub schedule: Schedule,
    /// Frames in flight between two threaded stages.
    pub queue_depth: usize,
    /// At most this many frames of each input; 0: all.
    pub max_frames: u64,
    /// What video is decoded to: `yuv420p` (what the detector's input and the
    /// annotated video are made from directly) or `rgb24`.
    pub decode: PixelFormat,
    /// A network stream's first frame must come within this, and it may go silent
    /// for no longer, seconds.
    pub stream_timeout_s: f64,
    /// RTSP's transport: `tcp` (through NAT and firewalls, nothing lost) or `udp`.
    pub rtsp_transport: RtspTransport,
    /// Times in a row a lost network stream is connected again, with a backoff from
    /// 1 s to 30 s; 0: a lost stream ends its input (`serve` retries its source
    /// whatever this says).
    pub reconnect: u32,
}

named_enum! {
    /// How RTSP's media travels.
    #[derive(Default)]
    pub enum RtspTransport("RTSP transport") {
        /// Interleaved on the RTSP connection.
        #[default]
        Tcp = "tcp",
        /// RTP over UDP.
        Udp = "udp",
    }
}

impl RunSettings {
    /// How network streams are read.
    pub fn stream_options(&self) -> crate::source::StreamOptions {
        crate::source::StreamOptions {
            timeout: std::time::Duration::from_secs_f64(self.stream_timeout_s.clamp(0.001, 1e6)),
            rtsp_udp: self.rtsp_transport == RtspTransport::Udp,
            reconnect: self.reconnect,
        }
    }
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            realtime: false,
            schedule: Schedule::default(),
            queue_depth: 2,
            max_frames: 0,
            decode: PixelFormat::default(),
            stream_timeout_s: 10.0,
            rtsp_transport: RtspTransport::default(),
            reconnect: 0,
        }
    }
}

/// Where results go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSettings {
    /// Annotated output: a folder, or a video file such as out.mp4; unset: none.
    pub out: Option<PathBuf>,
    /// JSON lines, one object per frame; `-` is standard output; unset: none.
    pub json: Option<PathBuf>,
    /// An MCAP recording (Foxglove schemas): image, annotations, scene, frame
    /// records; unset: none.
    pub mcap: Option<PathBuf>,
    /// A folder for event clips: the seconds around each alert (a headway alert, a
    /// forward collision, a lane departure) as MP4 with a JSON sidecar and a JPEG
    /// thumbnail; needs tracking; unset: none.
    pub events: Option<PathBuf>,
    /// Seconds an event clip keeps before its alert.
    pub events_pre_s: f64,
    /// Seconds an event clip keeps after its last alert.
    pub events_post_s: f64,
    /// The most the event clips take together, MiB: the oldest are removed first.
    pub events_max_mb: u64,
}

impl Default for OutputSettings {
    fn default() -> Self {
        OutputSettings {
            out: None,
            json: None,
            mcap: None,
            events: None,
            events_pre_s: 5.0,
            events_post_s: 5.0,
            events_max_mb: 1024,
        }
    }
}

impl OutputSettings {
    /// The event clips' settings, when clips are asked for.
    pub fn event_clips(&self) -> Option<(PathBuf, crate::sink::EventConfig)> {
        let dir = self.events.clone()?;
        let config = crate::sink::EventConfig {
            pre_s: self.events_pre_s,
            post_s: self.events_post_s,
            max_bytes: self.events_max_mb.saturating_mul(1 << 20),
        };
        Some((dir, config))
    }
}

/// Settings that are unset by default, with what unset means: `--print-config`
/// shows them as comments, so that every setting is on the page.
const UNSET: &[(&str, &str, &str)] = &[
    ("detector", "model", "the yolov12n.onnx installed by scripts/setup"),
    ("camera", "file", "none: the field of view below"),
    ("tracking", "ego_speed_kmh", "unknown: no following-distance check"),
    ("tracking", "ego_speed_csv", "none"),
    ("describe", "every_s", "no descriptions in runs"),
    ("describe", "vlm", "none: the template narrator only"),
    ("describe", "prompt", "the built-in prompt"),
    ("output", "out", "none"),
    ("output", "json", "none"),
    ("output", "mcap", "none"),
    ("output", "events", "none: no event clips"),
    ("serve", "source", "none: the API only, no live view"),
    (
        "serve",
        "camera_dir",
        "none: requests give hfov_deg or use the server's camera",
    ),
    ("serve", "foxglove_port", "none: no Foxglove WebSocket"),
    ("serve", "tls_cert", "none: plain HTTP"),
    ("serve", "tls_key", "none: plain HTTP"),
];

/// Top-level keys of the first settings files, before there were sections.
const FLAT_KEYS: &[(&str, &str, &str)] = &[
    ("model", "detector", "model"),
    ("backend", "detector", "backend"),
    ("precision", "detector", "precision"),
    ("threads", "detector", "threads"),
    ("conf", "detector", "conf"),
    ("iou", "detector", "iou"),
    ("classes", "detector", "classes"),
    ("camera", "camera", "file"),
    ("hfov_deg", "camera", "hfov_deg"),
    ("estimator", "distance", "estimator"),
];

fn check(ok: bool, key: &str, reason: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::setting(key, reason))
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Settings {
    /// Reads a settings file and checks every value; errors name the file and the key.
    pub fn from_file(path: &Path) -> Result<Settings> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Settings::from_toml(&text).map_err(|e| match e {
            Error::Config { reason, .. } => Error::Config {
                path: path.to_path_buf(),
                reason,
            },
            Error::Setting { key, reason } => Error::Config {
                path: path.to_path_buf(),
                reason: format!("{key}: {reason}"),
            },
            other => other,
        })
    }

    /// Parses settings TOML and checks every value.
    pub fn from_toml(text: &str) -> Result<Settings> {
        let config_err = |reason: String| Error::Config {
            path: PathBuf::from("<settings>"),
            reason,
        };
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| config_err(toml_reason(text, &e)))?;
        // Files from before the sections: lift their keys (line numbers then refer to
        // the rewritten text, which keeps every key's name).
        let (lifted, flat_sizes) = lift_flat_keys(&mut table).map_err(config_err)?;
        let rewritten;
        let text = if lifted {
            rewritten = toml::to_string(&table).unwrap_or_default();
            rewritten.as_str()
        } else {
            text
        };
        let settings: Settings = toml::from_str(text).map_err(|e| config_err(toml_reason(text, &e)))?;
        let mut settings = settings.with_built_in_sizes();
        for o in &flat_sizes {
            settings.distance.set_size(o);
        }
        settings.validate()?;
        Ok(settings)
    }

    /// Parses settings JSON (the same sections; missing keys take their defaults)
    /// and checks every value.
    pub fn from_json(text: &str) -> Result<Settings> {
        let settings: Settings = serde_json::from_str(text).map_err(|e| Error::Config {
            path: PathBuf::from("<settings>"),
            reason: e.to_string(),
        })?;
        let settings = settings.with_built_in_sizes();
        settings.validate()?;
        Ok(settings)
    }

    /// Size rows given replace the built-in rows of their classes, not the table.
    fn with_built_in_sizes(mut self) -> Settings {
        for (class, row) in DistanceSettings::default().sizes {
            self.distance.sizes.entry(class).or_insert(row);
        }
        self
    }

    /// Checks every value; the error names the key, such as `detector.conf`.
    pub fn validate(&self) -> Result<()> {
        let d = &self.detector;
        check((0.0..=1.0).contains(&d.conf), "detector.conf", "must be within 0..1")?;
        check((0.0..=1.0).contains(&d.iou), "detector.iou", "must be within 0..1")?;
        check(
            !d.classes.is_empty(),
            "detector.classes",
            "name at least one class, or \"all\"",
        )?;
        check(d.max_detections > 0, "detector.max_detections", "must be at least 1")?;
        let c = &self.camera;
        check(
            crate::camera::check_hfov_deg(c.hfov_deg).is_ok(),
            "camera.hfov_deg",
            &format!(
                "must be between {} and {} degrees",
                crate::camera::HFOV_RANGE_DEG.start,
                crate::camera::HFOV_RANGE_DEG.end
            ),
        )?;
        for (class, s) in &self.distance.sizes {
            check(
                positive(s.height_m) && positive(s.width_m),
                &format!("distance.sizes.{class}"),
                "height_m and width_m must be positive metres",
            )?;
        }
        let t = &self.tracking;
        for (key, v) in [
            ("tracking.max_age_s", t.max_age_s),
            ("tracking.lane_width_m", t.lane_width_m),
            ("tracking.fcw_ttc_s", t.fcw_ttc_s),
            ("tracking.min_headway_s", t.min_headway_s),
            ("tracking.hmw_alert_s", t.hmw_alert_s),
        ] {
            check(positive(v), key, "must be a positive number")?;
        }
        for (key, v) in [
            ("tracking.alert_hold_s", t.alert_hold_s),
            ("tracking.ldw_min_speed_kmh", t.ldw_min_speed_kmh),
        ] {
            check(v.is_finite() && v >= 0.0, key, "must be zero or more")?;
        }
        if let Some(kmh) = t.ego_speed_kmh {
            check(
                kmh.is_finite() && kmh >= 0.0,
                "tracking.ego_speed_kmh",
                "must be zero or more",
            )?;
            check(
                t.ego_speed_csv.is_none(),
                "tracking.ego_speed_kmh",
                "give a constant speed or a speed CSV, not both",
            )?;
        }
        check(
            (1.5..=6.0).contains(&self.road.lane_width_prior_m),
            "road.lane_width_prior_m",
            "must be a lane's width, 1.5 to 6 metres",
        )?;
        let s = &self.describe;
        if let Some(every) = s.every_s {
            check(
                every.is_finite() && every >= 0.0,
                "describe.every_s",
                "must be zero or more seconds",
            )?;
        }
        check(positive(s.vlm_timeout_s), "describe.vlm_timeout_s", "must be positive")?;
        if let Some(url) = &s.vlm {
            check(
                url.starts_with("http://") || url.starts_with("https://"),
                "describe.vlm",
                "give the server's base URL, such as http://localhost:11434",
            )?;
        }
        check(self.run.queue_depth > 0, "run.queue_depth", "must be at least 1")?;
        let o = &self.output;
        for (value, key) in [
            (o.events_pre_s, "output.events_pre_s"),
            (o.events_post_s, "output.events_post_s"),
        ] {
            check(
                value.is_finite() && (0.0..=600.0).contains(&value),
                key,
                "must be 0 to 600 seconds",
            )?;
        }
        check(o.events_max_mb > 0, "output.events_max_mb", "must be at least 1")?;
        check(
            o.events.is_none() || self.tracking.enabled,
            "output.events",
            "clips are made on alerts, which come from tracking: add --track (tracking.enabled = true)",
        )?;
        check(
            positive(self.run.stream_timeout_s),
            "run.stream_timeout_s",
            "must be a positive number of seconds",
        )?;
        self.serve.validate()
    }

    /// Every setting as TOML: set ones as values, unset ones as comments saying
    /// what unset means. Reading it back gives the same settings.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        let mut out = String::new();
        for line in body.lines() {
            out.push_str(line);
            out.push('\n');
            let Some(section) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) else {
                continue;
            };
            for (_, key, meaning) in UNSET
                .iter()
                .filter(|(s, key, _)| *s == section && !body_has(&body, s, key))
            {
                out.push_str(&format!("# {key} = ...   (unset: {meaning})\n"));
            }
        }
        out
    }
}

/// Whether the serialized settings hold `key` in `[section]`.
fn body_has(body: &str, section: &str, key: &str) -> bool {
    let mut current = "";
    for line in body.lines() {
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = s;
        } else if current == section && line.split('=').next().is_some_and(|k| k.trim() == key) {
            return true;
        }
    }
    false
}

/// Moves the keys of the first, flat settings files into their sections; says
/// whether there were any, and hands back their `sizes` entries (`CLASS=HxW`).
fn lift_flat_keys(table: &mut toml::Table) -> std::result::Result<(bool, Vec<SizeOverride>), String> {
    let mut lifted = false;
    for (flat, section, key) in FLAT_KEYS {
        // `camera` is a section now; a string there is the old camera file key.
        let is_flat = table.get(*flat).is_some_and(|v| !v.is_table());
        if !is_flat {
            continue;
        }
        let Some(value) = table.remove(*flat) else { continue };
        lifted = true;
        let entry = table
            .entry(section.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(section_table) = entry.as_table_mut() else {
            return Err(format!("{section} must be a section"));
        };
        section_table.insert(key.to_string(), value);
    }
    let mut sizes = Vec::new();
    if let Some(list) = table.get("sizes").filter(|v| v.is_array()).cloned() {
        table.remove("sizes");
        lifted = true;
        for spec in list.as_array().into_iter().flatten() {
            let spec = spec.as_str().ok_or("sizes: each entry is CLASS=HEIGHTxWIDTH")?;
            sizes.push(crate::distance::parse_size_override(spec)?);
        }
    }
    Ok((lifted, sizes))
}

/// A TOML error as "line N: what", with the offending line, which names the key.
fn toml_reason(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            let shown = text.lines().nth(line - 1).unwrap_or_default().trim();
            format!("line {line} ({shown}): {}", e.message())
        }
        None => e.message().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_list_drops_blanks_and_spaces() {
        assert_eq!(class_list(" car, truck,,person "), ["car", "truck", "person"]);
        assert!(class_list(" , ").is_empty());
    }

    proptest::proptest! {
        #[test]
        fn fuzz_settings_files_never_panic_and_what_reads_is_valid(text in crate::fuzz::text_like(&[
            EVERY_KEY,
            "conf = 0.5\ncamera = \"c.toml\"\nsizes = [\"car=1.4x1.7\"]\n",
        ])) {
            if let Ok(s) = Settings::from_toml(&text) {
                proptest::prop_assert!(s.validate().is_ok());
            }
        }
    }

    #[test]
    fn printed_defaults_read_back_as_the_defaults_and_show_every_unset_key() {
        let text = Settings::default().to_toml();
        assert_eq!(Settings::from_toml(&text).unwrap(), Settings::default());
        for (section, key, _) in UNSET {
            assert!(!body_has(&text, section, key), "{section}.{key} is unset by default");
            assert!(text.contains(&format!("# {key} = ")), "{key} is shown:\n{text}");
        }
        for section in [
            "detector", "camera", "distance", "tracking", "describe", "run", "output",
        ] {
            assert!(text.contains(&format!("[{section}]")), "{text}");
        }
    }

    /// A file that sets every key, to a value other than its default.
    const EVERY_KEY: &str = r#"
[detector]
model = "m.onnx"
backend = "onnxruntime"
precision = "f32"
threads = 2
conf = 0.3
iou = 0.5
classes = ["car"]
max_detections = 50
imgsz = "384x640"
requests = 2
merge_riders = false
[camera]
file = "cam.toml"
hfov_deg = 90.0
self_calibrate = true
[distance]
estimator = "pinhole"
[distance.sizes.car]
height_m = 1.5
width_m = 1.8
[tracking]
enabled = true
max_age_s = 2.0
lane_width_m = 3.0
fcw_ttc_s = 3.0
min_headway_s = 1.5
hmw_alert_s = 0.8
alert_hold_s = 2.0
ldw_min_speed_kmh = 60.0
ego_speed_csv = "speed.csv"
[road]
lanes = false
camera_estimate = "off"
lane_width_prior_m = 3.7
[describe]
every_s = 2.0
vlm = "http://localhost:11434"
vlm_api = "openai"
vlm_model = "llava:13b"
vlm_timeout_s = 30.0
vlm_retries = 1
prompt = "prompt.txt"
[run]
realtime = true
schedule = "sequential"
queue_depth = 3
max_frames = 10
decode = "rgb24"
stream_timeout_s = 4.0
rtsp_transport = "udp"
reconnect = 5
[output]
out = "out"
json = "-"
mcap = "run.mcap"
events = "clips"
events_pre_s = 3.0
events_post_s = 8.0
events_max_mb = 200
[serve]
bind = "0.0.0.0:9000"
source = "drive.mp4"
loop = true
workers = 2
queue = 4
max_body_mb = 16
max_pixels = 20000000
max_decode_mb = 128
camera_dir = "cameras"
allow_hosts = ["car.local"]
header_timeout_s = 5.0
body_timeout_s = 20.0
write_timeout_s = 15.0
session_lifetime_h = 8.0
max_connections = 64
max_stream_clients = 4
shutdown_grace_s = 3.0
foxglove_port = 8765
foxglove_origins = ["https://studio.example"]
tls_cert = "tls/cert.pem"
tls_key = "tls/key.pem"
"#;

    #[test]
    fn a_file_can_set_every_key_and_it_round_trips() {
        let s = Settings::from_toml(EVERY_KEY).unwrap();
        let d = Settings::default();
        assert_ne!(s.detector, d.detector);
        assert_ne!(s.camera, d.camera);
        assert_ne!(s.distance, d.distance);
        assert_ne!(s.tracking, d.tracking);
        assert_ne!(s.describe, d.describe);
        assert_ne!(s.run, d.run);
        assert_ne!(s.output, d.output);
        assert_ne!(s.serve, d.serve);
        assert_eq!(s.distance.sizes["car"].width_m, 1.8);
        assert_eq!(s.distance.sizes["truck"], d.distance.sizes["truck"], "other rows stay");
        let printed = s.to_toml();
        assert_eq!(
            Settings::from_toml(&printed).unwrap_or_else(|e| panic!("{e}\n{printed}")),
            s
        );
        // Every key of the defaults, set or unset, is in the file above.
        let every: toml::Table = EVERY_KEY.parse().unwrap();
        let keys = |t: &toml::Table| -> Vec<String> {
            t.iter()
                .flat_map(|(section, v)| {
                    v.as_table()
                        .into_iter()
                        .flat_map(|t| t.keys())
                        .map(move |k| format!("{section}.{k}"))
                })
                .collect()
        };
        let mut expected = keys(&toml::to_string(&d).unwrap().parse().unwrap());
        expected.extend(UNSET.iter().map(|(s, k, _)| format!("{s}.{k}")));
        expected.sort();
        let mut got = keys(&every);
        got.push("tracking.ego_speed_kmh".into()); // exclusive with ego_speed_csv
        got.sort();
        assert_eq!(got, expected);
    }

    #[test]
    fn errors_name_the_key_and_the_first_flat_files_still_read() {
        let e = Settings::from_toml("[detector]\nconfidence = 0.5\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("confidence"), "{e}");
        let e = Settings::from_toml("[detector]\nconf = 1.5\n").unwrap_err().to_string();
        assert!(e.contains("detector.conf"), "{e}");
        let e = Settings::from_toml("[tracking]\nfcw_ttc_s = \"soon\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fcw_ttc_s") && e.contains("line 2"), "{e}");
        let e = Settings::from_toml("[detector]\nbackend = \"tpu\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("tpu") && e.contains("openvino"), "{e}");
        let s = Settings::from_toml("conf = 0.5\ncamera = \"c.toml\"\nsizes = [\"car=1.4x1.7\"]\n").unwrap();
        assert_eq!(s.detector.conf, 0.5);
        assert_eq!(s.camera.file, Some(PathBuf::from("c.toml")));
        assert_eq!(s.distance.sizes["car"].height_m, 1.4);
        for (text, key) in [
            ("[serve]\nworkers = 0\n", "serve.workers"),
            ("[serve]\nheader_timeout_s = -1.0\n", "serve.header_timeout_s"),
            ("[serve]\nallow_hosts = [\"http://car.local/\"]\n", "serve.allow_hosts"),
            (
                "[serve]\nfoxglove_origins = [\"app.foxglove.dev\"]\n",
                "serve.foxglove_origins",
            ),
            (
                "[serve]\nfoxglove_origins = [\"https://a.dev/path\"]\n",
                "serve.foxglove_origins",
            ),
        ] {
            let e = Settings::from_toml(text).unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
        let e = Settings::from_toml("[serve]\nbind = \"car:80\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bind"), "{e}");
    }
}
