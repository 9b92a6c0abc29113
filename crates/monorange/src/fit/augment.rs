//! Training-time box jitter that makes labelled boxes look like detector boxes.
//!
//! A detector's box is not the annotator's box. Matching yolov12n detections to the
//! KITTI labels of 23 photos (IoU ≥ 0.5, 65 cars) showed detector boxes a median 5 %
//! shorter than the label (spread 8 %), with the bottom edge 2 % of the height higher,
//! and — for occluded cars — a median 14 % narrower (spread 16 %), because the
//! detector boxes the visible part while the label spans the whole car. A model
//! trained on label boxes alone leans on the width and overestimates occluded cars
//! by 25 % or more; with jittered copies it learns that the edges are uncertain.

use crate::geometry::{BBox, BorderContact};
use crate::stats::Rng;

/// How strongly edges are moved, as fractions of the box's height or width.
#[derive(Debug, Clone, Copy)]
pub struct Jitter {
    /// Spread of each edge, fraction of the box size.
    pub edge_sd: f64,
    /// Mean shrink of the height from the top, fraction of the height.
    pub top_shrink: f64,
    /// For occluded objects: chance that one side is cut back to the visible part,
    /// and the smallest share of the width that is kept.
    pub occluded_cut_chance: f64,
    pub occluded_min_keep: f64,
}

impl Default for Jitter {
    fn default() -> Self {
        Jitter {
            edge_sd: 0.03,
            top_shrink: 0.03,
            occluded_cut_chance: 0.6,
            occluded_min_keep: 0.55,
        }
    }
}

impl Jitter {
    /// A detector-like version of a labelled box in a `width` x `height` image.
    /// `occluded` is KITTI's flag (0 visible). Edges on the image border stay there:
    /// the detector sees the frame edge too.
    pub fn apply(&self, b: &BBox, occluded: u8, (width, height): (u32, u32), rng: &mut Rng) -> BBox {
        let (w, h) = (b.width_px() as f64, b.height_px() as f64);
        let mut x1 = b.x1 as f64 + w * self.edge_sd * rng.normal();
        let mut x2 = b.x2 as f64 + w * self.edge_sd * rng.normal();
        let y1 = b.y1 as f64 + h * (self.top_shrink + self.edge_sd * rng.normal());
        let y2 = b.y2 as f64 + h * self.edge_sd * rng.normal();
        if occluded >= 1 && rng.uniform() < self.occluded_cut_chance {
            let keep = self.occluded_min_keep + (1.0 - self.occluded_min_keep) * rng.uniform();
            if rng.uniform() < 0.5 {
                x1 = x2 - (x2 - x1) * keep;
            } else {
                x2 = x1 + (x2 - x1) * keep;
            }
        }
        let on_border = BorderContact::of(b, width, height, 2.0);
        let keep = |on: bool, original: f32, moved: f64| if on { original as f64 } else { moved };
        let (x1, x2) = (keep(on_border.left, b.x1, x1), keep(on_border.right, b.x2, x2));
        let (y1, y2) = (keep(on_border.top, b.y1, y1), keep(on_border.bottom, b.y2, y2));
        // Never invert or collapse a box.
        let (x2, y2) = (x2.max(x1 + 1.0), y2.max(y1 + 1.0));
        BBox::new(x1 as f32, y1 as f32, x2 as f32, y2 as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZE: (u32, u32) = (1242, 375);

    #[test]
    fn edges_on_the_border_stay_there() {
        let b = BBox::new(1000.0, 200.0, 1242.0, 375.0);
        let mut rng = Rng::new(3);
        for _ in 0..100 {
            let j = Jitter::default().apply(&b, 2, SIZE, &mut rng);
            assert_eq!((j.x2, j.y2), (1242.0, 375.0));
        }
    }

    #[test]
    fn jitter_shrinks_heights_on_average_and_cuts_only_occluded_widths() {
        let b = BBox::new(100.0, 100.0, 200.0, 150.0);
        let j = Jitter::default();
        let mut rng = Rng::new(1);
        let n = 4000;
        let mean = |f: &dyn Fn(&BBox) -> f32, occ: u8, rng: &mut Rng| {
            (0..n).map(|_| f(&j.apply(&b, occ, SIZE, rng)) as f64).sum::<f64>() / n as f64
        };
        let h_visible = mean(&|x| x.height_px(), 0, &mut rng);
        let w_visible = mean(&|x| x.width_px(), 0, &mut rng);
        let w_occluded = mean(&|x| x.width_px(), 2, &mut rng);
        assert!((h_visible - 48.5).abs() < 0.3, "{h_visible}");
        assert!((w_visible - 100.0).abs() < 0.5, "{w_visible}");
        // 60 % of occluded boxes keep 55..100 % of their width: mean 0.4 + 0.6 * 0.775.
        assert!((w_occluded - 86.5).abs() < 1.0, "{w_occluded}");
        assert!((0..n).all(|_| j.apply(&b, 3, SIZE, &mut rng).width_px() >= 1.0));
    }

    #[test]
    fn the_generator_is_reproducible_and_normal() {
        let (mut a, mut b) = (Rng::new(9), Rng::new(9));
        assert_eq!(a.uniform(), b.uniform());
        let xs: Vec<f64> = (0..20000).map(|_| a.normal()).collect();
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(m.abs() < 0.03 && (v - 1.0).abs() < 0.05, "{m} {v}");
    }
}
