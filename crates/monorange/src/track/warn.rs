//! Driver warnings from tracks: which object is in our path, forward collision
//! warning on time to collision, and the following-distance (time headway) check.

use serde::Serialize;

use super::range::RangeEstimate;
use super::tracker::TrackId;
use crate::camera::Camera;
use crate::geometry::BBox;

#[derive(Debug, Clone)]
pub struct WarningConfig {
    /// Width of our lane, metres: an object whose centre is within half of it (plus
    /// half our own width margin) of the camera's axis is in our path.
    pub lane_width_m: f64,
    /// Forward collision warning below this time to collision, seconds.
    pub fcw_ttc_s: f64,
    /// Following-distance warning below this time headway, seconds (the two-second rule).
    pub min_headway_s: f64,
}

impl Default for WarningConfig {
    fn default() -> Self {
        WarningConfig {
            lane_width_m: 3.5,
            fcw_ttc_s: 2.5,
            min_headway_s: 2.0,
        }
    }
}

/// A warning in the JSON `warnings` array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// `forward_collision` or `following_distance`.
    pub kind: &'static str,
    pub track_id: TrackId,
    pub distance_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ttc_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub headway_s: Option<f64>,
    pub message: String,
}

/// Lateral offset of a box's bottom centre from the camera axis, metres, at `distance_m`.
pub fn lateral_offset_m(bbox: &BBox, camera: &Camera, distance_m: f64) -> f64 {
    (bbox.center_x() as f64 - camera.cx) / camera.fx * distance_m
}

impl WarningConfig {
    pub fn in_path(&self, bbox: &BBox, camera: &Camera, distance_m: f64) -> bool {
        lateral_offset_m(bbox, camera, distance_m).abs() <= self.lane_width_m / 2.0
    }

    /// The warnings for the nearest in-path object. `ego_speed_mps` enables the
    /// headway check.
    pub fn warnings(&self, id: TrackId, range: &RangeEstimate, ego_speed_mps: Option<f64>) -> Vec<Warning> {
        let mut out = Vec::new();
        if let Some(ttc) = range.ttc_s.filter(|t| *t < self.fcw_ttc_s) {
            out.push(Warning {
                kind: "forward_collision",
                track_id: id,
                distance_m: range.distance_m,
                ttc_s: Some(ttc),
                headway_s: None,
                message: format!("brake: collision in {ttc:.1} s at {:.1} m", range.distance_m),
            });
        }
        if let Some(v) = ego_speed_mps.filter(|v| *v > 1.0) {
            let headway = range.distance_m / v;
            if headway < self.min_headway_s {
                out.push(Warning {
                    kind: "following_distance",
                    track_id: id,
                    distance_m: range.distance_m,
                    ttc_s: None,
                    headway_s: Some(headway),
                    message: format!(
                        "too close: {headway:.1} s behind at {:.0} km/h; keep {:.0} s ({:.0} m)",
                        v * 3.6,
                        self.min_headway_s,
                        v * self.min_headway_s
                    ),
                });
            }
        }
        out
    }
}
