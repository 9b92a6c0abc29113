//! Axis-aligned boxes in pixel coordinates: origin top-left, `[x1, y1, x2, y2]`.

use serde::{Deserialize, Serialize};

/// A box in pixels of some image, left-top-right-bottom.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge, pixels.
    pub x1: f32,
    /// Top edge, pixels.
    pub y1: f32,
    /// Right edge, pixels.
    pub x2: f32,
    /// Bottom edge, pixels.
    pub y2: f32,
}

impl BBox {
    /// A box from its edges.
    pub fn new(x1: f32, y1: f32, x2: f32, y2: f32) -> Self {
        BBox { x1, y1, x2, y2 }
    }

    /// From a centre point and a size, as YOLO heads emit them.
    pub fn from_center_size(cx: f32, cy: f32, w: f32, h: f32) -> Self {
        BBox::new(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0)
    }

    /// Width, pixels.
    pub fn width_px(&self) -> f32 {
        (self.x2 - self.x1).max(0.0)
    }

    /// Height, pixels.
    pub fn height_px(&self) -> f32 {
        (self.y2 - self.y1).max(0.0)
    }

    /// Area, square pixels.
    pub fn area_px(&self) -> f32 {
        self.width_px() * self.height_px()
    }

    /// Horizontal centre, pixels.
    pub fn center_x(&self) -> f32 {
        (self.x1 + self.x2) / 2.0
    }

    /// Clamp to an image of the given size.
    pub fn clamped(&self, width: u32, height: u32) -> BBox {
        let (w, h) = (width as f32, height as f32);
        BBox::new(
            self.x1.clamp(0.0, w),
            self.y1.clamp(0.0, h),
            self.x2.clamp(0.0, w),
            self.y2.clamp(0.0, h),
        )
    }

    /// Intersection over union, in [0, 1]; 0 for two empty boxes.
    pub fn iou(&self, other: &BBox) -> f32 {
        let ix = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let iy = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        let inter = ix * iy;
        let union = self.area_px() + other.area_px() - inter;
        if union <= 0.0 {
            0.0
        } else {
            (inter / union).clamp(0.0, 1.0)
        }
    }

    /// `[x1, y1, x2, y2]`.
    pub fn as_array(&self) -> [f32; 4] {
        [self.x1, self.y1, self.x2, self.y2]
    }
}

/// Which image borders a box touches: a box cut off by the frame edge
/// under-states the object's size, so size-based distances are biased far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BorderContact {
    /// Touches the left edge.
    pub left: bool,
    /// Touches the top edge.
    pub top: bool,
    /// Touches the right edge.
    pub right: bool,
    /// Touches the bottom edge.
    pub bottom: bool,
}

impl BorderContact {
    /// Contact as a detector reports it. Detector boxes of objects cut off by the frame
    /// stop a few pixels short of the border (on KITTI's 375-pixel-high frames, 3 to 10
    /// pixels), so the margin is 2 % of the image's smaller side, and at least 2 pixels.
    pub fn detected(bbox: &BBox, width: u32, height: u32) -> Self {
        let margin_px = (0.02 * width.min(height) as f32).max(2.0);
        Self::of(bbox, width, height, margin_px)
    }

    /// Contact within `margin_px` of each edge of a `width` x `height` image.
    pub fn of(bbox: &BBox, width: u32, height: u32, margin_px: f32) -> Self {
        BorderContact {
            left: bbox.x1 <= margin_px,
            top: bbox.y1 <= margin_px,
            right: bbox.x2 >= width as f32 - margin_px,
            bottom: bbox.y2 >= height as f32 - margin_px,
        }
    }

    /// Height is cut off: the box touches the top or bottom edge.
    pub fn vertical(&self) -> bool {
        self.top || self.bottom
    }

    /// Width is cut off: the box touches the left or right edge.
    pub fn horizontal(&self) -> bool {
        self.left || self.right
    }
}

impl std::str::FromStr for BBox {
    type Err = String;
    /// `x1,y1,x2,y2` in pixels, with an area.
    fn from_str(text: &str) -> Result<Self, String> {
        let v: Vec<f32> = text
            .split(',')
            .map(|s| s.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("'{text}' is not x1,y1,x2,y2"))?;
        let [x1, y1, x2, y2] = v[..] else {
            return Err(format!("'{text}' has {} numbers, expected 4 (x1,y1,x2,y2)", v.len()));
        };
        let b = BBox::new(x1, y1, x2, y2);
        if !(b.width_px() > 0.0 && b.height_px() > 0.0) {
            return Err(format!("'{text}' has no area"));
        }
        Ok(b)
    }
}

/// One-to-one matching of two sets of boxes (detections to labels, tracks to
/// detections): pairs `(index in detections, index in labels)`, greedily by descending IoU, each box used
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
    use proptest::prelude::*;

    #[test]
    fn iou_of_known_boxes() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let b = BBox::new(5.0, 0.0, 15.0, 10.0);
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-6);
        assert_eq!(a.iou(&a), 1.0);
        assert_eq!(a.iou(&BBox::new(20.0, 20.0, 30.0, 30.0)), 0.0);
    }

    fn any_box() -> impl Strategy<Value = BBox> {
        (0f32..1000.0, 0f32..1000.0, 0f32..500.0, 0f32..500.0).prop_map(|(x, y, w, h)| BBox::new(x, y, x + w, y + h))
    }

    proptest! {
        #[test]
        fn iou_is_symmetric_and_bounded(a in any_box(), b in any_box()) {
            let ab = a.iou(&b);
            let ba = b.iou(&a);
            prop_assert!((ab - ba).abs() < 1e-6);
            prop_assert!((0.0..=1.0).contains(&ab));
        }
    }

    #[test]
    fn border_contact_flags_cut_off_boxes() {
        let c = BorderContact::of(&BBox::new(0.0, 100.0, 50.0, 375.0), 1242, 375, 2.0);
        assert!(c.left && c.bottom && !c.top && !c.right);
        assert!(c.vertical() && c.horizontal());
    }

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
