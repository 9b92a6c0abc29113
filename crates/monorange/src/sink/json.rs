//! One JSON object per frame, in the schema of the command-line contract.

use std::io::Write;
use std::path::PathBuf;

use serde::Serialize;

use super::{FrameResult, Sink};
use crate::error::{Error, Result};
use crate::frame::Frame;

/// One object of a frame record (the JSON contract).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ObjectRecord {
    /// Detector class.
    pub class: String,
    /// The model's class id.
    pub class_id: usize,
    /// Detector score.
    pub score: f64,
    /// `[x1, y1, x2, y2]`, pixels.
    #[serde(rename = "box")]
    pub bbox: [f64; 4],
    /// Distance, metres.
    pub distance_m: Option<f64>,
    /// One standard deviation of the distance, metres.
    pub distance_sigma_m: Option<f64>,
    /// The method that measured it.
    pub method: Option<String>,
    /// Track id, when tracked.
    pub track_id: Option<u64>,
    /// Closing speed, metres per second.
    pub closing_speed_mps: Option<f64>,
    /// Time to collision, seconds.
    pub ttc_s: Option<f64>,
    /// Where it stands, metres: `[x, z]`, right of the camera's axis and forward
    /// (`z` is `distance_m`).
    pub position_m: Option<[f64; 2]>,
    /// One standard deviation of `x`, metres.
    pub lateral_sigma_m: Option<f64>,
    /// Its lane: 0 ours, -1 the one to the left, +1 to the right, ...; `null` off
    /// the road or unknown.
    pub lane: Option<i32>,
    /// The vehicle we follow: the nearest in our lane.
    pub lead: bool,
    /// With tracking: whether the object is in our lane, and this frame's own
    /// estimate before filtering (`distance_m` is then the filtered distance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub in_path: Option<bool>,
    /// The single-frame distance before the track's filter, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw_distance_m: Option<f64>,
}

/// One frame's record (the JSON contract).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FrameRecord {
    /// The input.
    pub source: String,
    /// Frame index in the input.
    pub frame: u64,
    /// Timestamp from the source, milliseconds.
    pub ts_ms: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The measured objects.
    pub objects: Vec<ObjectRecord>,
    /// Warnings of this frame.
    pub warnings: Vec<crate::frame::Warning>,
    /// Scene description, when one is attached.
    pub description: Option<String>,
    /// Who wrote the description.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description_source: Option<crate::frame::DescriptionSource>,
    /// The frame the description is of, when earlier than this one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description_of_frame: Option<u64>,
    /// Why the description is the template's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description_note: Option<String>,
    /// Distances the model stated that no detected object has.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unverified_distances: Option<Vec<String>>,
    /// With `--self-calibrate`: the camera height and pitch this frame was measured with.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera_mount: Option<crate::frame::CameraMount>,
    /// The camera's mount this frame was measured with and where it came from
    /// (`given`, `lanes`, `traffic`, `fused`); `null` while nothing gives it.
    pub camera_estimate: Option<crate::frame::CameraEstimate>,
    /// The lane boundaries found, ours first; `null` when none was (see `lanes_note`).
    pub lanes: Option<Vec<LaneRecord>>,
    /// Why `lanes` is `null`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lanes_note: Option<String>,
    /// Our lane's width, metres, when both its boundaries were found.
    pub lane_width_m: Option<f64>,
    /// How far the camera is right of our lane's centre, metres (negative: left).
    pub ego_offset_m: Option<f64>,
    /// What decided each object's `lane`: `"lanes"` or `"corridor"` (a straight
    /// band of `tracking.lane_width_m` around the camera's axis).
    pub path_from: crate::frame::PathSource,
    /// Our speed, m/s: given (`--ego-speed-*`), or measured from the lane markings'
    /// dashes sliding past; `null` when neither.
    pub ego_speed_mps: Option<f64>,
    /// Its one-sigma spread, m/s, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego_speed_sigma_mps: Option<f64>,
    /// `given` or `lane_dashes`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego_speed_source: Option<crate::frame::EgoSpeedSource>,
    /// With tracking and our speed: the headway to the lead vehicle, its level,
    /// and whether a driver's display shows it (2.5 s or less); `null` otherwise.
    pub headway: Option<crate::frame::Headway>,
    /// The driver alerts on at this frame (headway, forward collision, lane departure).
    pub alerts: Vec<crate::frame::Alert>,
    /// The alerts that start, change level or end at this frame.
    pub alert_events: Vec<crate::frame::AlertEvent>,
}

