//! Warnings and driver alerts, as a frame's record carries them.

use serde::Serialize;

use super::TrackId;

/// The kinds of driver warning; the JSON `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Time to collision below the threshold.
    ForwardCollision,
    /// Time headway below the threshold.
    FollowingDistance,
    /// A live stream was lost and is back: on its first frame after the return.
    StreamInterrupted,
}

/// A warning in the JSON `warnings` array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// What the warning is about.
    pub kind: WarningKind,
    /// The track it concerns (absent for a stream's interruption).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track_id: Option<TrackId>,
    /// Its distance, metres (absent for a stream's interruption).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    /// Time to collision, seconds, for collision warnings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ttc_s: Option<f64>,
    /// Time headway, seconds, for following-distance warnings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub headway_s: Option<f64>,
    /// For a stream's interruption: how long it was away, seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lost_s: Option<f64>,
    /// The warning in words.
    pub message: String,
}

impl Warning {
    /// A live stream back after `lost` away (said to a tenth of a second), lost for
    /// `reason`.
    pub fn stream_back(reason: &str, lost: std::time::Duration) -> Self {
        let lost_s = (lost.as_secs_f64() * 10.0).round() / 10.0;
        Warning {
            kind: WarningKind::StreamInterrupted,
            track_id: None,
            distance_m: None,
            ttc_s: None,
            headway_s: None,
            lost_s: Some(lost_s),
            message: format!("the stream is back after {lost_s:.1} s away: {reason}"),
        }
    }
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
