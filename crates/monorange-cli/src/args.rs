//! Flags as settings: each flag sets one key of [`Settings`], over a `--config`
//! file's values. Defaults live in the library alone (`--print-config` shows them);
//! a bad value is reported under the flag that gave it.

/// `flag!(f.set, s.section.key, "flag-name", &value)`: a [`Flags`] call whose
/// settings key is the path it sets, written once; without a flag name, the flag is
/// the key's name with dashes (`s.serve.max_pixels` is `--max-pixels`).
macro_rules! flag {
    ($f:ident . $how:ident, $s:ident . $sec:ident . $key:ident, $flag:literal, $value:expr) => {
        $f.$how(
            &mut $s.$sec.$key,
            concat!(stringify!($sec), ".", stringify!($key)),
            $flag,
            $value,
        )
    };
    ($f:ident . $how:ident, $s:ident . $sec:ident . $key:ident, $value:expr) => {
        $f.$how(
            &mut $s.$sec.$key,
            concat!(stringify!($sec), ".", stringify!($key)),
            &stringify!($key).replace('_', "-"),
            $value,
        )
    };
}

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use clap::Args;
use monorange::eval::{Fold, FoldGroup};
use monorange::pipeline::Plan;
use monorange::settings::class_list;
use monorange::{Error, Input, Settings};

/// Which keys the flags set, so that a setting's error names the flag.
#[derive(Default)]
pub struct Flags {
    given: Vec<(&'static str, String)>,
}

impl Flags {
    /// Records that `--flag value` set `key`.
    pub fn note(&mut self, key: &'static str, flag: &str, value: &dyn Display) {
        self.given.push((key, format!("--{flag} {value}")));
    }

    /// Names the flag of a key the library checks itself, given or not.
    pub fn name(&mut self, key: &'static str, flag: &str) {
        self.given.push((key, format!("--{flag}")));
    }

    /// Records a flag's value, when given, for a key the library checks itself.
    pub fn set_none<T: Display>(&mut self, key: &'static str, flag: &str, value: &Option<T>) {
        if let Some(v) = value {
            self.note(key, flag, v);
        }
    }

    /// Sets `slot` from a flag's value, when given.
    pub fn set<T: Clone + Display>(&mut self, slot: &mut T, key: &'static str, flag: &str, value: &Option<T>) {
        if let Some(v) = value {
            self.note(key, flag, v);
            *slot = v.clone();
        }
    }

    /// Sets an optional setting from a flag's value, when given.
    pub fn set_some<T: Clone + Display>(
        &mut self,
        slot: &mut Option<T>,
        key: &'static str,
        flag: &str,
        value: &Option<T>,
    ) {
        if let Some(v) = value {
            self.note(key, flag, v);
            *slot = Some(v.clone());
        }
    }

    /// Sets a path setting from a flag's value, when given.
    pub fn set_path(&mut self, slot: &mut Option<PathBuf>, key: &'static str, flag: &str, value: &Option<PathBuf>) {
        if let Some(v) = value {
            self.note(key, flag, &v.display());
            *slot = Some(v.clone());
        }
    }

    /// Sets `slot` from a flag's text, parsed; a bad name is the flag's error.
    pub fn parse<T: FromStr<Err = String>>(
        &mut self,
        slot: &mut T,
        key: &'static str,
        flag: &str,
        text: &Option<String>,
    ) -> anyhow::Result<()> {
        if let Some(t) = text {
            self.note(key, flag, t);
            *slot = t.parse().map_err(|e: String| anyhow::anyhow!("--{flag} {t}: {e}"))?;
        }
        Ok(())
    }

