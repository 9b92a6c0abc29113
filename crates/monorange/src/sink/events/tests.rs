use super::*;
use crate::frame::{DepartureSide, TrackId};
use crate::picture::{ColorMatrix, Yuv420Image};

const FPS: f64 = 10.0;

fn frame(index: u64) -> Frame {
    // A moving gradient, so that x264 has something to encode.
    let mut yuv = Yuv420Image::from_pixel(64, 48, [90, 90, 90], ColorMatrix::Bt601);
    let w = 64usize;
    for (i, y) in yuv.planes_mut().0.iter_mut().enumerate() {
        *y = (16 + (i % w * 3 + i / w * 2 + index as usize * 7) % 220) as u8;
    }
    Frame {
        image: yuv.into(),
        source: "drive.mp4".into(),
        index,
        ts_ms: index as f64 * 1000.0 / FPS,
        kind: SourceKind::Video { fps: FPS },
    }
}

fn event(kind: AlertKind, event: EventKind, level: AlertLevel, ts_ms: f64) -> AlertEvent {
    AlertEvent {
        kind,
        event,
        level,
        ts_ms,
        track_id: (kind != AlertKind::LaneDeparture).then_some(TrackId(7)),
        side: (kind == AlertKind::LaneDeparture).then_some(DepartureSide::Left),
    }
}

/// Runs `frames` frames through the sink; `events(i)` are frame i's alert events.
fn run(dir: &Path, config: EventConfig, frames: u64, events: impl Fn(u64, f64) -> Vec<AlertEvent>) -> EventClips {
    let mut clips = EventClips::create(dir, config).unwrap();
    for i in 0..frames {
        let f = frame(i);
        let result = FrameResult {
            alert_events: events(i, f.ts_ms),
            ..FrameResult::default()
        };
        clips.write(&f, &result).unwrap();
    }
    clips.finish().unwrap();
    clips
}

/// `frame`'s result: a forward collision starting when it is frame `at`.
fn collision_at(frame: &Frame, at: u64) -> FrameResult {
    let start = event(
        AlertKind::ForwardCollision,
        EventKind::Start,
        AlertLevel::Alert,
        frame.ts_ms,
    );
    FrameResult {
        alert_events: if frame.index == at { vec![start] } else { vec![] },
        ..FrameResult::default()
    }
}

fn config(pre_s: f64, post_s: f64) -> EventConfig {
    EventConfig {
        pre_s,
        post_s,
        max_bytes: 1 << 30,
    }
}

/// Frames and duration, seconds, as ffprobe reads the file.
fn probe(path: &Path) -> (u64, f64) {
    let out = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,codec_name",
        ])
        .args(["-show_entries", "format=duration", "-of", "json"])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["streams"][0]["codec_name"], "h264");
    let frames = v["streams"][0]["nb_read_frames"].as_str().unwrap().parse().unwrap();
    let duration = v["format"]["duration"].as_str().unwrap().parse().unwrap();
    (frames, duration)
}

fn sidecar(video: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(video.with_extension("json")).unwrap()).unwrap()
}

#[test]
fn a_headway_alert_keeps_the_seconds_around_it_with_its_sidecar_and_thumbnail() {
    let dir = tempfile::tempdir().unwrap();
    // The advisory at 2 s starts no clip; the alert it becomes at 5 s does.
    let clips = run(dir.path(), config(2.0, 3.0), 120, |i, ts| match i {
        20 => vec![event(AlertKind::Headway, EventKind::Start, AlertLevel::Advisory, ts)],
        50 => vec![event(AlertKind::Headway, EventKind::Level, AlertLevel::Alert, ts)],
        _ => vec![],
    });
    assert_eq!(clips.written.len(), 1, "{:?}", clips.written);
    let video = &clips.written[0];
    let name = video.file_name().unwrap().to_str().unwrap();
    assert!(
        name.ends_with("-headway-track7.mp4") && is_clip_file_name(name),
        "{name}"
    );
    // From the key frame at or before 3 s to the first frame after 8 s.
    let (frames, duration) = probe(video);
    assert!((51..=62).contains(&frames), "{frames} frames");
    assert!(duration >= 5.0, "{duration} s");
    let side = sidecar(video);
    assert_eq!(side["kind"], "headway");
    assert_eq!(side["track_id"], 7);
    assert_eq!(side["alert_ts_ms"], 5000.0);
    assert!(side["start_ts_ms"].as_f64().unwrap() <= 3000.0, "{side}");
    assert!(side["end_ts_ms"].as_f64().unwrap() >= 8000.0, "{side}");
    assert_eq!(side["frames"].as_u64(), Some(frames));
    assert_eq!(side["alerts"][0]["level"], "alert");
    assert_eq!(side["source"], "drive.mp4");
    let jpeg = std::fs::read(video.with_extension("jpg")).unwrap();
    assert_eq!(image::load_from_memory(&jpeg).unwrap().width(), 64);
    assert!(!dir.path().join(format!("{name}.part")).exists());
}

