//! Runtimes, precisions and `monorange bench` on the real binary.

use serde_json::Value;

use super::common::{assert_clear_failure, bbox_of, fixture, iou, monorange, stderr};

fn objects(o: &std::process::Output) -> Vec<Value> {
    let line = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    let v: Value = serde_json::from_str(&line).expect("a JSON line");
    v["objects"].as_array().cloned().unwrap_or_default()
}

#[test]
fn openvino_in_f32_finds_what_onnx_runtime_finds() {
    let photo = fixture("kitti/image_2/000010.png");
    let run = |backend: &str, precision: &str| {
        let o = monorange(&[
            "run",
            &photo,
            "--backend",
            backend,
            "--precision",
            precision,
            "--json",
            "-",
            "-q",
        ]);
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        objects(&o)
    };
    let ort = run("onnxruntime", "f32");
    let ov = run("openvino", "f32");
    let bf16 = run("openvino", "bf16");
    assert!(ort.len() >= 5, "{ort:?}");
    for (name, other, min_iou) in [("openvino f32", &ov, 0.98), ("openvino bf16", &bf16, 0.9)] {
        assert!(
            other.len().abs_diff(ort.len()) <= 1,
            "{name}: {} vs {} objects",
            other.len(),
            ort.len()
        );
        for a in &ort {
            let best = other.iter().map(|b| iou(bbox_of(a), bbox_of(b))).fold(0.0, f64::max);
            assert!(
                best >= min_iou || a["score"].as_f64().unwrap() < 0.35,
                "{name}: {a} has no twin (best IoU {best})"
            );
        }
    }
    assert_clear_failure(
        &monorange(&["run", &photo, "--backend", "onnxruntime", "--precision", "bf16"]),
        "bf16",
    );
    assert_clear_failure(&monorange(&["run", &photo, "--backend", "tpu"]), "tpu");
    assert_clear_failure(&monorange(&["run", &photo, "--precision", "f8"]), "f8");
}

#[test]
fn bench_reports_every_stage_per_runtime_as_json() {
    let o = monorange(&[
        "bench",
        &fixture("udacity/test_video.mp4"),
        "--iterations",
        "3",
        "--warmup",
        "1",
        "--frames",
        "12",
        "--precision",
        "f32",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let detector = j["detector"].as_array().unwrap();
    let names: Vec<String> = detector
        .iter()
        .map(|d| format!("{}/{}", d["backend"], d["precision"]))
        .collect();
    assert!(
        names.iter().any(|n| n.contains("openvino")) && names.iter().any(|n| n.contains("onnxruntime")),
        "{names:?}"
    );
    for d in detector {
        for stage in ["preprocess", "inference", "postprocess", "total"] {
            assert_eq!(d[stage]["count"], 3, "{d}");
            assert!(d[stage]["median_ms"].as_f64().unwrap() > 0.0, "{d}");
        }
        assert!(d["inference"]["median_ms"].as_f64() <= d["total"]["median_ms"].as_f64());
    }
    let pipeline = j["pipeline"].as_array().unwrap();
    let outputs: Vec<&str> = pipeline.iter().map(|p| p["outputs"].as_str().unwrap()).collect();
    assert!(
        outputs.contains(&"video+json") && outputs.contains(&"json"),
        "{outputs:?}"
    );
    for p in pipeline {
        assert_eq!(p["frames"], 12, "{p}");
        assert!(p["frames_per_s"].as_f64().unwrap() > 0.0);
        assert_eq!(p["stages"]["inference"]["count"], 12);
        assert!(p["peak_rss_mb"].as_f64().unwrap() > 10.0);
    }
}

#[test]
fn bf16_moves_boxes_by_little_on_real_photos() {
    let o = monorange(&["bench", "--compare-precision", &fixture("kitti/image_2"), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(j["photos"], 3);
    assert!(j["matched"].as_u64().unwrap() >= 15, "{j}");
    assert!(j["mean_iou"].as_f64().unwrap() > 0.95, "{j}");
    assert!(j["max_abs_score_delta"].as_f64().unwrap() < 0.1, "{j}");
}
