//! Lanes on real footage and the lead vehicle on KITTI photos: the real binary, the
//! real model, the committed videos with their camera files.

use serde_json::Value;

use crate::common::{bbox_of, fixture, iou, json_lines, monorange, stderr};

/// Runs a video with its camera file and returns its frame records.
fn lanes_of(video: &str, camera: &str) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.jsonl");
    let o = monorange(&[
        "run",
        &fixture(video),
        "--camera",
        &fixture(camera),
        "--json",
        &json.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    json_lines(&json)
}

/// Our lane found in at least 90 % of the frames, 3.0 to 4.2 m wide, and the
/// camera's place in it steady from frame to frame (under 0.1 m).
fn assert_lane_held(name: &str, frames: &[Value]) {
    let width: Vec<Option<f64>> = frames.iter().map(|f| f["lane_width_m"].as_f64()).collect();
    let found = width.iter().flatten().count();
    assert!(
        found * 10 >= frames.len() * 9,
        "{name}: our lane in {found} of {} frames",
        frames.len()
    );
    for w in width.iter().flatten() {
        assert!((3.0..=4.2).contains(w), "{name}: lane {w} m wide");
    }
    let offsets: Vec<f64> = frames.iter().filter_map(|f| f["ego_offset_m"].as_f64()).collect();
    let steps: Vec<f64> = offsets.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    let spread = (steps.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / steps.len() as f64).sqrt();
    assert!(
        spread < 0.1 && steps.iter().all(|s| *s < 0.2),
        "{name}: frame-to-frame offset spread {spread:.3} m"
    );
    for f in frames {
        assert_eq!(f["path_from"] == "lanes", f["lanes"].is_array(), "{name}: {f}");
    }
}

#[test]
fn the_ego_lane_holds_through_the_highway_drive_and_the_short_clip() {
    let drive = lanes_of("udacity/solidWhiteRight.mp4", "udacity/solidWhiteRight.camera.toml");
    assert_lane_held("solidWhiteRight", &drive);
    // Its lines are what they are named for: dashed on our left, solid on the right.
    let kind = |f: &Value, side: &str| {
        f["lanes"]
            .as_array()
            .and_then(|l| l.iter().find(|b| b["side"] == side))
            .map(|b| b["type"].clone())
    };
    let dashed_left = drive
        .iter()
        .filter(|f| kind(f, "ego_left") == Some("dashed".into()))
        .count();
    let solid_right = drive
        .iter()
        .filter(|f| kind(f, "ego_right") == Some("solid".into()))
        .count();
    assert!(
        dashed_left * 10 >= drive.len() * 9 && solid_right * 10 >= drive.len() * 9,
        "{dashed_left} {solid_right}"
    );
    // With no speed given, ours from the dashes: a highway's, and steady.
    let kmh: Vec<f64> = drive
        .iter()
        .filter_map(|f| f["ego_speed_mps"].as_f64())
        .map(|v| v * 3.6)
        .collect();
    assert!(
        kmh.len() * 10 >= drive.len() * 9,
        "a speed in {} of {} frames",
        kmh.len(),
        drive.len()
    );
    assert!(drive
        .iter()
        .all(|f| f["ego_speed_mps"].is_null() || f["ego_speed_source"] == "lane_dashes"));
    let mean = kmh.iter().sum::<f64>() / kmh.len() as f64;
    let sd = (kmh.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / kmh.len() as f64).sqrt();
    assert!(
        (60.0..130.0).contains(&mean) && sd < 0.1 * mean,
        "{mean:.1} ± {sd:.1} km/h"
    );
    assert_lane_held(
        "test_video",
        &lanes_of("udacity/test_video.mp4", "udacity/test_video.camera.toml"),
    );
}

/// Runs a video as it comes, with no camera file, and returns its frame records.
fn frames_without_camera(video: &str) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.jsonl");
    let o = monorange(&["run", &fixture(video), "--json", &json.display().to_string()]);
    assert!(o.status.success(), "{}", stderr(&o));
    json_lines(&json)
}

/// The camera file's height and pitch.
fn camera_file(name: &str) -> (f64, f64) {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let camera: toml::Value = toml::from_str(&text).unwrap();
    (
        camera["mount_height_m"].as_float().unwrap(),
        camera["pitch_deg"].as_float().unwrap(),
    )
}

