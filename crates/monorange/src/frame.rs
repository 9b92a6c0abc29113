//! The shared vocabulary at the bottom of the house: a frame, what is detected in it,
//! what is measured about each object, and everything a frame yields. Every stage
//! speaks these types; none of them needs another stage to name its input or output.

use std::fmt;
use std::sync::Arc;

use serde::Serialize;

use crate::geometry::BBox;

pub use crate::picture::{Picture, Pixels, RgbImage, Yuv420Image};

/// Where a frame came from, so sinks can write a video back as a video.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceKind {
    /// A still image.
    Image,
    /// A video file or camera.
    Video {
        /// Its frame rate.
        fps: f64,
    },
}

/// One frame: its pixels, its index within its source and its timestamp from the
/// source itself (never the wall clock, so tests can drive time).
#[derive(Debug, Clone)]
pub struct Frame {
    /// The decoded pixels: YUV from video, RGB from image files.
    pub image: Picture,
    /// Path or device the frame came from.
    pub source: String,
    /// Index of the frame within its source, from 0.
    pub index: u64,
    /// Presentation time within the source, milliseconds.
    pub ts_ms: f64,
    /// What kind of source it came from.
    pub kind: SourceKind,
}

impl Frame {
    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.image.width()
    }
    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.image.height()
    }
}

/// One detected object, its box in original-frame pixels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// The box in the original frame, pixels.
    pub bbox: BBox,
    /// The detector's score, 0 to 1.
    pub score: f32,
    /// The model's class id.
    pub class_id: usize,
    /// The class name (from the model's metadata when present).
    pub class_name: Arc<str>,
}

#[cfg(test)]
impl Detection {
    /// A confident COCO `car` in a box, for tests.
    pub(crate) fn car(bbox: BBox) -> Detection {
        Detection {
            bbox,
            score: 0.9,
            class_id: 2,
            class_name: Arc::from("car"),
        }
    }
}

/// How a distance was obtained; its name is the JSON `method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DistanceMethod {
    /// The learned estimator (trees, with the ground cue where fused).
    Learned,
    /// A regression form.
    Regression,
    /// Ground-plane geometry.
    Ground,
    /// Triangle similarity on the box's height.
    PinholeHeight,
    /// Triangle similarity on the box's width.
    PinholeWidth,
}

impl DistanceMethod {
    /// The method's name in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            DistanceMethod::Learned => "learned",
            DistanceMethod::Regression => "regression",
            DistanceMethod::Ground => "ground",
            DistanceMethod::PinholeHeight => "pinhole-height",
            DistanceMethod::PinholeWidth => "pinhole-width",
        }
    }
}

impl fmt::Display for DistanceMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for DistanceMethod {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// A distance with its one-sigma uncertainty and the method that produced it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Distance {
    /// Distance along the camera's axis, metres.
    pub meters: f64,
    /// One-sigma uncertainty, metres, where the method can tell.
    pub sigma_m: Option<f64>,
    /// Which method measured it.
    pub method: DistanceMethod,
}

/// A track's id, stable for its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct TrackId(pub u64);

/// What tracking adds to a measured object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackInfo {
    /// The track's id.
    pub id: TrackId,
    /// Positive while the gap closes, m/s.
    pub closing_speed_mps: Option<f64>,
    /// Only while the gap closes.
    pub ttc_s: Option<f64>,
    /// Within our lane.
    pub in_path: bool,
    /// This frame's own estimate, before filtering.
    pub raw_distance_m: Option<f64>,
}

/// One detected object with what was measured about it.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredObject {
    /// What the detector found.
    pub detection: Detection,
    /// How far, when the estimator could say.
    pub distance: Option<Distance>,
    /// Set when tracking is on and the object belongs to a track.
    pub track: Option<TrackInfo>,
    /// Which way it is, sideways, when the camera is known.
    pub bearing: Option<Bearing>,
    /// Its lane, and whether it is the vehicle we follow.
    pub place: RoadPlace,
}

/// Where an object is on the road, as lanes count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RoadPlace {
    /// 0: our lane, -1 the one to its left, +1 to its right, and so on; `None` off
    /// the road or where it is not known.
    pub lane: Option<i32>,
    /// The closest vehicle in our lane: the one we follow.
    pub lead: bool,
}

/// Where an object is sideways for a given depth: `x = right_per_m * z + offset_m`
/// (the ray through its centre, or for a vehicle cut off by the image's side the
/// ray through its far corner shifted to its centre), and the slope's spread from
/// the box's jitter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bearing {
    /// Metres right of the axis per metre forward (negative: left).
    pub right_per_m: f64,
    /// One standard deviation of it.
    pub right_per_m_sd: f64,
    /// Metres right added at any depth.
    pub offset_m: f64,
}

