//! `run --mcap`: a recording of the bundled clip read back with the `mcap` crate and
//! the Foxglove schemas' own decoders.

use std::collections::BTreeMap;

use foxglove::messages::{CameraCalibration, CompressedImage, FrameTransform, ImageAnnotations, SceneUpdate};
use foxglove::Decode;
use serde_json::Value;

use super::common::{fixture, json_lines, monorange, stderr};

/// Every message of a recording by topic: (log time, bytes), in file order, with
/// each topic's schema name and message encoding.
struct Recording {
    messages: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    schemas: BTreeMap<String, (String, String)>,
}

fn read(path: &std::path::Path) -> Recording {
    let bytes = std::fs::read(path).unwrap();
    let mut rec = Recording {
        messages: BTreeMap::new(),
        schemas: BTreeMap::new(),
    };
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("every message reads");
        let topic = m.channel.topic.clone();
        let schema = m.channel.schema.as_ref().map_or(String::new(), |s| s.name.clone());
        rec.schemas
            .insert(topic.clone(), (schema, m.channel.message_encoding.clone()));
        rec.messages
            .entry(topic)
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    rec
}

#[test]
fn a_recording_of_the_clip_holds_every_frame_and_object_on_the_sources_time_line() {
    let dir = tempfile::tempdir().unwrap();
    let (mcap, json) = (dir.path().join("run.mcap"), dir.path().join("run.jsonl"));
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--camera",
        &fixture("udacity/test_video.camera.toml"),
        "--mcap",
        mcap.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&json);
    assert_eq!(frames.len(), 38);
    let rec = read(&mcap);

    let want = [
        ("/camera/image", "foxglove.CompressedImage", "protobuf"),
        ("/camera/annotations", "foxglove.ImageAnnotations", "protobuf"),
        ("/camera/calibration", "foxglove.CameraCalibration", "protobuf"),
        ("/tf", "foxglove.FrameTransform", "protobuf"),
        ("/scene", "foxglove.SceneUpdate", "protobuf"),
        ("/monorange/frame", "monorange.Frame", "json"),
    ];
    for (topic, schema, encoding) in want {
        assert_eq!(
            rec.schemas.get(topic),
            Some(&(schema.to_string(), encoding.to_string())),
            "{topic}: {:?}",
            rec.schemas
        );
        assert_eq!(rec.messages[topic].len(), frames.len(), "one {topic} message per frame");
    }

    // Stamped with ts_ms, never going back.
    let times: Vec<u64> = rec.messages["/camera/image"].iter().map(|m| m.0).collect();
    for (t, f) in times.iter().zip(&frames) {
        assert_eq!(*t, (f["ts_ms"].as_f64().unwrap() * 1e6).round() as u64, "{f}");
    }
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    assert!(times.last() > times.first(), "a video's frames are apart in time");

    for (i, frame) in frames.iter().enumerate() {
        // The frame record is the JSON line itself.
        let recorded: Value = serde_json::from_slice(&rec.messages["/monorange/frame"][i].1).unwrap();
        assert_eq!(&recorded, frame, "frame {i}");
        // The raw frame as JPEG, at the frame's size.
        let image = CompressedImage::decode(&rec.messages["/camera/image"][i].1[..]).unwrap();
        assert_eq!(image.format, "jpeg");
        let decoded = image::load_from_memory(&image.data).unwrap();
        assert_eq!((decoded.width(), decoded.height()), (1280, 720));
        // Every object's box outlined at its pixels, with its label.
        let objects = frame["objects"].as_array().unwrap();
        let notes = ImageAnnotations::decode(&rec.messages["/camera/annotations"][i].1[..]).unwrap();
        let outlines: Vec<_> = notes.points.iter().filter(|p| p.r#type == 2).collect();
        assert_eq!(outlines.len(), objects.len(), "frame {i}");
        assert_eq!(notes.texts.len(), objects.len(), "frame {i}");
        for (object, outline) in objects.iter().zip(&outlines) {
            let b: Vec<f64> = object["box"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let (x1, y1) = (outline.points[0].x, outline.points[0].y);
            let (x2, y2) = (outline.points[2].x, outline.points[2].y);
            assert!(
                (x1 - b[0]).abs() < 0.1 && (y1 - b[1]).abs() < 0.1,
                "{object} {outline:?}"
            );
            assert!(
                (x2 - b[2]).abs() < 0.1 && (y2 - b[3]).abs() < 0.1,
                "{object} {outline:?}"
            );
        }
        // Every placed object stands on the road where the JSON puts it.
        let scene = SceneUpdate::decode(&rec.messages["/scene"][i].1[..]).unwrap();
        let cubes: Vec<_> = scene.entities.iter().filter(|e| !e.cubes.is_empty()).collect();
        let placed: Vec<&Value> = objects.iter().filter(|o| !o["position_m"].is_null()).collect();
        assert_eq!(cubes.len(), placed.len(), "frame {i}");
        for (object, entity) in placed.iter().zip(&cubes) {
            let p = entity.cubes[0].pose.as_ref().unwrap().position.as_ref().unwrap();
            let xz = &object["position_m"];
            assert!((p.x - xz[1].as_f64().unwrap()).abs() < 0.01, "forward: {object}");
            assert!((p.y + xz[0].as_f64().unwrap()).abs() < 0.01, "left: {object}");
            if let Some(id) = object["track_id"].as_u64() {
                assert_eq!(entity.id, format!("track-{id}"));
            }
        }
        // The camera's pinhole model and its place above the road, from the camera file.
        let k = CameraCalibration::decode(&rec.messages["/camera/calibration"][i].1[..]).unwrap();
        assert_eq!((k.width, k.height, k.k.len(), k.p.len()), (1280, 720, 9, 12));
        let tf = FrameTransform::decode(&rec.messages["/tf"][i].1[..]).unwrap();
        assert_eq!(
            (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
            ("road", "camera")
        );
        assert!(tf.translation.unwrap().z > 0.5);
    }
    // The layout in docs/ shows topics the recording has, and fields its records have.
    let layout = std::fs::read_to_string(fixture("../docs/foxglove-layout.json")).unwrap();
    let layout: Value = serde_json::from_str(&layout).unwrap();
    let mut paths = Vec::new();
    strings_in(&layout, &mut paths);
    let topics: Vec<&String> = paths.iter().filter(|p| p.starts_with('/')).collect();
    assert!(topics.len() >= 8, "{topics:?}");
    for path in topics {
        let topic = path.split(['.', '{']).next().unwrap();
        // The log topic has messages only where there are warnings (none in this clip).
        let quiet = topic == "/monorange/log" && frames.iter().all(|f| f["warnings"] == serde_json::json!([]));
        assert!(
            rec.messages.contains_key(topic) || quiet,
            "the layout's {path}: no such topic"
        );
        if let Some(field) = path.strip_prefix("/monorange/frame.objects[:]") {
            let field = field.rsplit('.').next().unwrap();
            assert!(
                frames[0]["objects"][0].get(field).is_some(),
                "the layout's {path}: no field {field}"
            );
        }
    }
    let placed: usize = frames
        .iter()
        .map(|f| {
            f["objects"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|o| !o["position_m"].is_null())
                .count()
        })
        .sum();
    assert!(placed > 20, "the clip's cars are placed: {placed}");
}

#[test]
fn a_recording_that_cannot_be_written_is_named_and_the_json_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.jsonl");
    let blocked = dir.path().join("a-file");
    std::fs::write(&blocked, "not a folder").unwrap();
    let mcap = blocked.join("run.mcap");
    let o = monorange(&[
        "run",
        &fixture("udacity/test_video.mp4"),
        "--mcap",
        mcap.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("run.mcap"), "{err}");
    assert_eq!(json_lines(&json).len(), 38, "{err}");
}

/// Every string in a JSON value, keys included.
fn strings_in(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| strings_in(x, out)),
        Value::Object(o) => o.iter().for_each(|(k, x)| {
            out.push(k.clone());
            strings_in(x, out);
        }),
        _ => {}
    }
}
