//! `--imgsz`: inputs fitted to the frame for the static default model, rewritten at
//! load and cached; a model the rewrite does not understand runs at its own size.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

use super::common::{assert_clear_failure, bbox_of, fixture, iou, json_lines, stderr};

/// The binary with its model cache in `cache`.
fn monorange_cached(cache: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_monorange"))
        .args(args)
        .env("MONORANGE_CACHE", cache)
        .output()
        .expect("the monorange binary runs")
}

fn run_video(cache: &Path, imgsz: &str, json: &Path) -> Vec<Value> {
    let video = fixture("udacity/test_video.mp4");
    let json_arg = json.display().to_string();
    let args = [
        "run",
        &video,
        "--imgsz",
        imgsz,
        "--backend",
        "onnxruntime",
        "--json",
        &json_arg,
        "-q",
    ];
    let o = monorange_cached(cache, &args);
    assert!(o.status.success(), "--imgsz {imgsz}: {}", stderr(&o));
    json_lines(json)
}

fn default_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.monorange/models/yolov12n.onnx")
}

#[test]
fn a_fitted_input_finds_the_boxes_of_the_square_one_in_frame_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let square = run_video(&cache, "640x640", &dir.path().join("square.jsonl"));
    let fitted = run_video(&cache, "640", &dir.path().join("fitted.jsonl"));
    assert_eq!((square.len(), fitted.len()), (38, 38));
    // The 16:9 frame ran at 384x640, from a rewrite kept in the cache.
    let cached: Vec<String> = std::fs::read_dir(cache.join("models"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(cached.iter().any(|n| n.ends_with("-384x640.onnx")), "{cached:?}");
    let (mut confident, mut matched) = (0, 0);
    let mut lowest_bottom = 0.0f64;
    for (a, b) in square.iter().zip(&fitted) {
        let theirs = b["objects"].as_array().unwrap();
        for o in theirs {
            let [x1, y1, x2, y2] = bbox_of(o);
            assert!(x1 >= 0.0 && y1 >= 0.0 && x2 <= 1280.0 && y2 <= 720.0, "{o}");
            lowest_bottom = lowest_bottom.max(y2);
        }
        for o in a["objects"].as_array().unwrap() {
            if o["score"].as_f64().unwrap() < 0.5 {
                continue;
            }
            confident += 1;
            let same_class = theirs.iter().filter(|t| t["class"] == o["class"]);
            let best = same_class.map(|t| iou(bbox_of(o), bbox_of(t))).fold(0.0, f64::max);
            matched += usize::from(best >= 0.9);
        }
    }
    assert!(confident >= 60, "{confident} confident boxes");
    assert!(
        matched * 100 >= confident * 95,
        "{matched} of {confident} confident boxes matched"
    );
    // Boxes are in frame pixels, not in the 384-high network input.
    assert!(lowest_bottom > 450.0, "{lowest_bottom}");
}

#[test]
fn sizes_that_are_not_stride_multiples_are_refused_by_name() {
    let photo = fixture("udacity/test1.jpg");
    let o = super::common::monorange(&["run", &photo, "--imgsz", "375x1242"]);
    assert_clear_failure(&o, "--imgsz 375x1242");
    assert!(stderr(&o).contains("multiples of 32"), "{}", stderr(&o));
}

#[test]
fn a_model_the_rewrite_does_not_understand_runs_at_its_own_size_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    // Move one anchor point of the box decoder: still a model, no longer the grid
    // the rewrite knows how to recompute.
    let mut bytes = std::fs::read(default_model()).expect("scripts/setup installs the default model");
    let anchors: Vec<u8> = [0.5f32, 1.5, 2.5, 3.5].iter().flat_map(|v| v.to_le_bytes()).collect();
    let at = bytes
        .windows(anchors.len())
        .position(|w| w == anchors.as_slice())
        .expect("the model holds its anchor points");
    bytes[at..at + 4].copy_from_slice(&0.25f32.to_le_bytes());
    let model = dir.path().join("odd.onnx");
    std::fs::write(&model, bytes).unwrap();
    let photo = fixture("udacity/test1.jpg");
    let model_arg = model.display().to_string();
    let o = monorange_cached(
        &dir.path().join("cache"),
        &[
            "run",
            &photo,
            "--model",
            &model_arg,
            "--backend",
            "onnxruntime",
            "--json",
            "-",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("monorange: note:") && err.contains("runs at its own input size 640x640 only"),
        "{err}"
    );
    let line: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(!line["objects"].as_array().unwrap().is_empty(), "{line}");
}