/// Where an object stands on the road, in metres: right of the camera's axis and
/// forward along it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundPosition {
    /// Right of the camera's axis, metres (negative: left).
    pub x_m: f64,
    /// Forward, metres: the distance.
    pub z_m: f64,
    /// One standard deviation of `x_m`, where the distance has one.
    pub x_sd_m: Option<f64>,
}

impl Bearing {
    /// The position at `distance`: the ray taken at its depth. The sideways spread
    /// joins the depth's (scaled by the slope) and the slope's own (scaled by depth).
    pub fn position(&self, distance: &Distance) -> GroundPosition {
        let z = distance.meters;
        GroundPosition {
            x_m: self.right_per_m * z + self.offset_m,
            z_m: z,
            x_sd_m: distance
                .sigma_m
                .map(|sd| (self.right_per_m * sd).hypot(z * self.right_per_m_sd)),
        }
    }
}

/// How a lane boundary is painted; the JSON `type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LineKind {
    /// An unbroken line.
    Solid,
    /// A broken line: dashes with gaps.
    Dashed,
}

/// Which boundary a line is, from our lane outwards; the JSON `side`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundarySide {
    /// The left boundary of the lane beside ours on the left.
    NextLeft,
    /// Our lane's left boundary.
    EgoLeft,
    /// Our lane's right boundary.
    EgoRight,
    /// The right boundary of the lane beside ours on the right.
    NextRight,
}

/// A painted lane boundary on the road.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneBoundary {
    /// Which boundary it is.
    pub side: BoundarySide,
    /// `[c0, c1, c2]`: the line is `x = c0 + c1 z + c2 z²` on the road, metres right
    /// of the camera at `z` metres ahead.
    pub coeffs: [f64; 3],
    /// Nearest and farthest `z` it was fitted over, metres.
    pub z_range_m: [f64; 2],
    /// The same line in the image, nearest point first, pixels.
    pub polyline_px: Vec<[f32; 2]>,
    /// Solid or dashed.
    pub kind: LineKind,
    /// 0 to 1: how much paint supports it and how well the curve fits it.
    pub confidence: f64,
    /// Not seen in this frame: carried over from earlier frames by the filter.
    pub predicted: bool,
    /// Never seen as paint: placed a lane's width from the other boundary of our
    /// lane (hidden by traffic, worn away), with a lower confidence.
    pub inferred: bool,
}

impl LaneBoundary {
    /// Metres right of the camera at `z_m` ahead.
    pub fn x_at(&self, z_m: f64) -> f64 {
        let [c0, c1, c2] = self.coeffs;
        c0 + z_m * (c1 + z_m * c2)
    }
}

/// What "in our path" was decided from; the JSON `path_from`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PathSource {
    /// The lane boundaries found on the road.
    Lanes,
    /// A straight band of the configured lane width around the camera's axis.
    Corridor,
}

/// The road in front of the camera as one frame saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadReading {
    /// The boundaries found, ours first; empty when none was.
    pub boundaries: Vec<LaneBoundary>,
    /// Why no lane was found, when none was.
    pub missing: Option<String>,
    /// Our lane's width at the camera, metres, when both its boundaries are known.
    pub lane_width_m: Option<f64>,
    /// How far the camera is right of our lane's centre, metres (negative: left).
    pub ego_offset_m: Option<f64>,
    /// Lanes or the corridor.
    pub path: PathSource,
    /// Our speed from the dashes sliding past, when they say.
    pub ego_speed: Option<EgoSpeedReading>,
    /// Whether the metres across and along the road can be trusted: false while
    /// the camera's height is still being estimated (lane departure then waits).
    pub scale_ready: bool,
}

/// Where our speed came from; the JSON `ego_speed_source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EgoSpeedSource {
    /// `--ego-speed-kmh` or `--ego-speed-csv`.
    Given,
    /// The lane markings' dashes sliding past.
    LaneDashes,
}

/// Our speed as a frame used it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoSpeedUsed {
    /// Metres per second.
    pub mps: f64,
    /// One standard deviation, when measured, metres per second.
    pub sigma_mps: Option<f64>,
    /// Given or measured.
    pub source: EgoSpeedSource,
}

/// Our own speed as the road's dashes tell it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EgoSpeedReading {
    /// Metres per second.
    pub mps: f64,
    /// One standard deviation, metres per second.
    pub sigma_mps: f64,
}

impl From<EgoSpeedReading> for EgoSpeedUsed {
    /// The dashes' reading, as used where no speed is given.
    fn from(s: EgoSpeedReading) -> EgoSpeedUsed {
        EgoSpeedUsed {
            mps: s.mps,
            sigma_mps: Some(s.sigma_mps),
            source: EgoSpeedSource::LaneDashes,
        }
    }
}

