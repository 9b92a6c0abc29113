//! The shared vocabulary at the bottom of the house: a frame, what is detected in it,
//! what is measured about each object, and everything a frame yields. Every stage
//! speaks these types; none of them needs another stage to name its input or output.

use std::fmt;
use std::sync::Arc;

use serde::Serialize;

use crate::geometry::BBox;

mod alerts;
mod camera_estimate;
mod description;
mod road;

pub use alerts::{Alert, AlertEvent, AlertKind, AlertLevel, DepartureSide, EventKind, Headway, Warning, WarningKind};
pub use camera_estimate::{CameraEstimate, CameraMount, EstimateSource, SCALE_READY_PITCH_DEG, SCALE_READY_SHARE};
pub use description::{DescriptionSource, FrameDescription};
pub use road::{
    Bearing, BoundarySide, EgoSpeedReading, EgoSpeedSource, EgoSpeedUsed, GroundPosition, LaneBoundary, LineKind,
    PathSource, RoadPlace, RoadReading,
};

use crate::picture::Picture;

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
