//! Mount heights and pitches of labelled samples, one recording day (calibration) at
//! a time, from their own car boxes, as `calibrate --video` finds them for a drive:
//! how `eval --self-calibrate` scores estimators on cameras it was not told about.

use crate::eval::dataset::Sample;
use crate::eval::folds::calibration_key;
use crate::mount::{estimate_mount, usable, CarBox};

/// Height of a car's label box, metres: KITTI's mean car height (detector boxes are
/// shorter; see [`CAR_BOX_HEIGHT_M`]).
pub const LABEL_CAR_HEIGHT_M: f64 = 1.53;

/// Labelled samples with each calibration's (recording day's) mount height and
/// pitch estimated from its own car boxes, no distances used, as `calibrate --video`
/// does for a drive; with a line per calibration saying what it found. A
/// calibration whose boxes cannot fix them keeps its camera, and says so.
pub fn self_calibrated(samples: &[&Sample], car_height_m: f64) -> (Vec<Sample>, Vec<String>) {
    let mut groups: std::collections::BTreeMap<(i64, i64, i64), Vec<usize>> = Default::default();
    for (i, s) in samples.iter().enumerate() {
        groups.entry(calibration_key(&s.camera)).or_default().push(i);
    }
    let mut out: Vec<Sample> = samples.iter().map(|s| (*s).clone()).collect();
    let mut notes = Vec::new();
    for members in groups.values() {
        let camera = samples[members[0]].camera.clone();
        let boxes: Vec<CarBox> = members
            .iter()
            .map(|&i| samples[i])
            .filter(|s| s.class == Some("car") && usable(&s.bbox, s.camera.width, s.camera.height))
            .map(|s| CarBox {
                frame: s.frame.as_deref().and_then(|f| f.parse().ok()).unwrap_or(s.line as u64),
                bbox: s.bbox,
            })
            .collect();
        let label = format!("fx {:.2}, cx {:.2}, cy {:.2}", camera.fx, camera.cx, camera.cy);
        match estimate_mount(&boxes, &camera, car_height_m) {
            Ok(m) => {
                notes.push(format!(
                    "calibration {label}: camera {:.2} +- {:.2} m high, pitch {:.2} +- {:.2} degrees, from {} car boxes ({} narrower than tall and {} behind a nearer car left out)",
                    m.mount_height_m, m.mount_height_sd_m, m.pitch_deg, m.pitch_sd_deg, m.boxes_used, m.dropped.narrow, m.dropped.hidden
                ));
                for &i in members {
                    m.apply(&mut out[i].camera);
                }
            }
            Err(e) => notes.push(format!("calibration {label}: keeps its camera: {e}")),
        }
    }
    (out, notes)
}
