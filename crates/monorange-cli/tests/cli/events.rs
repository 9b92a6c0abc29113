//! `run --events`: the seconds around each alert kept as clips, on the real binary
//! and a real drive.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::common::{assert_clear_failure, count_video_frames, fixture, json_lines, monorange, stderr};

/// The flags under which the bundled drive raises a headway alert from its first
/// seconds: the lead 0.7 s ahead at 100 km/h, under an alert level of 1.2 s, found
/// in the corridor (as the tracking test has it), whose settings go into `dir`.
pub(crate) fn headway_alert_flags(dir: &Path) -> Vec<String> {
    let corridor = dir.join("corridor.toml");
    std::fs::write(&corridor, "[road]\ncamera_estimate = \"off\"\n").unwrap();
    let corridor = corridor.to_str().unwrap();
    [
        "--config",
        corridor,
        "--ego-speed-kmh",
        "100",
        "--lane-width-m",
        "12",
        "--hmw-alert-s",
        "1.2",
    ]
    .map(String::from)
    .to_vec()
}

fn run_with_events(dir: &Path, events: &Path, extra: &[&str]) -> std::process::Output {
    let json = dir.join("run.jsonl");
    let flags = headway_alert_flags(dir);
    let mut args = vec!["run", "--track"];
    args.extend(flags.iter().map(String::as_str));
    args.extend([
        "--events",
        events.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--quiet",
    ]);
    args.extend_from_slice(extra);
    monorange(&args)
}

fn files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    found.sort();
    found
}

#[test]
fn a_headway_alert_on_a_real_drive_keeps_one_clip_with_its_sidecar_and_thumbnail() {
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("clips");
    let video = fixture("udacity/test_video.mp4");
    let o = run_with_events(dir.path(), &events, &[&video]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&dir.path().join("run.jsonl"));
    assert_eq!(frames.len(), 38, "every frame's JSON");
    let alert = frames
        .iter()
        .flat_map(|f| f["alert_events"].as_array().unwrap().clone())
        .find(|e| e["kind"] == "headway" && e["level"] == "alert")
        .expect("a headway alert on this drive");
    let clips = files(&events, "mp4");
    assert_eq!(clips.len(), 1, "{clips:?}");
    let name = clips[0].file_name().unwrap().to_str().unwrap().to_string();
    let track = alert["track_id"].as_u64().unwrap();
    assert!(name.ends_with(&format!("-headway-track{track}.mp4")), "{name}");
    // The input is 1.5 s, shorter than 5 s before and after: all of it.
    assert_eq!(count_video_frames(&clips[0]), 38);
    let sidecar: Value = serde_json::from_slice(&std::fs::read(clips[0].with_extension("json")).unwrap()).unwrap();
    assert_eq!(sidecar["clip"], name.as_str());
    assert_eq!(sidecar["alerts"][0], alert, "{sidecar}");
    assert_eq!(
        (sidecar["frames"].as_u64(), sidecar["fps"].as_f64()),
        (Some(38), Some(25.0))
    );
    assert_eq!(sidecar["source"], video.as_str());
    let series = sidecar["tracks"][0]["samples"].as_array().unwrap();
    assert!(
        series.len() >= 30,
        "the track's distance on its frames: {}",
        series.len()
    );
    assert!(series
        .iter()
        .all(|s| s["distance_m"].as_f64().is_some_and(|d| d > 5.0 && d < 40.0)));
    let thumbnail = image::open(clips[0].with_extension("jpg")).expect("a JPEG thumbnail");
    assert_eq!((thumbnail.width(), thumbnail.height()), (640, 360));
    assert!(files(&events, "part").is_empty());
}

#[test]
fn an_events_folder_that_cannot_be_written_is_one_error_and_the_json_is_complete() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("blocker");
    std::fs::write(&blocker, b"x").unwrap();
    let o = run_with_events(
        dir.path(),
        &blocker.join("clips"),
        &[&fixture("udacity/test_video.mp4")],
    );
    assert!(!o.status.success());
    assert_eq!(json_lines(&dir.path().join("run.jsonl")).len(), 38);
    let err = stderr(&o);
    let said: Vec<&str> = err.lines().filter(|l| l.contains("blocker")).collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(said[0].contains("event clips"), "{err}");
}

#[test]
fn clips_without_tracking_are_refused_up_front() {
    let o = monorange(&["run", &fixture("udacity/test1.jpg"), "--events", "clips"]);
    assert_clear_failure(&o, "--track");
    assert!(!Path::new("clips").exists());
}
