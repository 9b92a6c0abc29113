//! How much bf16 inference moves the detections, against f32, on real photos.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use monorange::backend::Precision;
use monorange::eval::matching::match_boxes;
use monorange::{Detection, Detector, DetectorConfig, Input};
use serde::Serialize;

use super::detector::load_detector;

#[derive(Debug, Default, Serialize)]
struct PrecisionReport {
    photos: usize,
    f32_detections: usize,
    bf16_detections: usize,
    /// Pairs with IoU ≥ 0.5 and the same class.
    matched: usize,
    /// Matched pairs whose class differs (counted in neither matched nor the deltas).
    class_changed: usize,
    mean_abs_score_delta: f64,
    max_abs_score_delta: f64,
    mean_iou: f64,
    min_iou: f64,
    /// Largest move of any box edge, pixels.
    mean_edge_delta_px: f64,
    max_edge_delta_px: f64,
}

fn detect_all(photos: &[PathBuf], model: Option<&Path>, precision: Precision) -> anyhow::Result<Vec<Vec<Detection>>> {
    let mut detector = load_detector(model, Some("openvino"), precision, 0, DetectorConfig::default())?;
    let mut out = Vec::new();
    for p in photos {
        let mut source = Input::from_path(p)?.open()?;
        while let Some(frame) = source.next_frame()? {
            out.push(detector.detect(&frame)?);
        }
    }
    Ok(out)
}

pub fn compare(photos: &[PathBuf], model: Option<&Path>, json: bool) -> anyhow::Result<ExitCode> {
    let f32_runs = detect_all(photos, model, Precision::F32)?;
    let bf16_runs = detect_all(photos, model, Precision::Bf16)?;
    let mut r = PrecisionReport {
        photos: f32_runs.len(),
        min_iou: 1.0,
        ..Default::default()
    };
    let (mut score_sum, mut iou_sum, mut edge_sum) = (0.0, 0.0, 0.0);
    for (a, b) in f32_runs.iter().zip(&bf16_runs) {
        r.f32_detections += a.len();
        r.bf16_detections += b.len();
        let boxes = |d: &[Detection]| d.iter().map(|x| x.bbox).collect::<Vec<_>>();
        for (i, j) in match_boxes(&boxes(a), &boxes(b), 0.5) {
            let (x, y) = (&a[i], &b[j]);
            if x.class_id != y.class_id {
                r.class_changed += 1;
                continue;
            }
            r.matched += 1;
            let ds = (x.score - y.score).abs() as f64;
            let iou = x.bbox.iou(&y.bbox) as f64;
            let edge = [
                (x.bbox.x1 - y.bbox.x1),
                (x.bbox.y1 - y.bbox.y1),
                (x.bbox.x2 - y.bbox.x2),
                (x.bbox.y2 - y.bbox.y2),
            ]
            .iter()
            .fold(0.0f32, |m, d| m.max(d.abs())) as f64;
            score_sum += ds;
            iou_sum += iou;
            edge_sum += edge;
            r.max_abs_score_delta = r.max_abs_score_delta.max(ds);
            r.min_iou = r.min_iou.min(iou);
            r.max_edge_delta_px = r.max_edge_delta_px.max(edge);
        }
    }
    let n = r.matched.max(1) as f64;
    r.mean_abs_score_delta = score_sum / n;
    r.mean_iou = iou_sum / n;
    r.mean_edge_delta_px = edge_sum / n;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{} photos: f32 {} detections, bf16 {}; {} matched (IoU >= 0.5, same class), {} changed class",
            r.photos, r.f32_detections, r.bf16_detections, r.matched, r.class_changed
        );
        println!(
            "score |delta|: mean {:.4}, max {:.4};  box IoU: mean {:.4}, min {:.4};  largest edge move: mean {:.2} px, max {:.2} px",
            r.mean_abs_score_delta, r.max_abs_score_delta, r.mean_iou, r.min_iou, r.mean_edge_delta_px, r.max_edge_delta_px
        );
    }
    Ok(ExitCode::SUCCESS)
}
