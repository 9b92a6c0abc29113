//! Driver warnings for the lead vehicle's track: forward collision warning on time
//! to collision, and the following-distance (time headway) check.

use super::range::RangeEstimate;
use crate::frame::{Headway, TrackId, Warning, WarningKind};

/// When warnings are raised.
#[derive(Debug, Clone)]
pub struct WarningConfig {
    /// Forward collision warning below this time to collision, seconds.
    pub fcw_ttc_s: f64,
    /// Following-distance warning below this time headway, seconds (the two-second
    /// rule); the headway advisory too.
    pub min_headway_s: f64,
    /// Headway alert below this, seconds.
    pub hmw_alert_s: f64,
    /// An alert's condition must hold this long before it starts, seconds.
    pub alert_onset_s: f64,
    /// A started alert stays on at least this long, seconds.
    pub alert_hold_s: f64,
    /// Then it falls once its condition has been lower this long, seconds.
    pub alert_release_s: f64,
    /// No lane departure alerts below this speed when our speed is known, m/s.
    pub ldw_min_speed_mps: f64,
}

impl Default for WarningConfig {
    fn default() -> Self {
        WarningConfig {
            fcw_ttc_s: 2.5,
            min_headway_s: 2.0,
            hmw_alert_s: 0.6,
            alert_onset_s: 0.1,
            alert_hold_s: 1.0,
            alert_release_s: 0.3,
            ldw_min_speed_mps: 55.0 / 3.6,
        }
    }
}

impl WarningConfig {
    /// The lead's time headway at our speed `ego_speed_mps`, with its level by these
    /// settings: advisory under the following distance, alert under `hmw_alert_s`,
    /// none for a gap that opens.
    pub fn headway(&self, id: TrackId, range: &RangeEstimate, ego_speed_mps: Option<f64>) -> Option<Headway> {
        super::alerts::headway(
            id,
            range.distance_m,
            range.closing_speed_mps,
            ego_speed_mps?,
            self.min_headway_s,
            self.hmw_alert_s,
        )
    }

    /// The warnings for the nearest in-path object: the collision warning from its
    /// range, the following-distance warning from its `headway` (see
    /// [`WarningConfig::headway`]) at our speed `ego_speed_mps`.
    pub fn warnings(
        &self,
        id: TrackId,
        range: &RangeEstimate,
        ego_speed_mps: Option<f64>,
        headway: Option<&Headway>,
    ) -> Vec<Warning> {
        let mut out = Vec::new();
        if let Some(ttc) = range.ttc_s.filter(|t| *t < self.fcw_ttc_s) {
            out.push(Warning {
                kind: WarningKind::ForwardCollision,
                track_id: Some(id),
                distance_m: Some(range.distance_m),
                ttc_s: Some(ttc),
                headway_s: None,
                lost_s: None,
                message: format!("brake: collision in {ttc:.1} s at {:.1} m", range.distance_m),
            });
        }
        // A headway with a level is under the following distance and not opening (a
        // car pulling away, one that cut in faster than us, is no danger).
        let close = headway.filter(|h| h.level.is_some() && h.headway_s < self.min_headway_s);
        if let (Some(h), Some(v)) = (close, ego_speed_mps) {
            let headway = h.headway_s;
            out.push(Warning {
                kind: WarningKind::FollowingDistance,
                track_id: Some(id),
                distance_m: Some(range.distance_m),
                ttc_s: None,
                headway_s: Some(headway),
                lost_s: None,
                message: format!(
                    "too close: {headway:.1} s behind at {:.0} km/h; keep {:.0} s ({:.0} m)",
                    crate::units::mps_to_kmh(v),
                    self.min_headway_s,
                    v * self.min_headway_s
                ),
            });
        }
        out
    }
}