impl RoadReading {
    /// A boundary by its side.
    pub fn boundary(&self, side: BoundarySide) -> Option<&LaneBoundary> {
        self.boundaries.iter().find(|b| b.side == side)
    }
}

/// The kinds of driver warning; the JSON `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Time to collision below the threshold.
    ForwardCollision,
    /// Time headway below the threshold.
    FollowingDistance,
}

/// A warning in the JSON `warnings` array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// What the warning is about.
    pub kind: WarningKind,
    /// The track it concerns.
    pub track_id: TrackId,
    /// Its distance, metres.
    pub distance_m: f64,
    /// Time to collision, seconds, for collision warnings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ttc_s: Option<f64>,
    /// Time headway, seconds, for following-distance warnings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub headway_s: Option<f64>,
    /// The warning in words.
    pub message: String,
}

/// How urgent an alert is; the JSON `level`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlertLevel {
    /// Shown, silent: a headway under the following distance.
    Advisory,
    /// Sounded: act now.
    Alert,
}

/// What an alert is about; the JSON `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlertKind {
    /// The time headway to the lead vehicle.
    Headway,
    /// Time to collision with the lead below `fcw_ttc_s`.
    ForwardCollision,
    /// Drifting out of our lane.
    LaneDeparture,
}

/// An alert active on a frame; the JSON `alerts`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alert {
    /// What it is about.
    pub kind: AlertKind,
    /// How urgent it is now.
    pub level: AlertLevel,
    /// When it started, source milliseconds.
    pub since_ms: f64,
    /// The vehicle it concerns (headway, collision).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track_id: Option<TrackId>,
    /// The side we drift out of (lane departure).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<DepartureSide>,
}

/// An alert starting, changing level or ending; the JSON `alert_events`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlertEvent {
    /// What the alert is about.
    pub kind: AlertKind,
    /// `start`, `level` (a new level) or `end`.
    pub event: EventKind,
    /// The level it starts with or changes to, or had when it ended.
    pub level: AlertLevel,
    /// Source milliseconds.
    pub ts_ms: f64,
    /// The vehicle it concerns (headway, collision).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track_id: Option<TrackId>,
    /// The side we drift out of (lane departure).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<DepartureSide>,
}

/// What happened to an alert; the JSON `event`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// It came on.
    Start,
    /// Its level changed.
    Level,
    /// It went off.
    End,
}

/// The headway to the lead vehicle; the JSON `headway`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Headway {
    /// The lead vehicle's track.
    pub track_id: TrackId,
    /// Distance over our speed, seconds.
    pub headway_s: f64,
    /// Whether the figure is on the driver's display (2.5 s or less).
    pub shown: bool,
    /// Advisory or alert, when the headway is under the settings' limits and the gap
    /// is not opening.
    pub level: Option<AlertLevel>,
}

/// Which way we leave the lane; the JSON `side`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DepartureSide {
    /// Over our lane's left boundary.
    Left,
    /// Over its right boundary.
    Right,
}

/// Who wrote a description; the JSON `description_source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DescriptionSource {
    /// The built-in narrator.
    Template,
    /// A vision-language model.
    Vlm,
}

/// A scene description attached to a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDescription {
    /// The description.
    pub text: String,
    /// Who wrote it.
    pub source: DescriptionSource,
    /// The frame it describes (a model's reply arrives some frames later).
    pub of_frame: u64,
    /// Why the template stood in, or what the model is doing.
    pub note: Option<String>,
    /// Distances in the model's text that match no measured object.
    pub unverified_distances: Vec<String>,
}

/// The camera's mount as self-calibration estimated it from the traffic so far;
/// the JSON `camera_mount`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraMount {
    /// Camera height above the road, metres.
    pub height_m: f64,
    /// One standard deviation of the height, metres.
    pub height_sd_m: f64,
    /// Downward pitch, degrees.
    pub pitch_deg: f64,
    /// One standard deviation of the pitch, degrees.
    pub pitch_sd_deg: f64,
    /// Car boxes the estimate came from.
    pub boxes: usize,
}

named_enum! {
    /// Where the camera's mount a frame was measured with came from; the JSON
    /// `camera_estimate.source`.
    pub enum EstimateSource("camera_estimate.source") {
        /// The camera file.
        Given = "given",
        /// The lane lines: their vanishing point and our lane's width.
        Lanes = "lanes",
        /// The traffic: the cars' boxes (`--self-calibrate`).
        Traffic = "traffic",
        /// The lanes and the traffic, each weighed by its uncertainty.
        Fused = "fused",
    }
}

