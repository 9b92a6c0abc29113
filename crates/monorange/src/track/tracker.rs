//! Multi-object tracking by detection (ByteTrack-style): each track's box is
//! predicted by its Kalman filter; confident detections are matched to the
//! predictions first, by IoU, and the leftover low-score detections get a second
//! chance with the tracks still unmatched, so a car that fades to a low score for a
//! few frames keeps its id. Unmatched confident detections start tracks; tracks
//! without a match die after `max_age_s` of the source's own time.

use super::kalman::BoxFilter;
use super::range::{RangeEstimate, RangeFilter};
use crate::frame::MeasuredObject;
use crate::frame::TrackId;
use crate::geometry::match_boxes;

/// Classes a detector confuses from frame to frame (a van is a car in one frame and
/// a truck in the next): a track may take any class of its group.
pub fn class_group(class_name: &str) -> &str {
    match class_name {
        "car" | "truck" | "bus" => "vehicle",
        // A rider merged one frame and not the next is the same road user.
        "bicycle" | "motorcycle" | "cyclist" | "motorcyclist" => "two-wheeler",
        other => other,
    }
}

fn same_group(a: &str, b: &str) -> bool {
    class_group(a) == class_group(b)
}

/// ByteTrack's thresholds and lifetimes.
#[derive(Debug, Clone)]
pub struct TrackerConfig {
    /// Detections at or above this score start tracks and are matched first.
    pub high_score: f32,
    /// Lowest score considered at all (the second pass).
    pub low_score: f32,
    /// IoU a detection needs with a predicted box, first and second pass.
    pub match_iou: f32,
    /// IoU needed in the second, low-score pass.
    pub second_pass_iou: f32,
    /// A track without a match for this long (source time) is dropped.
    pub max_age_s: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            high_score: 0.4,
            low_score: 0.1,
            match_iou: 0.3,
            second_pass_iou: 0.2,
            max_age_s: 1.0,
        }
    }
}

/// One tracked object.
#[derive(Debug, Clone)]
pub struct Track {
    /// Stable id.
    pub id: TrackId,
    /// Detector class.
    pub class_name: std::sync::Arc<str>,
    /// Index of this frame's detection, when the track was matched in this frame.
    pub detection: Option<usize>,
    /// Frames it was matched in.
    pub hits: u32,
    /// When it was last matched, seconds.
    pub last_seen_s: f64,
    boxes: BoxFilter,
    range: Option<RangeFilter>,
}

impl Track {
    /// Its filtered distance and closing speed, when measured.
    pub fn range(&self) -> Option<RangeEstimate> {
        self.range.as_ref().map(RangeFilter::estimate)
    }

    /// Its latest box.
    pub fn bbox(&self) -> crate::geometry::BBox {
        self.boxes.bbox()
    }
}

/// Associates measured objects across frames.
pub trait Tracker: Send {
    /// Updates the tracks with one frame's objects at `ts_s` seconds of source time.
    fn update(&mut self, ts_s: f64, objects: &[MeasuredObject]) -> &[Track];

    /// Forgets every track: a new source begins (ids keep counting up).
    fn reset(&mut self);
}

/// ByteTrack: high-score boxes matched first, then low-score ones to the tracks left.
pub struct ByteTracker {
    config: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u64,
    last_ts_s: Option<f64>,
}

impl ByteTracker {
    /// A tracker with these thresholds.
    pub fn new(config: TrackerConfig) -> Self {
        ByteTracker {
            config,
            tracks: Vec::new(),
            next_id: 1,
            last_ts_s: None,
        }
    }

    fn fold_in(track: &mut Track, ts_s: f64, object: &MeasuredObject, index: usize) {
        track.boxes.update(&object.detection.bbox);
        track.class_name = object.detection.class_name.clone();
        track.detection = Some(index);
        track.hits += 1;
        track.last_seen_s = ts_s;
        let distance = object.distance.as_ref().map(|d| (d.meters, d.sigma_m));
        let height = object.detection.bbox.height_px() as f64;
        match (&mut track.range, distance) {
            (Some(r), _) => r.update(ts_s, distance, height),
            (None, Some((m, s))) => track.range = Some(RangeFilter::new(ts_s, m, s, height)),
            (None, None) => {}
        }
    }
}

impl Tracker for ByteTracker {
    fn reset(&mut self) {
        self.tracks.clear();
        self.last_ts_s = None;
    }

    fn update(&mut self, ts_s: f64, objects: &[MeasuredObject]) -> &[Track] {
        let dt = self.last_ts_s.map_or(0.0, |t| (ts_s - t).max(0.0));
        self.last_ts_s = Some(ts_s);
        for t in &mut self.tracks {
            t.boxes.predict(dt);
            t.detection = None;
        }
        let cfg = self.config.clone();
        let same_kind = |t: &Track, o: &MeasuredObject| same_group(&t.class_name, &o.detection.class_name);
        let mut used = vec![false; objects.len()];
        let mut matched_track = vec![false; self.tracks.len()];
        for (lo, hi, iou) in [
            (cfg.high_score, f32::INFINITY, cfg.match_iou),
            (cfg.low_score, cfg.high_score, cfg.second_pass_iou),
        ]
        .into_iter()
        {
            let cand: Vec<usize> = (0..objects.len())
                .filter(|&i| !used[i] && (lo..hi).contains(&objects[i].detection.score))
                .collect();
            let open: Vec<usize> = (0..self.tracks.len()).filter(|&t| !matched_track[t]).collect();
            let det_boxes: Vec<_> = cand.iter().map(|&i| objects[i].detection.bbox).collect();
            let track_boxes: Vec<_> = open.iter().map(|&t| self.tracks[t].boxes.bbox()).collect();
            for (d, t) in match_boxes(&det_boxes, &track_boxes, iou) {
                let (i, ti) = (cand[d], open[t]);
                if !same_kind(&self.tracks[ti], &objects[i]) {
                    continue;
                }
                used[i] = true;
                matched_track[ti] = true;
                Self::fold_in(&mut self.tracks[ti], ts_s, &objects[i], i);
            }
        }
        let max_age = cfg.max_age_s;
        self.tracks.retain(|t| ts_s - t.last_seen_s <= max_age);
        for (i, o) in objects.iter().enumerate() {
            if used[i] || o.detection.score < cfg.high_score {
                continue;
            }
            let mut track = Track {
                id: TrackId(self.next_id),
                class_name: o.detection.class_name.clone(),
                detection: None,
                hits: 0,
                last_seen_s: ts_s,
                boxes: BoxFilter::new(&o.detection.bbox),
                range: None,
            };
            self.next_id += 1;
            Self::fold_in(&mut track, ts_s, o, i);
            self.tracks.push(track);
        }
        &self.tracks
    }
}