#[test]
fn with_no_camera_file_the_road_gives_the_camera_and_our_lane_within_the_first_second() {
    // The highway drive: what `calibrate --video` measured from its cars is the
    // reference (1.27 m, 2.6 degrees up).
    let (height_m, pitch_deg) = camera_file("udacity/solidWhiteRight.camera.toml");
    let drive = frames_without_camera("udacity/solidWhiteRight.mp4");
    assert_eq!(drive[0]["camera_estimate"], Value::Null, "nothing to go by yet");
    assert!(drive[0]["lanes_note"]
        .as_str()
        .unwrap()
        .contains("being estimated from the road"));
    assert_lane_held("solidWhiteRight, no camera file", &drive[30..]);
    for f in &drive[30..] {
        let w = f["lane_width_m"].as_f64().unwrap();
        assert!((3.3..=4.2).contains(&w), "frame {}: lane {w} m wide", f["frame"]);
        let e = &f["camera_estimate"];
        assert!(e["source"] == "lanes" || e["source"] == "fused", "{e}");
        assert_eq!(e["scale_ready"], true, "{e}");
    }
    // From the lanes alone (before enough cars were seen for the traffic's line).
    let lanes_only = drive
        .iter()
        .rfind(|f| f["camera_estimate"]["source"] == "lanes")
        .expect("an estimate from the lanes alone");
    let e = &lanes_only["camera_estimate"];
    let (h, p) = (e["height_m"].as_f64().unwrap(), e["pitch_deg"].as_f64().unwrap());
    assert!(
        (h / height_m - 1.0).abs() <= 0.10,
        "lanes: {h} m, the cars: {height_m} m"
    );
    assert!(
        (p - pitch_deg).abs() <= 0.5,
        "lanes: {p} degrees, the cars: {pitch_deg}"
    );
    assert!(e["yaw_deg"].as_f64().unwrap().abs() < 2.0, "{e}");
    // The cars, once enough are seen, are fused in.
    assert_eq!(drive.last().unwrap()["camera_estimate"]["source"], "fused");

    // The 1.5 s clip: too few cars for the traffic's line; the lanes give the camera
    // (its file's height is assumed: 1.2 m, a saloon's windscreen).
    let (height_m, _) = camera_file("udacity/test_video.camera.toml");
    let clip = frames_without_camera("udacity/test_video.mp4");
    assert_lane_held("test_video, no camera file", &clip[10..]);
    let e = &clip.last().unwrap()["camera_estimate"];
    assert_eq!(e["source"], "lanes", "{e}");
    let h = e["height_m"].as_f64().unwrap();
    assert!((h / height_m - 1.0).abs() <= 0.15, "lanes: {h} m, assumed {height_m} m");
}

/// KITTI's label lines: class, 2D box, and the 3D location's x and z.
fn labels(name: &str) -> Vec<(String, [f64; 4], f64, f64)> {
    std::fs::read_to_string(fixture(&format!("kitti/label_2/{name}.txt")))
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|f| f[0] != "DontCare")
        .map(|f| {
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            (f[0].to_string(), [n(4), n(5), n(6), n(7)], n(11), n(13))
        })
        .collect()
}

/// The lane of a road point under the frame's own reading: its lanes' curves, or
/// the straight corridor of 3.5 m.
fn lane_at(frame: &Value, x: f64, z: f64) -> Option<i64> {
    let Some(lanes) = frame["lanes"].as_array() else {
        let lane = (x / 3.5).round() as i64;
        return (lane.abs() <= 3).then_some(lane);
    };
    let at = |side: &str| {
        lanes.iter().find(|b| b["side"] == side).map(|b| {
            let c: Vec<f64> = b["coeffs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            c[0] + c[1] * z + c[2] * z * z
        })
    };
    let (l, r) = (at("ego_left")?, at("ego_right")?);
    Some(if x < l {
        -1
    } else if x > r {
        1
    } else {
        0
    })
}

#[test]
fn on_the_kitti_photos_the_lead_is_the_one_the_labels_put_in_our_lane() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("kitti.jsonl");
    let o = monorange(&[
        "run",
        &fixture("kitti/image_2"),
        "--camera",
        &fixture("kitti/calib/000010.txt"),
        "--json",
        &json.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut leads = 0;
    for frame in json_lines(&json) {
        let name = frame["source"]
            .as_str()
            .unwrap()
            .rsplit('/')
            .next()
            .unwrap()
            .trim_end_matches(".png")
            .to_string();
        let labels = labels(&name);
        // The labels' lead: the nearest labelled vehicle whose 3D position is in our lane.
        let truth = labels
            .iter()
            .filter(|(class, _, x, z)| {
                ["Car", "Van", "Truck"].contains(&class.as_str()) && lane_at(&frame, *x, *z) == Some(0)
            })
            .min_by(|a, b| a.3.total_cmp(&b.3));
        // Ours among the detections a label covers (KITTI leaves far and hidden
        // objects unlabelled): the JSON's lead, or failing it the nearest in lane 0.
        let objects = frame["objects"].as_array().unwrap();
        let labelled = |o: &&Value| labels.iter().any(|(_, b, _, _)| iou(bbox_of(o), *b) >= 0.5);
        let ours = objects
            .iter()
            .filter(labelled)
            .filter(|o| o["lane"] == 0 && ["car", "truck", "bus"].contains(&o["class"].as_str().unwrap()))
            .min_by(|a, b| {
                a["distance_m"]
                    .as_f64()
                    .unwrap()
                    .total_cmp(&b["distance_m"].as_f64().unwrap())
            });
        match (truth, ours) {
            (None, None) => {}
            (Some((_, b, _, z)), Some(o)) => {
                assert!(
                    iou(bbox_of(o), *b) >= 0.5,
                    "{name}: our lead {o} is not the label's at {z} m"
                );
                leads += 1;
                if let Some(flagged) = objects.iter().find(|o| o["lead"] == true).filter(labelled) {
                    assert_eq!(flagged, o, "{name}: the flagged lead");
                }
            }
            (t, o) => panic!("{name}: labels' lead {t:?}, ours {o:?}"),
        }
        assert!(
            objects.iter().filter(|o| o["lead"] == true).count() <= 1,
            "{name}: one lead at most"
        );
    }
    assert!(leads >= 2, "two of the three photos have a car ahead in our lane");
}