/// One lane boundary of a frame record (the JSON contract).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LaneRecord {
    /// `ego_left`, `ego_right`, `next_left` or `next_right`.
    pub side: crate::frame::BoundarySide,
    /// `solid` or `dashed`.
    #[serde(rename = "type")]
    pub kind: crate::frame::LineKind,
    /// 0 to 1.
    pub confidence: f64,
    /// Carried over from earlier frames: not seen in this one.
    pub predicted: bool,
    /// Never seen as paint: a lane's width from our lane's other boundary.
    pub inferred: bool,
    /// `[c0, c1, c2]` of `x = c0 + c1 z + c2 z²`, metres on the road.
    pub coeffs: [f64; 3],
    /// The stretch of road it was fitted over, metres ahead.
    pub z_range_m: [f64; 2],
    /// The line in the image, nearest point first, pixels.
    pub polyline: Vec<[f64; 2]>,
}

impl LaneRecord {
    fn new(b: &crate::frame::LaneBoundary) -> Self {
        LaneRecord {
            side: b.side,
            kind: b.kind,
            confidence: round(b.confidence, 2),
            predicted: b.predicted,
            inferred: b.inferred,
            coeffs: [round(b.coeffs[0], 3), round(b.coeffs[1], 5), round(b.coeffs[2], 7)],
            z_range_m: b.z_range_m.map(|z| round(z, 1)),
            polyline: b
                .polyline_px
                .iter()
                .map(|p| p.map(|v| round(f64::from(v), 1)))
                .collect(),
        }
    }
}

fn round(v: f64, decimals: i32) -> f64 {
    let p = 10f64.powi(decimals);
    (v * p).round() / p
}

