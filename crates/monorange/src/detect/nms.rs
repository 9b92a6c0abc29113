//! Class-aware greedy non-maximum suppression.

use super::decode::Candidate;

/// Keeps the highest-scoring boxes; a box is dropped when a kept box of the same
/// class overlaps it with IoU above `iou_threshold`. At most `max_keep` survive.
pub fn nms(mut candidates: Vec<Candidate>, iou_threshold: f32, max_keep: usize) -> Vec<Candidate> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in candidates {
        if kept.len() >= max_keep {
            break;
        }
        let suppressed = kept
            .iter()
            .any(|k| k.class_id == c.class_id && k.bbox.iou(&c.bbox) > iou_threshold);
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use proptest::prelude::*;

    fn cand(x: f32, score: f32, class_id: usize) -> Candidate {
        Candidate {
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
            score,
            class_id,
        }
    }

    #[test]
    fn suppresses_same_class_overlaps_only() {
        let out = nms(
            vec![
                cand(0.0, 0.8, 0),
                cand(1.0, 0.9, 0),
                cand(1.0, 0.7, 1),
                cand(50.0, 0.6, 0),
            ],
            0.5,
            100,
        );
        let kept: Vec<_> = out.iter().map(|c| (c.score, c.class_id)).collect();
        assert_eq!(kept, [(0.9, 0), (0.7, 1), (0.6, 0)]);
    }

    proptest! {
        #[test]
        fn never_keeps_two_overlapping_same_class_boxes(
            boxes in proptest::collection::vec((0f32..200.0, 0f32..200.0, 1f32..80.0, 1f32..80.0, 0f32..1.0, 0usize..3), 0..60),
            thr in 0.1f32..0.9,
        ) {
            let cands: Vec<Candidate> = boxes.iter().map(|&(x, y, w, h, s, c)| Candidate {
                bbox: BBox::new(x, y, x + w, y + h), score: s, class_id: c,
            }).collect();
            let n_in = cands.len();
            let kept = nms(cands, thr, 1000);
            prop_assert!(kept.len() <= n_in);
            for (i, a) in kept.iter().enumerate() {
                for b in &kept[i + 1..] {
                    prop_assert!(a.class_id != b.class_id || a.bbox.iou(&b.bbox) <= thr);
                }
            }
            prop_assert!(kept.windows(2).all(|w| w[0].score >= w[1].score));
        }
    }
}
