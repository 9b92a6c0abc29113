//! `monorange run`: the real binary with the real model and ONNX Runtime (installed
//! by scripts/setup) on the committed road photos and video.

use std::process::Command;

use serde_json::Value;

use super::common::{
    assert_clear_failure, bbox_of, count_video_frames, fixture, fixtures, iou, json_lines, monorange, stderr,
};

/// A KITTI label row: class, truncation, box, depth.
struct Label {
    class: String,
    truncated: f64,
    bbox: [f64; 4],
    z_m: f64,
}

fn kitti_labels(frame: &str) -> Vec<Label> {
    std::fs::read_to_string(fixtures().join(format!("kitti/label_2/{frame}.txt")))
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            Label {
                class: f[0].to_string(),
                truncated: n(1),
                bbox: [n(4), n(5), n(6), n(7)],
                z_m: n(13),
            }
        })
        .collect()
}

#[test]
fn kitti_cars_are_found_with_distances_close_to_the_labels() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        &fixture("kitti/image_2/000010.png"),
        "--camera",
        &fixture("kitti/calib/000010.txt"),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&json);
    assert_eq!(frames.len(), 1);
    let objects = frames[0]["objects"].as_array().unwrap();
    let clear_cars: Vec<Label> = kitti_labels("000010")
        .into_iter()
        .filter(|l| l.class == "Car" && l.truncated == 0.0 && l.bbox[3] - l.bbox[1] >= 25.0)
        .collect();
    assert!(clear_cars.len() >= 5);
    let mut matched = 0;
    for label in &clear_cars {
        let best = objects
            .iter()
            .filter(|o| o["class"] == "car")
            .max_by(|a, b| iou(bbox_of(a), label.bbox).total_cmp(&iou(bbox_of(b), label.bbox)));
        if let Some(o) = best.filter(|o| iou(bbox_of(o), label.bbox) >= 0.5) {
            matched += 1;
            let d = o["distance_m"].as_f64().expect("a matched car has a distance");
            let rel = (d - label.z_m).abs() / label.z_m;
            assert!(rel < 0.3, "car at {} m measured {d} m", label.z_m);
        }
    }
    assert!(
        matched * 10 >= clear_cars.len() * 8,
        "matched {matched} of {}",
        clear_cars.len()
    );
}

#[test]
fn dashcam_still_gives_cars_at_plausible_distances_and_an_annotated_image() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = monorange(&[
        "run",
        &fixture("udacity/test1.jpg"),
        "--out",
        out.to_str().unwrap(),
        "--json",
        "-",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line: Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "source",
        "frame",
        "ts_ms",
        "width",
        "height",
        "objects",
        "warnings",
        "description",
    ] {
        assert!(line.get(key).is_some(), "missing {key}");
    }
    assert_eq!(
        (line["width"].as_u64(), line["height"].as_u64()),
        (Some(1280), Some(720))
    );
    let cars: Vec<&Value> = line["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["class"] == "car")
        .collect();
    assert!(!cars.is_empty());
    for car in cars {
        let d = car["distance_m"].as_f64().unwrap();
        assert!((3.0..120.0).contains(&d), "implausible distance {d}");
        assert!(car["distance_sigma_m"].as_f64().unwrap() > 0.0);
        for key in [
            "class_id",
            "score",
            "box",
            "method",
            "track_id",
            "closing_speed_mps",
            "ttc_s",
            "position_m",
            "lateral_sigma_m",
        ] {
            assert!(car.get(key).is_some(), "missing {key}");
        }
        // x right of the axis and z forward; z is the distance.
        let position = car["position_m"].as_array().unwrap();
        assert_eq!(position[1].as_f64(), Some(d));
        let (x, half_width) = (position[0].as_f64().unwrap(), 0.6 * d);
        assert!(x.abs() < half_width, "x {x} m at {d} m is outside a 65-degree view");
    }
    let annotated = image::open(out.join("test1.jpg")).unwrap();
    assert_eq!((annotated.width(), annotated.height()), (1280, 720));
}

#[test]
fn a_directory_gives_one_json_line_and_one_image_per_photo() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let json = dir.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        &fixture("kitti/image_2"),
        "--camera",
        &fixture("kitti/calib/000010.txt"),
        "--out",
        out.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frames = json_lines(&json);
    assert_eq!(frames.len(), 3);
    for name in ["000010.png", "000142.png", "006211.png"] {
        assert!(out.join(name).is_file(), "{name} not written");
    }
    assert!(frames.iter().all(|f| !f["objects"].as_array().unwrap().is_empty()));
}

