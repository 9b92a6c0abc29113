//! How much reduced-precision inference moves the detections, against a reference,
//! on the same frames.

use serde::Serialize;

use crate::frame::Detection;
use crate::geometry::match_boxes;

/// Two runs of detections over the same frames, compared.
#[derive(Debug, Default, Clone, PartialEq, Serialize)]
pub struct PrecisionReport {
    /// Photos compared.
    pub photos: usize,
    /// Detections of the reference run.
    pub reference_detections: usize,
    /// Detections of the other run.
    pub other_detections: usize,
    /// Pairs with IoU ≥ 0.5 and the same class.
    pub matched: usize,
    /// Matched pairs whose class differs (counted in neither matched nor the deltas).
    pub class_changed: usize,
    /// Mean score difference of matched pairs.
    pub mean_abs_score_delta: f64,
    /// Largest score difference of matched pairs.
    pub max_abs_score_delta: f64,
    /// Mean IoU of matched pairs.
    pub mean_iou: f64,
    /// Smallest IoU of matched pairs.
    pub min_iou: f64,
    /// Largest move of any box edge, pixels.
    pub mean_edge_delta_px: f64,
    /// Largest edge move, pixels.
    pub max_edge_delta_px: f64,
}

/// Compares each frame's detections (`reference[i]` against `other[i]`).
pub fn compare_detections(reference: &[Vec<Detection>], other: &[Vec<Detection>]) -> PrecisionReport {
    let mut r = PrecisionReport {
        photos: reference.len(),
        min_iou: 1.0,
        ..Default::default()
    };
    let (mut score_sum, mut iou_sum, mut edge_sum) = (0.0, 0.0, 0.0);
    for (a, b) in reference.iter().zip(other) {
        r.reference_detections += a.len();
        r.other_detections += b.len();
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
                x.bbox.x1 - y.bbox.x1,
                x.bbox.y1 - y.bbox.y1,
                x.bbox.x2 - y.bbox.x2,
                x.bbox.y2 - y.bbox.y2,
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
    r
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::geometry::BBox;

    fn det(x: f32, score: f32, class_id: usize) -> Detection {
        Detection {
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
            score,
            class_id,
            class_name: Arc::from("car"),
        }
    }

    #[test]
    fn moved_boxes_and_changed_classes_are_counted() {
        let a = vec![vec![det(0.0, 0.9, 2), det(100.0, 0.5, 2)]];
        let b = vec![vec![det(1.0, 0.8, 2), det(100.0, 0.5, 7)]];
        let r = compare_detections(&a, &b);
        assert_eq!((r.matched, r.class_changed), (1, 1));
        assert!((r.max_edge_delta_px - 1.0).abs() < 1e-6);
        assert!((r.max_abs_score_delta - 0.1).abs() < 1e-6);
        assert!(r.min_iou < 1.0 && r.min_iou > 0.8);
    }
}
