//! Driver warnings from tracks: which object is in our path, forward collision
//! warning on time to collision, and the following-distance (time headway) check.

use super::range::RangeEstimate;
use crate::camera::Camera;
use crate::frame::{TrackId, Warning, WarningKind};
use crate::geometry::BBox;

/// When warnings are raised.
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
            lane_width_m: crate::road::DEFAULT_LANE_WIDTH_M,
            fcw_ttc_s: 2.5,
            min_headway_s: 2.0,
        }
    }
}

impl WarningConfig {
    /// Whether a box at `distance_m` is in our path.
    pub fn in_path(&self, bbox: &BBox, camera: &Camera, distance_m: f64) -> bool {
        crate::road::in_lane(camera, bbox, distance_m, self.lane_width_m)
    }

    /// The warnings for the nearest in-path object. `ego_speed_mps` enables the
    /// headway check.
    pub fn warnings(&self, id: TrackId, range: &RangeEstimate, ego_speed_mps: Option<f64>) -> Vec<Warning> {
        let mut out = Vec::new();
        if let Some(ttc) = range.ttc_s.filter(|t| *t < self.fcw_ttc_s) {
            out.push(Warning {
                kind: WarningKind::ForwardCollision,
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
                    kind: WarningKind::FollowingDistance,
                    track_id: id,
                    distance_m: range.distance_m,
                    ttc_s: None,
                    headway_s: Some(headway),
                    message: format!(
                        "too close: {headway:.1} s behind at {:.0} km/h; keep {:.0} s ({:.0} m)",
                        crate::units::mps_to_kmh(v),
                        self.min_headway_s,
                        v * self.min_headway_s
                    ),
                });
            }
        }
        out
    }
}
