//! One-to-one matching of detector boxes to labelled boxes.

use crate::geometry::BBox;

/// Pairs `(detection index, label index)`, greedily by descending IoU, each box used
/// at most once and only pairs with IoU ≥ `min_iou` — the matching detection
/// benchmarks use.
pub fn match_boxes(detections: &[BBox], labels: &[BBox], min_iou: f32) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
    for (d, db) in detections.iter().enumerate() {
        for (l, lb) in labels.iter().enumerate() {
            let overlap = db.iou(lb);
            if overlap >= min_iou {
                pairs.push((overlap, d, l));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut used_d = vec![false; detections.len()];
    let mut used_l = vec![false; labels.len()];
    let mut matched = Vec::new();
    for (_, d, l) in pairs {
        if !used_d[d] && !used_l[l] {
            used_d[d] = true;
            used_l[l] = true;
            matched.push((d, l));
        }
    }
    matched
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_overlap_wins_and_each_box_is_used_once() {
        let labels = [BBox::new(0.0, 0.0, 10.0, 10.0), BBox::new(8.0, 0.0, 18.0, 10.0)];
        let detections = [
            BBox::new(7.0, 0.0, 17.0, 10.0), // mostly the second label
            BBox::new(0.0, 0.0, 10.0, 10.0), // exactly the first
            BBox::new(1.0, 0.0, 11.0, 10.0), // also the first, but worse
        ];
        let mut m = match_boxes(&detections, &labels, 0.5);
        m.sort();
        assert_eq!(m, vec![(0, 1), (1, 0)]);
        assert!(match_boxes(&detections, &labels, 0.99).len() == 1);
        assert!(match_boxes(&[], &labels, 0.5).is_empty());
    }
}