    /// A setting's error, under the flag that gave the value when a flag did.
    pub fn explain(&self, e: Error) -> anyhow::Error {
        if let Error::Setting { key, reason } = &e {
            if let Some((_, flag)) = self.given.iter().rev().find(|(k, _)| k == key) {
                // A reason that starts with the value already says it.
                let value = flag.split_once(' ').map_or("", |(_, v)| v);
                if !value.is_empty() && reason.starts_with(&format!("{value}:")) {
                    let name = flag.split_once(' ').map_or(flag.as_str(), |(n, _)| n);
                    return anyhow::anyhow!("{name} {reason}");
                }
                return anyhow::anyhow!("{flag}: {reason}");
            }
        }
        e.into()
    }
}

/// Settings from a `--config` file (or the defaults), then `apply`'s flags over them,
/// every value checked. The flags come back too, to explain later errors.
pub fn settings(
    config: Option<&Path>,
    apply: impl FnOnce(&mut Settings, &mut Flags) -> anyhow::Result<()>,
) -> anyhow::Result<(Settings, Flags)> {
    let mut settings = match config {
        Some(path) => Settings::from_file(path)?,
        None => Settings::default(),
    };
    let mut flags = Flags::default();
    apply(&mut settings, &mut flags)?;
    settings.validate().map_err(|e| flags.explain(e))?;
    Ok((settings, flags))
}

/// The model and the runtime it runs on.
#[derive(Args, Debug, Clone, Default)]
pub struct DetectorArgs {
    /// Detector model (ONNX). Default: yolov12n.onnx installed by scripts/setup.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Inference runtime: auto (OpenVINO when installed, else ONNX Runtime), openvino,
    /// onnxruntime, cuda or tensorrt (ONNX Runtime GPU builds; see the README).
    #[arg(long)]
    pub backend: Option<String>,
    /// Inference precision on OpenVINO: auto (bf16 where the CPU has it), f32, bf16.
    #[arg(long)]
    pub precision: Option<String>,
    /// Network input size: the long side (the short side fitted to the frame, e.g.
    /// 384x640 for 16:9), fixed:N (the one of three fixed shapes of long side N that
    /// holds the frame largest) or HEIGHTxWIDTH [default: 640].
    #[arg(long, value_name = "N|fixed:N|HxW")]
    pub imgsz: Option<String>,
    /// Inferences in flight at once on OpenVINO [default: 4 for recorded inputs on the
    /// threaded schedule, 1 for cameras and --realtime].
    #[arg(long, value_name = "N")]
    pub requests: Option<usize>,
}

impl DetectorArgs {
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        flag!(f.set_path, s.detector.model, &self.model);
        flag!(f.parse, s.detector.backend, &self.backend)?;
        flag!(f.parse, s.detector.imgsz, &self.imgsz)?;
        flag!(f.set, s.detector.requests, &self.requests);
        flag!(f.parse, s.detector.precision, &self.precision)
    }
}

/// The camera, the estimator and the detection settings that turn boxes into metres.
#[derive(Args, Debug, Clone, Default)]
pub struct MeasureArgs {
    /// Camera TOML file, or a KITTI calibration file (its P2 row is used).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Horizontal field of view in degrees, when there is no camera file.
    #[arg(long, value_name = "DEG")]
    pub hfov: Option<f64>,
    /// Distance estimator name or model file: learned (default), pinhole, pinhole-height,
    /// pinhole-width, ground, paper-eq2, paper-t1-m1..m6, or a file written by `monorange fit`.
    #[arg(long, value_name = "NAME|FILE")]
    pub estimator: Option<String>,
    /// Comma-separated classes to detect, or `all` [default: car,truck,bus,motorcycle,bicycle,person].
    #[arg(long, value_name = "LIST")]
    pub classes: Option<String>,
    /// Minimum detection score.
    #[arg(long, value_name = "F")]
    pub conf: Option<f64>,
    /// Estimate the camera's height and pitch from the cars it sees, as the run goes,
    /// and measure with them once 30 cars near and far were seen (JSON `camera_mount`).
    #[arg(long)]
    pub self_calibrate: bool,
}