/// The camera's mount a frame was measured with, and how well it is known; the
/// JSON `camera_estimate`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraEstimate {
    /// Camera height above the road, metres.
    pub height_m: f64,
    /// One standard deviation of the height, metres, where it is known.
    pub height_sigma_m: Option<f64>,
    /// Downward pitch, degrees.
    pub pitch_deg: f64,
    /// One standard deviation of the pitch, degrees, where it is known.
    pub pitch_sigma_deg: Option<f64>,
    /// The camera's axis turned right of the road's direction, degrees, where the
    /// lanes told it.
    pub yaw_deg: Option<f64>,
    /// The horizon's tilt, degrees, where it was read (not yet estimated: `null`).
    pub roll_deg: Option<f64>,
    /// Given, or from what the road showed.
    pub source: EstimateSource,
    /// Whether the scale is known well enough for what needs it (lane departure,
    /// our speed from the dashes): given, or an estimated height within
    /// [`SCALE_READY_SHARE`] and a pitch within [`SCALE_READY_PITCH_DEG`].
    pub scale_ready: bool,
}

/// The largest share of its height an estimated height's sigma may be for the
/// features that need the scale.
pub const SCALE_READY_SHARE: f64 = 0.12;
/// The largest pitch sigma for them, degrees.
pub const SCALE_READY_PITCH_DEG: f64 = 0.5;

impl CameraEstimate {
    /// An estimate from what the road showed, with `scale_ready` decided from its spreads.
    pub fn estimated(
        source: EstimateSource,
        (height_m, height_sigma_m): (f64, f64),
        (pitch_deg, pitch_sigma_deg): (f64, f64),
        yaw_deg: Option<f64>,
    ) -> CameraEstimate {
        CameraEstimate {
            height_m,
            height_sigma_m: Some(height_sigma_m),
            pitch_deg,
            pitch_sigma_deg: Some(pitch_sigma_deg),
            yaw_deg,
            roll_deg: None,
            source,
            scale_ready: height_sigma_m <= SCALE_READY_SHARE * height_m && pitch_sigma_deg <= SCALE_READY_PITCH_DEG,
        }
    }

    /// What a camera file gives, when it gives the height.
    pub fn given(camera: &crate::camera::Camera) -> Option<CameraEstimate> {
        Some(CameraEstimate {
            height_m: camera.mount_height_m?,
            height_sigma_m: camera.mount_height_sd_m,
            pitch_deg: camera.pitch_deg.unwrap_or(0.0),
            pitch_sigma_deg: camera.pitch_sd_deg,
            yaw_deg: None,
            roll_deg: None,
            source: EstimateSource::Given,
            scale_ready: true,
        })
    }

    /// The estimate as a camera file states it: centimetres and hundredths of a
    /// degree (finer than its own spread), the spreads in thousandths.
    pub fn for_camera_file(&self) -> CameraEstimate {
        let round = |v: f64, per: f64| (v * per).round() / per;
        CameraEstimate {
            height_m: round(self.height_m, 100.0),
            pitch_deg: round(self.pitch_deg, 100.0),
            height_sigma_m: self.height_sigma_m.map(|v| round(v, 1000.0)),
            pitch_sigma_deg: self.pitch_sigma_deg.map(|v| round(v, 1000.0)),
            ..*self
        }
    }

    /// Gives `camera` this height and pitch, with their spreads.
    pub fn apply(&self, camera: &mut crate::camera::Camera) {
        camera.mount_height_m = Some(self.height_m);
        camera.pitch_deg = Some(self.pitch_deg);
        camera.mount_height_sd_m = self.height_sigma_m;
        camera.pitch_sd_deg = self.pitch_sigma_deg;
    }
}

/// Everything a frame yields.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameResult {
    /// The measured objects.
    pub objects: Vec<MeasuredObject>,
    /// Warnings raised on this frame.
    pub warnings: Vec<Warning>,
    /// The scene description attached to this frame, if any.
    pub description: Option<FrameDescription>,
    /// With self-calibration, the mount the distances were measured with.
    pub camera_mount: Option<CameraMount>,
    /// The camera's mount the frame was measured with and where it came from, when
    /// one was known.
    pub camera_estimate: Option<CameraEstimate>,
    /// The lanes, when the lane finder ran.
    pub road: Option<RoadReading>,
    /// Our speed: given, or from the road's dashes.
    pub ego_speed: Option<EgoSpeedUsed>,
    /// The headway to the lead vehicle, when it and our speed are known (tracking).
    pub headway: Option<Headway>,
    /// The driver alerts on at this frame (tracking).
    pub alerts: Vec<Alert>,
    /// The alerts that start, change level or end at this frame.
    pub alert_events: Vec<AlertEvent>,
}