#[test]
fn alerts_two_seconds_apart_make_one_clip_and_a_later_one_another() {
    let dir = tempfile::tempdir().unwrap();
    let clips = run(dir.path(), config(1.0, 3.0), 200, |i, ts| match i {
        30 | 50 => vec![event(
            AlertKind::ForwardCollision,
            EventKind::Start,
            AlertLevel::Alert,
            ts,
        )],
        150 => vec![event(AlertKind::LaneDeparture, EventKind::Start, AlertLevel::Alert, ts)],
        _ => vec![],
    });
    assert_eq!(clips.written.len(), 2, "{:?}", clips.written);
    let first = sidecar(&clips.written[0]);
    assert_eq!(first["alerts"].as_array().unwrap().len(), 2, "{first}");
    // It runs to 3 s after the second alert.
    assert!(first["end_ts_ms"].as_f64().unwrap() >= 8000.0, "{first}");
    let second = &clips.written[1];
    assert!(
        second.to_str().unwrap().ends_with("-lane_departure-left.mp4"),
        "{second:?}"
    );
}

#[test]
fn an_alert_near_the_end_keeps_what_the_input_has() {
    let dir = tempfile::tempdir().unwrap();
    let clips = run(dir.path(), config(5.0, 5.0), 40, |i, ts| {
        if i == 35 {
            vec![event(
                AlertKind::ForwardCollision,
                EventKind::Start,
                AlertLevel::Alert,
                ts,
            )]
        } else {
            vec![]
        }
    });
    let (frames, _) = probe(&clips.written[0]);
    // Every frame of the 4 s input: less than pre + post, all there is.
    assert_eq!(frames, 40);
}

#[test]
fn the_size_cap_removes_the_oldest_clip() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(0.5, 0.5);
    cfg.max_bytes = 1;
    // Clips stamped within one second take -2, -3: the names still sort oldest first.
    let clips = run(dir.path(), cfg, 90, |i, ts| {
        if i % 30 == 5 {
            vec![event(
                AlertKind::ForwardCollision,
                EventKind::Start,
                AlertLevel::Alert,
                ts,
            )]
        } else {
            vec![]
        }
    });
    assert_eq!(clips.written.len(), 3);
    let left = list_clips(dir.path());
    assert_eq!(left.len(), 1, "{left:?}");
    assert_eq!(dir.path().join(&left[0].name), clips.written[2]);
    assert_eq!(clips.removed.len(), 6, "two clips with their sidecars and thumbnails");
}

#[test]
fn a_folder_that_cannot_be_written_is_one_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("taken");
    std::fs::write(&file, b"").unwrap();
    let err = EventClips::create(&file.join("clips"), config(5.0, 5.0)).err().unwrap();
    assert!(err.to_string().contains("taken/clips"), "{err}");
}

#[test]
fn frames_a_live_source_dropped_are_filled_so_that_the_clip_keeps_the_sources_time() {
    let dir = tempfile::tempdir().unwrap();
    let mut clips = EventClips::create(dir.path(), config(1.0, 1.0)).unwrap();
    // Every third frame of 10 FPS processed (the others dropped), for 6 s.
    for i in (0..60).step_by(3) {
        let f = frame(i);
        let result = collision_at(&f, 30);
        clips.write(&f, &result).unwrap();
    }
    clips.finish().unwrap();
    let (frames, duration) = probe(&clips.written[0]);
    let side = sidecar(&clips.written[0]);
    let span_s = (side["end_ts_ms"].as_f64().unwrap() - side["start_ts_ms"].as_f64().unwrap()) / 1000.0;
    // A frame every 100 ms of source time, a third of them measured.
    assert_eq!(side["frames"].as_u64(), Some(frames));
    assert!(
        (duration - (span_s + 0.1)).abs() < 0.051,
        "{duration} s for {span_s} s of source"
    );
    let measured = side["measured_frames"].as_u64().unwrap();
    assert!(
        measured * 3 <= frames + 2 && measured * 3 + 3 >= frames,
        "{measured} of {frames}"
    );
}

#[test]
fn a_clip_that_cannot_be_written_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("clips");
    let mut clips = EventClips::create(&events, config(0.5, 0.5)).unwrap();
    // The folder goes away after the start (a card pulled out, say).
    std::fs::remove_dir(&events).unwrap();
    std::fs::write(&events, b"not a folder").unwrap();
    let mut failed = None;
    for i in 0..40 {
        let f = frame(i);
        let result = collision_at(&f, 10);
        if let Err(e) = clips.write(&f, &result) {
            failed = Some(e);
            break;
        }
    }
    let err = failed.or_else(|| clips.finish().err()).expect("an error");
    let text = err.to_string();
    assert!(text.contains("clips") && text.contains("forward_collision"), "{text}");
    assert!(clips.written.is_empty());
}