impl FrameRecord {
    /// The record of a processed frame.
    pub fn new(frame: &Frame, result: &FrameResult) -> Self {
        let road = result.road.as_ref();
        // Tracking says which speed it used; without it, the dashes' reading.
        let ego_speed = result
            .ego_speed
            .or_else(|| road.and_then(|r| r.ego_speed).map(crate::frame::EgoSpeedUsed::from));
        let objects = result
            .objects
            .iter()
            .map(|o| {
                let d = &o.detection;
                let position = o.bearing.zip(o.distance.as_ref()).map(|(b, d)| b.position(d));
                ObjectRecord {
                    class: d.class_name.to_string(),
                    class_id: d.class_id,
                    score: round(d.score as f64, 3),
                    bbox: d.bbox.as_array().map(|v| round(v as f64, 1)),
                    distance_m: o.distance.as_ref().map(|x| round(x.meters, 2)),
                    distance_sigma_m: o.distance.as_ref().and_then(|x| x.sigma_m).map(|s| round(s, 2)),
                    method: o.distance.as_ref().map(|x| x.method.to_string()),
                    track_id: o.track.as_ref().map(|t| t.id.0),
                    closing_speed_mps: o.track.as_ref().and_then(|t| t.closing_speed_mps).map(|v| round(v, 2)),
                    ttc_s: o.track.as_ref().and_then(|t| t.ttc_s).map(|v| round(v, 2)),
                    position_m: position.map(|p| [round(p.x_m, 2), round(p.z_m, 2)]),
                    lateral_sigma_m: position.and_then(|p| p.x_sd_m).map(|s| round(s, 2)),
                    lane: o.place.lane,
                    lead: o.place.lead,
                    in_path: o.track.as_ref().map(|t| t.in_path),
                    raw_distance_m: o.track.as_ref().and_then(|t| t.raw_distance_m).map(|v| round(v, 2)),
                }
            })
            .collect();
        FrameRecord {
            source: frame.source.clone(),
            frame: frame.index,
            ts_ms: round(frame.ts_ms, 3),
            width: frame.width(),
            height: frame.height(),
            objects,
            warnings: result.warnings.clone(),
            ego_speed_mps: ego_speed.map(|s| round(s.mps, 2)),
            ego_speed_sigma_mps: ego_speed.and_then(|s| s.sigma_mps).map(|v| round(v, 2)),
            ego_speed_source: ego_speed.map(|s| s.source),
            headway: result.headway.map(|h| crate::frame::Headway {
                headway_s: round(h.headway_s, 2),
                ..h
            }),
            alerts: result
                .alerts
                .iter()
                .map(|a| crate::frame::Alert {
                    since_ms: round(a.since_ms, 3),
                    ..a.clone()
                })
                .collect(),
            alert_events: result
                .alert_events
                .iter()
                .map(|e| crate::frame::AlertEvent {
                    ts_ms: round(e.ts_ms, 3),
                    ..e.clone()
                })
                .collect(),
            description: result.description.as_ref().map(|d| d.text.clone()),
            description_source: result.description.as_ref().map(|d| d.source),
            description_of_frame: result.description.as_ref().map(|d| d.of_frame),
            description_note: result.description.as_ref().and_then(|d| d.note.clone()),
            unverified_distances: result.description.as_ref().map(|d| d.unverified_distances.clone()),
            camera_mount: result.camera_mount.map(|m| crate::frame::CameraMount {
                height_m: round(m.height_m, 3),
                height_sd_m: round(m.height_sd_m, 3),
                pitch_deg: round(m.pitch_deg, 2),
                pitch_sd_deg: round(m.pitch_sd_deg, 2),
                boxes: m.boxes,
            }),
            camera_estimate: result.camera_estimate.map(|e| crate::frame::CameraEstimate {
                height_m: round(e.height_m, 3),
                height_sigma_m: e.height_sigma_m.map(|v| round(v, 3)),
                pitch_deg: round(e.pitch_deg, 2),
                pitch_sigma_deg: e.pitch_sigma_deg.map(|v| round(v, 2)),
                yaw_deg: e.yaw_deg.map(|v| round(v, 2)),
                ..e
            }),
            lanes: road
                .filter(|r| r.missing.is_none())
                .map(|r| r.boundaries.iter().map(LaneRecord::new).collect()),
            lanes_note: match road {
                Some(r) => r.missing.clone(),
                None => Some("lane finding is off (road.lanes)".into()),
            },
            lane_width_m: road.and_then(|r| r.lane_width_m).map(|w| round(w, 2)),
            ego_offset_m: road.and_then(|r| r.ego_offset_m).map(|x| round(x, 2)),
            path_from: road.map_or(crate::frame::PathSource::Corridor, |r| r.path),
        }
    }
}

/// Writes JSON lines to a file or to standard output.
pub struct JsonLines {
    out: Box<dyn Write + Send>,
    label: PathBuf,
}

impl JsonLines {
    /// `-` means standard output.
    pub fn create(path: &std::path::Path) -> Result<JsonLines> {
        if path.as_os_str() == "-" {
            return Ok(JsonLines {
                out: Box::new(std::io::BufWriter::new(std::io::stdout())),
                label: path.to_path_buf(),
            });
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(JsonLines {
            out: Box::new(std::io::BufWriter::new(file)),
            label: path.to_path_buf(),
        })
    }
}

impl Sink for JsonLines {
    fn write(&mut self, frame: &Frame, result: &FrameResult) -> Result<()> {
        let record = FrameRecord::new(frame, result);
        let line = serde_json::to_string(&record).map_err(|e| Error::Output {
            path: self.label.clone(),
            reason: e.to_string(),
        })?;
        writeln!(self.out, "{line}").map_err(|e| Error::io(&self.label, e))?;
        // Flush per frame so a reader (or a crash) sees every finished frame.
        self.out.flush().map_err(|e| Error::io(&self.label, e))
    }

    fn finish(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.label, e))
    }
}