#[test]
fn a_video_comes_out_with_as_many_frames_and_json_lines_as_it_has_frames() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixtures().join("udacity/test_video.mp4");
    let frames_in = count_video_frames(&input);
    assert_eq!(frames_in, 38);
    let out = dir.path().join("annotated.mp4");
    let json = dir.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines = json_lines(&json);
    assert_eq!(lines.len() as u64, frames_in);
    assert_eq!(count_video_frames(&out), frames_in);
    // Frame indices and timestamps follow the source: 25 FPS.
    assert_eq!(lines[10]["frame"], 10);
    assert!((lines[10]["ts_ms"].as_f64().unwrap() - 400.0).abs() < 1e-6);
    let with_car = lines
        .iter()
        .filter(|l| l["objects"].as_array().unwrap().iter().any(|o| o["class"] == "car"))
        .count();
    assert!(with_car * 10 >= lines.len() * 9, "cars in only {with_car} frames");
}

#[test]
fn a_video_made_from_photos_keeps_its_frame_count() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("kitti.mp4");
    let made = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-framerate", "10", "-pattern_type", "glob", "-i"])
        .arg(fixtures().join("kitti/image_2/*.png"))
        .args([
            "-vf",
            "crop=trunc(iw/2)*2:trunc(ih/2)*2",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(&video)
        .status()
        .unwrap();
    assert!(made.success());
    let out_dir = dir.path().join("out");
    let json = dir.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        video.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(json_lines(&json).len(), 3);
    assert_eq!(count_video_frames(&out_dir.join("kitti.mp4")), 3);
}

#[test]
fn a_truncated_video_reports_the_damage_and_keeps_the_good_frames() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fixtures().join("udacity/test_video.mp4")).unwrap();
    let truncated = dir.path().join("truncated.mp4");
    std::fs::write(&truncated, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let json = dir.path().join("d.jsonl");
    let out = dir.path().join("out.mp4");
    let o = monorange(&[
        "run",
        truncated.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_clear_failure(&o, "truncated.mp4");
    assert!(stderr(&o).contains("damaged or truncated"));
    let good = json_lines(&json).len() as u64;
    assert!(good >= 10, "only {good} frames survived");
    assert_eq!(count_video_frames(&out), good);
}

#[test]
fn a_video_cut_exactly_between_two_frames_is_reported_too() {
    let dir = tempfile::tempdir().unwrap();
    let source = fixtures().join("udacity/test_video.mp4");
    // Where frame 20's data starts, from the file's index.
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "packet=pos",
            "-of",
            "csv=p=0",
        ])
        .arg(&source)
        .output()
        .unwrap();
    let start: usize = String::from_utf8_lossy(&probe.stdout)
        .lines()
        .nth(20)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let bytes = std::fs::read(&source).unwrap();
    let cut = dir.path().join("cut_between.mp4");
    std::fs::write(&cut, &bytes[..start]).unwrap();
    let json = dir.path().join("d.jsonl");
    let o = monorange(&["run", cut.to_str().unwrap(), "--json", json.to_str().unwrap()]);
    assert_clear_failure(&o, "cut_between.mp4");
    assert!(stderr(&o).contains("20 of the 38 video frames"), "{}", stderr(&o));
    assert_eq!(json_lines(&json).len(), 20, "every frame before the cut is kept");
}

#[test]
fn bad_inputs_get_one_clear_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    std::fs::write(p("notes.jpg"), "not an image").unwrap();
    std::fs::write(p("notes.txt"), "not a video").unwrap();
    std::fs::write(p("model.onnx"), "not a model").unwrap();
    std::fs::create_dir(p("empty")).unwrap();
    let photo = fixture("udacity/test1.jpg");

    assert_clear_failure(&monorange(&["run", &p("missing.png")]), "missing.png");
    assert_clear_failure(&monorange(&["run", &p("notes.jpg")]), "notes.jpg");
    assert_clear_failure(&monorange(&["run", &p("notes.txt")]), "notes.txt");
    assert_clear_failure(&monorange(&["run", &p("empty")]), "empty");
    assert_clear_failure(&monorange(&["run", &photo, "--model", &p("model.onnx")]), "model.onnx");
    assert_clear_failure(&monorange(&["run", &photo, "--camera", &p("notes.txt")]), "notes.txt");
    assert_clear_failure(&monorange(&["run", &photo, "--classes", "car,unicorn"]), "unicorn");
    assert_clear_failure(&monorange(&["run", &photo, "--conf", "1.5"]), "--conf");
    assert_clear_failure(&monorange(&["run", &photo, "--estimator", "magic"]), "magic");

    let o = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["run", &photo, "--backend", "onnxruntime"])
        .env("MONORANGE_ORT_LIB", p("libonnxruntime.so"))
        .output()
        .unwrap();
    assert_clear_failure(&o, "libonnxruntime.so");
    assert!(stderr(&o).contains("scripts/setup"));
    let o = Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(["run", &photo, "--backend", "openvino"])
        .env("MONORANGE_OPENVINO_LIB", p("libopenvino_c.so"))
        .output()
        .unwrap();
    assert_clear_failure(&o, "libopenvino_c.so");
    assert!(stderr(&o).contains("scripts/setup"));
}

