//! Tracking and driver assistance: stable ids across frames, a filtered distance with
//! its closing speed and time to collision per track, and warnings for the object
//! in our path.

pub(crate) mod alerts;
pub(crate) mod departure;
pub(crate) mod ego;
pub(crate) mod kalman;
pub(crate) mod range;
pub(crate) mod tracker;
pub(crate) mod warn;

use crate::frame::{Alert, AlertEvent, AlertKind, AlertLevel, DepartureSide, TrackId, TrackInfo, Warning, WarningKind};
pub use alerts::{LatchTimes, HEADWAY_SHOWN_S};
pub use departure::DepartureConfig;
pub use ego::EgoSpeed;
pub use range::{RangeEstimate, RangeFilter};
pub use tracker::{ByteTracker, Track, Tracker, TrackerConfig};
pub use warn::WarningConfig;

use crate::frame::{Distance, EgoSpeedSource, EgoSpeedUsed, FrameResult};

/// Boxes of the same object under two classes of one group (the detector's NMS is
/// per class, so a van can come out as a car and as a truck): the weaker one goes,
/// or it would start a second track.
const DUPLICATE_IOU: f32 = 0.7;

fn drop_cross_class_duplicates(result: &mut FrameResult) {
    let objects = &result.objects;
    let keep: Vec<bool> = (0..objects.len())
        .map(|i| {
            let a = &objects[i].detection;
            !objects.iter().enumerate().any(|(j, o)| {
                let b = &o.detection;
                j != i
                    && a.class_name != b.class_name
                    && tracker::class_group(&a.class_name) == tracker::class_group(&b.class_name)
                    && (b.score > a.score || (b.score == a.score && j < i))
                    && a.bbox.iou(&b.bbox) > DUPLICATE_IOU
            })
        })
        .collect();
    let mut k = keep.iter();
    result.objects.retain(|_| *k.next().unwrap_or(&true));
}

/// The tracker, the warning rules and the ego speed, applied frame by frame.
pub struct TrackingStage {
    tracker: Box<dyn Tracker>,
    warnings: WarningConfig,
    ego: EgoSpeed,
    min_untracked_score: f32,
    /// Consecutive frames each warning kind has held, per track.
    streaks: Vec<(Option<TrackId>, WarningKind, u32)>,
    alerts: AlertMonitor,
}

/// The alerts' states over a drive.
#[derive(Debug, Clone)]
struct AlertMonitor {
    times: LatchTimes,
    headway: alerts::Latch,
    collision: alerts::Latch,
    departure: alerts::Latch,
    watch: departure::DepartureWatch,
    /// The track or side each alert on concerns.
    headway_track: Option<TrackId>,
    collision_track: Option<TrackId>,
    departure_side: Option<DepartureSide>,
}

impl AlertMonitor {
    fn new(times: LatchTimes, departure: DepartureConfig) -> AlertMonitor {
        AlertMonitor {
            times,
            headway: Default::default(),
            collision: Default::default(),
            departure: Default::default(),
            watch: departure::DepartureWatch::new(departure),
            headway_track: None,
            collision_track: None,
            departure_side: None,
        }
    }

    fn reset(&mut self) {
        *self = AlertMonitor::new(self.times, self.watch.config());
    }

    /// Updates every alert at `ts_s` from the frame's headway, warnings and road.
    fn update(&mut self, ts_s: f64, ego_mps: Option<f64>, result: &mut FrameResult) {
        let collision = result.warnings.iter().find(|w| w.kind == WarningKind::ForwardCollision);
        let side = self.watch.update(ts_s, result.road.as_ref(), ego_mps);
        let headway = result.headway;
        // Who each alert concerns: the latest known, kept while it holds.
        self.headway_track = headway.map(|h| h.track_id).or(self.headway_track);
        self.collision_track = collision.and_then(|w| w.track_id).or(self.collision_track);
        self.departure_side = side.or(self.departure_side);
        let times = self.times;
        // Each alert: its condition now, its state, and whom or which side it concerns.
        let alerts = [
            (
                AlertKind::Headway,
                headway.and_then(|h| h.level),
                &mut self.headway,
                self.headway_track,
                None,
            ),
            (
                AlertKind::ForwardCollision,
                collision.map(|_| AlertLevel::Alert),
                &mut self.collision,
                self.collision_track,
                None,
            ),
            (
                AlertKind::LaneDeparture,
                side.map(|_| AlertLevel::Alert),
                &mut self.departure,
                None,
                self.departure_side,
            ),
        ];
        for (kind, condition, latch, track_id, side) in alerts {
            let (level, event) = latch.update(ts_s, condition, times);
            if let Some((event, level)) = event {
                result.alert_events.push(AlertEvent {
                    kind,
                    event,
                    level,
                    ts_ms: ts_s * 1000.0,
                    track_id,
                    side,
                });
            }
            if let (Some(level), Some(since)) = (level, latch.since_s()) {
                result.alerts.push(Alert {
                    kind,
                    level,
                    since_ms: since * 1000.0,
                    track_id,
                    side,
                });
            }
        }
    }
}

