//! What a frame yields about the road: lanes, where each object stands, our speed.

use serde::Serialize;

use super::Distance;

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
