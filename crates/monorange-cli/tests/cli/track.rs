//! `monorange run --track` and the live path, on the real binary and real video.

use std::collections::BTreeMap;

use serde_json::Value;

use super::common::{assert_clear_failure, dropped_frames, fixture, json_lines, monorange, stderr};

#[test]
fn tracked_cars_keep_their_ids_and_carry_closing_speed_and_ttc_fields() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("t.jsonl");
    let out = dir.path().join("t.mp4");
    // The corridor, not the lanes the road's estimate of the camera would find.
    let corridor = dir.path().join("corridor.toml");
    std::fs::write(&corridor, "[road]\ncamera_estimate = \"off\"\n").unwrap();
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--config",
        corridor.to_str().unwrap(),
        "--track",
        "--ego-speed-kmh",
        "100",
        // The cars ahead are one and two lanes to our right: widen "our path" to take them.
        "--lane-width-m",
        "12",
        "--json",
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&json);
    assert_eq!(frames.len(), 38);
    // The two cars close ahead are visible in every frame: two ids, each in (nearly) every frame.
    let mut frames_per_id: BTreeMap<u64, usize> = BTreeMap::new();
    for f in &frames {
        for o in f["objects"].as_array().unwrap() {
            assert!(o.get("closing_speed_mps").is_some() && o.get("ttc_s").is_some());
            if let Some(id) = o["track_id"].as_u64() {
                *frames_per_id.entry(id).or_default() += 1;
            }
        }
    }
    let long_lived: Vec<_> = frames_per_id.values().filter(|&&n| n >= 35).collect();
    assert_eq!(long_lived.len(), 2, "{frames_per_id:?}");
    let last = &frames[37]["objects"].as_array().unwrap()[0];
    assert!(last["closing_speed_mps"].is_number(), "{last}");
    assert!(
        last["raw_distance_m"].is_number() && last["in_path"].is_boolean(),
        "{last}"
    );
    // At 100 km/h a car 15 m ahead is 0.5 s away: a following-distance warning.
    let warned = frames
        .iter()
        .flat_map(|f| f["warnings"].as_array().unwrap().clone())
        .collect::<Vec<Value>>();
    assert!(
        warned
            .iter()
            .any(|w| w["kind"] == "following_distance" && w["headway_s"].as_f64().unwrap() < 2.0),
        "{warned:?}"
    );
    // The lead's headway on the frames that have one, an alert starting for it, and
    // every alert on since a time no later than its frame's.
    let headways: Vec<&Value> = frames.iter().map(|f| &f["headway"]).filter(|h| !h.is_null()).collect();
    assert!(headways.len() > 20, "{} frames with a headway", headways.len());
    for h in &headways {
        assert_eq!(
            h["shown"].as_bool(),
            Some(h["headway_s"].as_f64().unwrap() <= 2.5),
            "{h}"
        );
    }
    let events: Vec<&Value> = frames
        .iter()
        .flat_map(|f| f["alert_events"].as_array().unwrap())
        .collect();
    assert!(
        events.iter().any(|e| e["kind"] == "headway" && e["event"] == "start"),
        "{events:?}"
    );
    for f in &frames {
        for a in f["alerts"].as_array().unwrap() {
            assert!(a["since_ms"].as_f64().unwrap() <= f["ts_ms"].as_f64().unwrap(), "{a}");
            assert!(a["level"] == "advisory" || a["level"] == "alert", "{a}");
        }
    }
    assert!(out.exists());
}

#[test]
fn a_video_played_in_real_time_accounts_for_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("live.jsonl");
    // One inference thread on the portable runtime. Whether this machine keeps up
    // with 25 FPS or not, every frame is either processed or counted as dropped, and
    // the gaps in the source's own timestamps are exactly the dropped frames. (That
    // frames are dropped when the pipeline is slower is the library's
    // `a_live_source_drops_frames_instead_of_falling_behind`, made slow on purpose.)
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--realtime",
        "--backend",
        "onnxruntime",
        "--threads",
        "1",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let dropped = dropped_frames(&err);
    let frames = json_lines(&json);
    assert_eq!(
        frames.len() as u64 + dropped,
        38,
        "every frame is either processed or counted as dropped: {err}"
    );
    // Timestamps are the source's own (40 ms apart), so dropped frames leave gaps.
    let ts: Vec<f64> = frames.iter().map(|f| f["ts_ms"].as_f64().unwrap()).collect();
    assert!(ts.windows(2).all(|w| w[1] > w[0]));
    let missing: f64 = ts.windows(2).map(|w| ((w[1] - w[0]) / 40.0).round() - 1.0).sum();
    let index: Vec<u64> = frames.iter().map(|f| f["frame"].as_u64().unwrap()).collect();
    let trailing = 37 - index.last().copied().unwrap_or(37);
    let leading = index.first().copied().unwrap_or(0);
    assert_eq!(missing as u64 + leading + trailing, dropped, "{index:?}");
}

#[test]
fn bad_tracking_settings_are_refused() {
    let video = fixture("udacity/test_video.mp4");
    assert_clear_failure(&monorange(&["run", &video, "--track", "--fcw-ttc-s=-1"]), "fcw-ttc-s");
    assert_clear_failure(
        &monorange(&["run", &video, "--track", "--hmw-alert-s=0"]),
        "hmw-alert-s",
    );
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("speed.csv");
    std::fs::write(&csv, "ts_ms,speed\n0,10\n").unwrap();
    assert_clear_failure(
        &monorange(&["run", &video, "--track", "--ego-speed-csv", csv.to_str().unwrap()]),
        "speed.csv",
    );
}