impl MeasureArgs {
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        flag!(f.set_path, s.camera.file, "camera", &self.camera);
        flag!(f.set, s.camera.hfov_deg, "hfov", &self.hfov);
        flag!(f.parse, s.distance.estimator, &self.estimator)?;
        if let Some(list) = &self.classes {
            f.note("detector.classes", "classes", list);
            s.detector.classes = class_list(list);
        }
        flag!(f.set, s.detector.conf, &self.conf);
        if self.self_calibrate {
            f.note("camera.self_calibrate", "self-calibrate", &true);
            s.camera.self_calibrate = true;
        }
        Ok(())
    }
}

/// The vision-language model, shared by `describe` and `run`.
#[derive(Args, Debug, Clone, Default)]
pub struct VlmArgs {
    /// Base URL of a vision-language model server: http://localhost:11434 (Ollama),
    /// http://localhost:8080 or http://localhost:8080/v1 (OpenAI-compatible). The API
    /// key, if the server needs one, is read from MONORANGE_VLM_API_KEY.
    #[arg(long, value_name = "URL")]
    pub vlm: Option<String>,
    /// Wire format: ollama (default) or openai.
    #[arg(long, value_name = "API")]
    pub vlm_api: Option<String>,
    /// Model name on the server [default: llava].
    #[arg(long, value_name = "NAME")]
    pub vlm_model: Option<String>,
    /// Give up on one request after this many seconds.
    #[arg(long, value_name = "S")]
    pub vlm_timeout_s: Option<f64>,
    /// Extra attempts after a connection failure, timeout or server error.
    #[arg(long, value_name = "N")]
    pub vlm_retries: Option<u32>,
    /// Prompt template file; `{objects}` becomes the list of detected objects with
    /// their distances, `{count}` their number [default: built in, see the README].
    #[arg(long, value_name = "FILE")]
    pub prompt: Option<PathBuf>,
}

impl VlmArgs {
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        flag!(f.set_some, s.describe.vlm, &self.vlm);
        flag!(f.parse, s.describe.vlm_api, &self.vlm_api)?;
        flag!(f.set, s.describe.vlm_model, &self.vlm_model);
        flag!(f.set, s.describe.vlm_timeout_s, &self.vlm_timeout_s);
        flag!(f.set, s.describe.vlm_retries, &self.vlm_retries);
        flag!(f.set_path, s.describe.prompt, &self.prompt);
        Ok(())
    }
}

/// `--config`, `--print-config` and `--resolved`.
#[derive(Args, Debug, Clone, Default)]
pub struct ConfigArgs {
    /// Read settings from a TOML file; flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print every setting (file and flags merged, defaults for the rest) as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// With --print-config: also what a run over the inputs given would decide for
    /// each `auto` (runtime, inferences in flight, the detector's threshold and input
    /// size), as comment lines under the settings.
    #[arg(long, requires = "print_config")]
    pub resolved: bool,
}

impl ConfigArgs {
    /// Prints the settings (and with `--resolved` the plan for `inputs`) when asked;
    /// true when it did.
    pub fn printed(&self, settings: &Settings, inputs: &[Input]) -> bool {
        if self.print_config {
            print!("{}", settings.to_toml());
        }
        if self.resolved {
            let plan = Plan::resolve(settings, inputs).with_first_frame(settings, inputs);
            println!("\n# Resolved for the inputs given:");
            for line in plan.to_toml().lines() {
                println!("# {line}");
            }
        }
        self.print_config
    }
}

/// The inputs that can be classified, for `--print-config --resolved`.
pub fn known_inputs(paths: &[PathBuf]) -> Vec<Input> {
    monorange::source::scan_inputs(paths).inputs
}