#[test]
fn one_bad_file_among_good_ones_does_not_lose_the_good_ones() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, "garbage").unwrap();
    let json = dir.path().join("d.jsonl");
    let o = monorange(&[
        "run",
        bad.to_str().unwrap(),
        &fixture("udacity/test1.jpg"),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_clear_failure(&o, "broken.png");
    assert_eq!(json_lines(&json).len(), 1);
}

#[test]
fn print_config_merges_file_and_flags() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("run.toml");
    std::fs::write(&cfg, "conf = 0.5\niou = 0.6\nestimator = \"pinhole-height\"\n").unwrap();
    let o = monorange(&[
        "run",
        "x.png",
        "--config",
        cfg.to_str().unwrap(),
        "--conf",
        "0.3",
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: toml::Value = toml::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
    // Settings are printed in their sections; files of the first, flat form still read.
    assert_eq!(printed["detector"]["conf"].as_float(), Some(0.3));
    assert_eq!(printed["detector"]["iou"].as_float(), Some(0.6));
    assert_eq!(printed["distance"]["estimator"].as_str(), Some("pinhole-height"));

    std::fs::write(&cfg, "confidence = 0.5\n").unwrap();
    assert_clear_failure(
        &monorange(&["run", "x.png", "--config", cfg.to_str().unwrap()]),
        "confidence",
    );
}

#[test]
fn print_config_resolved_shows_what_auto_became_for_the_input_and_the_settings_keep_auto() {
    let video = fixture("udacity/solidWhiteRight.mp4");
    let o = monorange(&[
        "run",
        &video,
        "--print-config",
        "--resolved",
        "--backend",
        "onnxruntime",
        "--imgsz",
        "1280",
        "--track",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let (asked, resolved) = out
        .split_once("# Resolved for the inputs given:")
        .unwrap_or_else(|| panic!("{out}"));
    // What was asked: auto stays auto, and it still reads back as settings.
    assert!(asked.contains("requests = 0"), "{asked}");
    let cfg: toml::Value = toml::from_str(asked).unwrap();
    assert_eq!(cfg["detector"]["conf"].as_float(), Some(0.25));
    // What a run over this video decides: four in flight, tracking's lower threshold,
    // the input fitted to the video's frames.
    for want in [
        "# [resolved.detector]",
        "# backend = \"onnxruntime\"",
        "# requests = 4",
        "# conf = 0.1",
        "# network_input = \"736x1280 for 960x540 frames\"",
    ] {
        assert!(resolved.lines().any(|l| l == want), "{want} in\n{resolved}");
    }
    // With --realtime a recorded input runs like a camera: one in flight.
    let o = monorange(&["run", &video, "--print-config", "--resolved", "--realtime"]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("# requests = 1"),
        "{}",
        stderr(&o)
    );
    let o = monorange(&["run", &video, "--resolved"]);
    assert!(
        !o.status.success() && stderr(&o).contains("--print-config"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn print_config_without_an_input_shows_every_default_and_reads_back() {
    let o = monorange(&["run", "--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let printed: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(printed["detector"]["conf"].as_float(), Some(0.25));
    assert_eq!(printed["tracking"]["fcw_ttc_s"].as_float(), Some(2.5));
    assert_eq!(printed["describe"]["vlm_model"].as_str(), Some("llava"));
    assert_eq!(printed["camera"]["hfov_deg"].as_float(), Some(65.5));
    assert!(text.contains("# ego_speed_kmh = "), "unset keys are shown: {text}");
    // What is printed is a settings file: fed back, it prints the same.
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("all.toml");
    std::fs::write(&cfg, &text).unwrap();
    let again = monorange(&["run", "--config", cfg.to_str().unwrap(), "--print-config"]);
    assert_eq!(String::from_utf8_lossy(&again.stdout), text);
    // A bad value in a file names the file and the key; from a flag, the flag.
    std::fs::write(&cfg, "[tracking]\nfcw_ttc_s = -1.0\n").unwrap();
    let o = monorange(&["run", "x.png", "--config", cfg.to_str().unwrap()]);
    assert_clear_failure(&o, "all.toml");
    assert_clear_failure(&o, "tracking.fcw_ttc_s");
    assert_clear_failure(&monorange(&["run", "x.png", "--conf", "-0.5"]), "--conf -0.5");
    let d = monorange(&["describe", "--print-config", "--ego-speed-kmh", "50"]);
    let printed: toml::Value = toml::from_str(&String::from_utf8_lossy(&d.stdout)).unwrap();
    assert_eq!(printed["tracking"]["ego_speed_kmh"].as_float(), Some(50.0));
}
