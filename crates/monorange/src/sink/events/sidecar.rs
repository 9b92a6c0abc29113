//! A clip's sidecar: what raised it, when, on which input, and the series of the
//! tracks it concerns, as JSON beside the video.

use serde::Serialize;

use super::{EventConfig, OpenClip};
use crate::frame::{AlertEvent, AlertKind, CameraEstimate, DepartureSide, TrackId};

/// One tracked object on one frame of a clip.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub(super) struct TrackSample {
    #[serde(skip)]
    pub track_id: TrackId,
    /// Source milliseconds.
    pub ts_ms: f64,
    pub distance_m: Option<f64>,
    pub ttc_s: Option<f64>,
    pub closing_speed_mps: Option<f64>,
}

/// The series of one track over the clip.
#[derive(Debug, Serialize)]
pub(super) struct TrackSeries {
    track_id: TrackId,
    samples: Vec<TrackSample>,
}

/// The sidecar's JSON.
#[derive(Debug, Serialize)]
pub(super) struct Sidecar {
    /// The video's file name.
    clip: String,
    /// The input the frames came from.
    source: String,
    /// The alert that opened the clip.
    kind: AlertKind,
    #[serde(skip_serializing_if = "Option::is_none")]
    track_id: Option<TrackId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    side: Option<DepartureSide>,
    /// When it opened, UTC (`YYYYMMDDTHHMMSSZ`).
    utc: String,
    /// The opening alert's time, and the first and last frames', source milliseconds.
    alert_ts_ms: f64,
    start_ts_ms: f64,
    end_ts_ms: f64,
    /// The first and last frames' indices in the input.
    first_frame: u64,
    last_frame: u64,
    /// The clip's frames, and of them those the pipeline measured (the others are
    /// frames of a live source it dropped, shown as the one before).
    frames: usize,
    measured_frames: usize,
    fps: f64,
    pre_s: f64,
    post_s: f64,
    /// The camera's mount at the alert, when one was known.
    camera_estimate: Option<CameraEstimate>,
    /// The alerts that opened or made the clip longer.
    alerts: Vec<AlertEvent>,
    /// Every alert event on the clip's frames.
    alert_events: Vec<AlertEvent>,
    /// Distance, time to collision and closing speed of the tracks the alerts concern.
    tracks: Vec<TrackSeries>,
}

impl Sidecar {
    pub(super) fn new(clip: &OpenClip, source: &str, fps: f64, config: &EventConfig) -> Self {
        let moments = &clip.moments;
        let mut ids: Vec<TrackId> = clip.triggers.iter().filter_map(|t| t.track_id).collect();
        ids.sort();
        ids.dedup();
        let tracks = ids
            .into_iter()
            .map(|id| TrackSeries {
                track_id: id,
                samples: moments
                    .iter()
                    .flat_map(|m| m.tracks.iter().filter(|s| s.track_id == id).cloned())
                    .collect(),
            })
            .collect();
        Sidecar {
            clip: format!("{}.mp4", clip.stem),
            source: source.to_string(),
            kind: clip.first.kind,
            track_id: clip.first.track_id,
            side: clip.first.side,
            utc: super::utc_stamp(clip.utc),
            alert_ts_ms: clip.first.ts_ms,
            start_ts_ms: moments.first().map_or(clip.first.ts_ms, |m| m.ts_ms),
            end_ts_ms: moments.last().map_or(clip.first.ts_ms, |m| m.ts_ms),
            first_frame: moments.first().map_or(0, |m| m.frame),
            last_frame: moments.last().map_or(0, |m| m.frame),
            frames: moments.len(),
            measured_frames: moments.iter().filter(|m| !m.repeated).count(),
            fps,
            pre_s: config.pre_s,
            post_s: config.post_s,
            camera_estimate: clip.camera,
            alerts: clip.triggers.clone(),
            alert_events: moments.iter().flat_map(|m| m.alert_events.iter().cloned()).collect(),
            tracks,
        }
    }
}