/// What every command that runs the pipeline takes: the detector, the distances,
/// tracking and descriptions.
#[derive(Args, Debug, Clone, Default)]
pub struct PipelineArgs {
    #[command(flatten)]
    pub detector: DetectorArgs,
    #[command(flatten)]
    pub measure: MeasureArgs,
    /// NMS IoU threshold.
    #[arg(long, value_name = "F")]
    pub iou: Option<f64>,
    /// Real size of a class, CLASS=HEIGHTxWIDTH in metres (repeatable), e.g. car=1.50x1.80.
    #[arg(long = "size", value_name = "SPEC")]
    pub sizes: Vec<String>,
    /// Inference threads (0 = one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Attach a scene description to the JSON of a frame every this many seconds of
    /// video: the template narrator's at once, and with --vlm the model's when it
    /// answers (computed off the frame loop, so a slow model never slows detection).
    #[arg(long, value_name = "SECONDS")]
    pub describe_every: Option<f64>,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Seconds a network stream's first frame may take, and the stream may go silent
    /// (rtsp://, tcp://, http://... inputs) [default: 10].
    #[arg(long, value_name = "S")]
    pub stream_timeout_s: Option<f64>,
    /// RTSP's transport: tcp or udp [default: tcp].
    #[arg(long, value_name = "tcp|udp")]
    pub rtsp_transport: Option<String>,
    /// Connect a lost network stream again, up to N times in a row (after 1 s, 2 s,
    /// 4 s ... up to 30 s) [default: 0, a lost stream ends its input].
    #[arg(long, value_name = "N")]
    pub reconnect: Option<u32>,
}

/// Event clips: the seconds around each alert, kept as files.
#[derive(Args, Debug, Clone, Default)]
pub struct EventArgs {
    /// Keep the seconds around each alert (a headway alert, a forward collision, a
    /// lane departure) in this folder, as DIR/<UTC time>-<kind>-track<N>.mp4 with a
    /// JSON sidecar and a JPEG thumbnail beside it; needs --track.
    #[arg(long, value_name = "DIR")]
    pub events: Option<PathBuf>,
    /// Seconds an event clip keeps before its alert [default: 5].
    #[arg(long, value_name = "S")]
    pub pre_s: Option<f64>,
    /// Seconds an event clip keeps after its last alert (an alert within them makes
    /// the clip longer) [default: 5].
    #[arg(long, value_name = "S")]
    pub post_s: Option<f64>,
    /// The most the clips in the folder take together, MiB; the oldest are removed
    /// first [default: 1024].
    #[arg(long, value_name = "MIB")]
    pub events_max_mb: Option<u64>,
}

impl EventArgs {
    /// Sets the output settings the flags give.
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) {
        flag!(f.set_path, s.output.events, &self.events);
        flag!(f.set, s.output.events_pre_s, "pre-s", &self.pre_s);
        flag!(f.set, s.output.events_post_s, "post-s", &self.post_s);
        flag!(f.set, s.output.events_max_mb, &self.events_max_mb);
    }
}

/// Tracking, time to collision and warnings.
#[derive(Args, Debug, Clone, Default)]
pub struct TrackingArgs {
    /// Track objects across frames: stable ids, filtered distance, closing speed, time
    /// to collision and warnings (videos and cameras).
    #[arg(long)]
    pub track: bool,
    /// Drop a track after this many seconds without a detection.
    #[arg(long, value_name = "S")]
    pub max_age_s: Option<f64>,
    /// Width of our lane, metres: objects within it are in our path.
    #[arg(long, value_name = "M")]
    pub lane_width_m: Option<f64>,
    /// Forward collision warning below this time to collision, seconds.
    #[arg(long, value_name = "S")]
    pub fcw_ttc_s: Option<f64>,
    /// Following-distance warning below this time headway, seconds (the two-second rule).
    #[arg(long, value_name = "S")]
    pub min_headway_s: Option<f64>,
    /// Headway alert (the chime) below this time headway, seconds [default: 0.6].
    #[arg(long, value_name = "S")]
    pub hmw_alert_s: Option<f64>,
    /// Our own speed in km/h, for the following-distance check.
    #[arg(long, value_name = "KMH")]
    pub ego_speed_kmh: Option<f64>,
    /// Our own speed per frame: a CSV with ts_ms and speed_mps (or speed_kmh) columns.
    #[arg(long, value_name = "CSV", conflicts_with = "ego_speed_kmh")]
    pub ego_speed_csv: Option<PathBuf>,
}

