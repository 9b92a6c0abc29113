//! What a frame yields, in the words a description needs: each object's class, where
//! it is in the image (left / centre / right, near / far, in our path or not), its
//! distance with the uncertainty, and its motion when tracked.

use serde::Serialize;

use crate::camera::Camera;
use crate::frame::FrameResult;

/// Distances under this are "near", over `FAR_M` "far", metres.
const NEAR_M: f64 = 10.0;
const FAR_M: f64 = 30.0;

/// Where an object is across the image, by thirds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Left of the image's middle third.
    Left,
    /// In the image's middle third.
    Centre,
    /// Right of the image's middle third.
    Right,
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::Left => "left",
            Side::Centre => "centre",
            Side::Right => "right",
        })
    }
}

/// How far away an object is, in words.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RangeBand {
    /// Under 10 m.
    Near,
    /// Between near and far.
    Mid,
    /// Over 30 m.
    Far,
    /// No distance was measured.
    Unknown,
}

/// One measured object as a description speaks of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneObject {
    /// Detector class.
    pub class: String,
    /// Track id, when tracked.
    pub track_id: Option<u64>,
    /// Where it is across the image.
    pub side: Side,
    /// How far, in words.
    pub range: RangeBand,
    /// Distance, metres.
    pub distance_m: Option<f64>,
    /// One standard deviation of the distance, metres.
    pub sigma_m: Option<f64>,
    /// Whether it is in our lane.
    pub in_path: Option<bool>,
    /// Its lane: 0 ours, negative to the left, positive to the right.
    pub lane: Option<i32>,
    /// The vehicle we follow: the nearest in our lane.
    pub lead: bool,
    /// Closing speed, metres per second (positive: closing in).
    pub closing_speed_mps: Option<f64>,
    /// Time to collision, seconds.
    pub ttc_s: Option<f64>,
    /// Its box, `[x1, y1, x2, y2]` pixels.
    #[serde(rename = "box")]
    pub bbox: [f32; 4],
}

/// What a frame shows, measured: the input of narrators and prompts.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Scene {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Nearest first; objects without a distance last.
    pub objects: Vec<SceneObject>,
    /// Our own speed, when known, for the following-distance advice.
    pub ego_speed_mps: Option<f64>,
    /// How our lane's boundaries are painted, `(left, right)`, where found.
    pub markings: Option<(Option<crate::frame::LineKind>, Option<crate::frame::LineKind>)>,
    /// Whether the objects' lanes come from lane markings (not the straight
    /// corridor, whose lanes beside ours are a guess).
    pub lanes_found: bool,
}

impl Scene {
    /// The scene of a frame's result (its objects' lanes already given).
    pub fn from_result(result: &FrameResult, camera: &Camera, ego_speed_mps: Option<f64>) -> Scene {
        let mut objects: Vec<SceneObject> = result
            .objects
            .iter()
            .map(|o| {
                let d = &o.detection;
                let x = d.bbox.center_x() as f64 / camera.width.max(1) as f64;
                let side = if x < 1.0 / 3.0 {
                    Side::Left
                } else if x > 2.0 / 3.0 {
                    Side::Right
                } else {
                    Side::Centre
                };
                let distance_m = o.distance.as_ref().map(|x| x.meters);
                let range = match distance_m {
                    None => RangeBand::Unknown,
                    Some(m) if m < NEAR_M => RangeBand::Near,
                    Some(m) if m > FAR_M => RangeBand::Far,
                    Some(_) => RangeBand::Mid,
                };
                SceneObject {
                    class: d.class_name.to_string(),
                    track_id: o.track.as_ref().map(|t| t.id.0),
                    side,
                    range,
                    distance_m,
                    sigma_m: o.distance.as_ref().and_then(|x| x.sigma_m),
                    in_path: o.place.lane.map(|l| l == 0),
                    lane: o.place.lane,
                    lead: o.place.lead,
                    closing_speed_mps: o.track.as_ref().and_then(|t| t.closing_speed_mps),
                    ttc_s: o.track.as_ref().and_then(|t| t.ttc_s),
                    bbox: d.bbox.as_array(),
                }
            })
            .collect();
        objects.sort_by(|a, b| {
            a.distance_m
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.distance_m.unwrap_or(f64::INFINITY))
        });
        let markings = result.road.as_ref().filter(|r| !r.boundaries.is_empty()).map(|r| {
            // Paint that was seen: an inferred boundary has no marking to name.
            let kind = |side| r.boundary(side).filter(|b| !b.inferred).map(|b| b.kind);
            (
                kind(crate::frame::BoundarySide::EgoLeft),
                kind(crate::frame::BoundarySide::EgoRight),
            )
        });
        Scene {
            width: camera.width,
            height: camera.height,
            objects,
            ego_speed_mps,
            markings,
            lanes_found: result
                .road
                .as_ref()
                .is_some_and(|r| r.path == crate::frame::PathSource::Lanes),
        }
    }
}