/// A warning is raised once its condition has held this many frames in a row, so a
/// single noisy estimate does not sound an alarm (at 25 FPS: 0.08 s of latency).
const WARNING_PERSISTENCE_FRAMES: u32 = 3;

impl TrackingStage {
    /// Tracking with this tracker, these warnings and our speed.
    pub fn new(tracker: Box<dyn Tracker>, warnings: WarningConfig, ego: EgoSpeed) -> Self {
        let times = LatchTimes {
            onset_s: warnings.alert_onset_s,
            hold_s: warnings.alert_hold_s,
            release_s: warnings.alert_release_s,
        };
        let departure = DepartureConfig {
            min_speed_mps: warnings.ldw_min_speed_mps,
            ..DepartureConfig::default()
        };
        TrackingStage {
            tracker,
            warnings,
            ego,
            min_untracked_score: 0.0,
            streaks: Vec::new(),
            alerts: AlertMonitor::new(times, departure),
        }
    }

    /// Drops objects below this score that no track took. The tracker wants the
    /// low-score detections for its second pass, the output only the confident ones.
    pub fn with_min_untracked_score(mut self, score: f32) -> Self {
        self.min_untracked_score = score;
        self
    }

    /// Starts afresh for a new source.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.streaks.clear();
        self.alerts.reset();
    }

    /// The warnings whose condition has held long enough. Each kind keeps its own
    /// count; a frame without the condition (or another track) restarts it.
    fn persistent(&mut self, candidates: Vec<Warning>) -> Vec<Warning> {
        let mut streaks: Vec<(Option<TrackId>, WarningKind, u32)> = Vec::new();
        let mut out = Vec::new();
        for w in candidates {
            let before = self
                .streaks
                .iter()
                .find(|(id, kind, _)| *id == w.track_id && *kind == w.kind)
                .map_or(0, |s| s.2);
            streaks.push((w.track_id, w.kind, before + 1));
            if before + 1 >= WARNING_PERSISTENCE_FRAMES {
                out.push(w);
            }
        }
        self.streaks = streaks;
        out
    }

    /// Tracks the frame's objects (at `ts_s` seconds of source time): each matched
    /// object gets its track, and its distance is replaced by the track's filtered one.
    /// Which lane each is in is decided after, on the filtered distances.
    pub fn apply(&mut self, ts_s: f64, result: &mut FrameResult) {
        drop_cross_class_duplicates(result);
        let tracks = self.tracker.update(ts_s, &result.objects);
        for track in tracks {
            let Some(i) = track.detection else { continue };
            let Some(object) = result.objects.get_mut(i) else {
                continue;
            };
            let range = track.range();
            let raw = object.distance.as_ref().map(|d| d.meters);
            if let (Some(r), Some(d)) = (range, object.distance.as_mut()) {
                *d = Distance {
                    meters: r.distance_m,
                    sigma_m: Some(r.sigma_m),
                    method: d.method,
                };
            }
            object.track = Some(TrackInfo {
                id: track.id,
                closing_speed_mps: range.map(|r| r.closing_speed_mps),
                ttc_s: range.and_then(|r| r.ttc_s),
                in_path: false,
                raw_distance_m: raw,
            });
        }
        let min = self.min_untracked_score;
        result.objects.retain(|o| o.track.is_some() || o.detection.score >= min);
    }

    /// The warnings for the lead vehicle (marked by [`crate::road::assign`]) that
    /// have held long enough.
    pub fn warn(&mut self, ts_s: f64, result: &mut FrameResult) {
        // The track's filtered range, as `apply` left it on the object.
        let lead = result.objects.iter().filter(|o| o.place.lead).find_map(|o| {
            let (t, d) = o.track.as_ref().zip(o.distance.as_ref())?;
            let range = RangeEstimate {
                distance_m: d.meters,
                sigma_m: d.sigma_m?,
                closing_speed_mps: t.closing_speed_mps?,
                ttc_s: t.ttc_s,
            };
            Some((t.id, range))
        });
        // Our speed as given, else as the dashes on the road tell it.
        result.ego_speed = match self.ego.at(ts_s) {
            Some(mps) => Some(EgoSpeedUsed {
                mps,
                sigma_mps: None,
                source: EgoSpeedSource::Given,
            }),
            None => result.road.as_ref().and_then(|r| r.ego_speed).map(EgoSpeedUsed::from),
        };
        let ego_mps = result.ego_speed.map(|s| s.mps);
        let headway = lead.and_then(|(id, r)| self.warnings.headway(id, &r, ego_mps));
        let candidates = match lead {
            Some((id, r)) => self.warnings.warnings(id, &r, ego_mps, headway.as_ref()),
            None => Vec::new(),
        };
        result.warnings.extend(self.persistent(candidates));
        result.headway = headway;
        self.alerts.update(ts_s, ego_mps, result);
    }
}

#[cfg(test)]
mod scenario_tests;