impl TrackingArgs {
    /// Sets the tracking settings the flags give.
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) {
        let t = &mut s.tracking;
        t.enabled |= self.track;
        if self.ego_speed_kmh.is_some() {
            t.ego_speed_csv = None;
        }
        flag!(f.set, s.tracking.max_age_s, &self.max_age_s);
        flag!(f.set, s.tracking.lane_width_m, &self.lane_width_m);
        flag!(f.set, s.tracking.fcw_ttc_s, &self.fcw_ttc_s);
        flag!(f.set, s.tracking.min_headway_s, &self.min_headway_s);
        flag!(f.set, s.tracking.hmw_alert_s, &self.hmw_alert_s);
        flag!(f.set_some, s.tracking.ego_speed_kmh, &self.ego_speed_kmh);
        if self.ego_speed_csv.is_some() {
            s.tracking.ego_speed_kmh = None;
        }
        flag!(f.set_path, s.tracking.ego_speed_csv, &self.ego_speed_csv);
    }
}

impl PipelineArgs {
    /// Sets the settings the flags give.
    pub fn apply(&self, s: &mut Settings, f: &mut Flags) -> anyhow::Result<()> {
        self.detector.apply(s, f)?;
        self.measure.apply(s, f)?;
        flag!(f.set, s.detector.iou, &self.iou);
        flag!(f.set, s.detector.threads, &self.threads);
        for spec in &self.sizes {
            let o = monorange::distance::parse_size_override(spec).map_err(|e| anyhow::anyhow!("--size {e}"))?;
            s.distance.set_size(&o);
        }
        self.tracking.apply(s, f);
        flag!(f.set_some, s.describe.every_s, "describe-every", &self.describe_every);
        flag!(f.set, s.run.stream_timeout_s, &self.stream_timeout_s);
        flag!(f.parse, s.run.rtsp_transport, &self.rtsp_transport)?;
        flag!(f.set, s.run.reconnect, &self.reconnect);
        self.vlm.apply(s, f)
    }
}

/// `--fold K/N` and `--group-by`, shared by `fit` and `eval`.
#[derive(Args, Debug, Clone, Default)]
pub struct FoldArgs {
    /// Fold K of N, e.g. 0/5: `fit` leaves it out, `eval` scores only it.
    #[arg(long, value_name = "K/N")]
    pub fold: Option<String>,
    /// What a fold keeps together: frame-block (blocks of 100 frame ids; leaky on
    /// KITTI, whose ids are shuffled drive frames), calibration (whole recording
    /// days: leave-one-day-out, the honest figure for an unseen camera) or drive
    /// (whole drives, from the objects their frames share: the honest figure for the
    /// cameras the model knows).
    #[arg(long, value_name = "GROUP")]
    pub group_by: Option<String>,
}

impl FoldArgs {
    /// The fold the flags name, if any.
    pub fn fold(&self) -> anyhow::Result<Option<Fold>> {
        let group: FoldGroup = match &self.group_by {
            Some(g) => g.parse().map_err(|e: String| anyhow::anyhow!("--group-by {e}"))?,
            None => FoldGroup::default(),
        };
        self.fold
            .as_deref()
            .map(|f| Fold::parse(f, group).map_err(|e| anyhow::anyhow!("--fold {e}")))
            .transpose()
    }
}

/// A dataset's error, with the flag that answers a CSV without intrinsics columns.
pub fn dataset_error(e: Error, camera_given: bool) -> anyhow::Error {
    let no_intrinsics = matches!(&e, Error::Dataset { line: 1, column, .. } if column == "fx");
    let e = anyhow::Error::from(e);
    if no_intrinsics && !camera_given {
        return e.context("cannot use this dataset (--camera FILE gives intrinsics to rows without them)");
    }
    e
}

/// Says when a hosted model will likely refuse the request (no API key set).
pub fn note_missing_key(settings: &Settings) {
    if let Some(note) = settings.describe.missing_key_note() {
        eprintln!("monorange: note: {note}");
    }
}
