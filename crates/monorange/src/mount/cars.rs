//! Which car boxes the mount line takes, and from which frames.

use crate::frame::Detection;
use crate::geometry::BBox;

/// Boxes shorter than this are too coarse for the line (a pixel is 8 % of them).
pub const MIN_BOX_HEIGHT_PX: f32 = 12.0;

/// A car's box in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarBox {
    /// The frame's index in its source: boxes of nearby frames are resampled together.
    pub frame: u64,
    /// The car's box, pixels.
    pub bbox: BBox,
}

/// Whether a car box can be used: not cut by the frame's edges (its bottom edge must
/// be the car's contact with the road) and tall enough.
pub fn usable(bbox: &BBox, width: u32, height: u32) -> bool {
    let margin = 2.0;
    bbox.x1 > margin
        && bbox.y1 > margin
        && bbox.x2 < width as f32 - margin
        && bbox.y2 < height as f32 - margin
        && bbox.height_px() >= MIN_BOX_HEIGHT_PX
}

/// Car detections below this score are too often parts of cars, or not cars.
pub const MIN_CAR_SCORE: f32 = 0.5;

/// Frames sampled per second of video: consecutive frames show the same cars.
pub const SAMPLES_PER_S: f64 = 5.0;

/// Picks [`SAMPLES_PER_S`] frames a second from a time line.
#[derive(Debug, Clone, Default)]
pub struct FrameSampler {
    next_ms: f64,
}

impl FrameSampler {
    /// Whether the frame at `ts_ms` is sampled.
    pub fn take(&mut self, ts_ms: f64) -> bool {
        if ts_ms < self.next_ms {
            return false;
        }
        self.next_ms = ts_ms + 1000.0 / SAMPLES_PER_S;
        true
    }
}

/// The usable boxes of the detector's `car` class, score at least `min_score`, among
/// a frame's detections.
pub fn car_boxes<'a>(
    detections: &'a [Detection],
    frame: u64,
    (width, height): (u32, u32),
    min_score: f32,
) -> impl Iterator<Item = CarBox> + 'a {
    detections
        .iter()
        .filter(move |d| &*d.class_name == "car" && d.score >= min_score && usable(&d.bbox, width, height))
        .map(move |d| CarBox { frame, bbox: d.bbox })
}

/// Boxes narrower than their height: a car seen from behind is at least as wide as
/// it is tall (KITTI's labelled cars: 5th percentile of width over height 1.00, side
/// views wider), a van or truck called `car` mostly is not (a quarter of KITTI's vans,
/// two thirds of its trucks seen from behind).
pub const MIN_CAR_ASPECT: f32 = 1.0;

/// A nearer box overlapping at least this share of a box's width hides its bottom.
const HIDING_OVERLAP: f32 = 0.25;

/// What the screen of [`screen`] dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Dropped {
    /// Narrower than [`MIN_CAR_ASPECT`]: vans and trucks, mostly.
    pub narrow: usize,
    /// Bottom edge likely hidden by a nearer box in the same frame: its contact with
    /// the road is not seen, so its bottom row is not its distance's.
    pub hidden: usize,
}

/// The boxes whose bottom edge is a car's contact with the road, and counts of the
/// others. A box is hidden when a box of the same frame reaches lower (nearer on a
/// flat road), starts above its bottom edge, and covers a quarter of its width.
pub fn screen(boxes: &[CarBox]) -> (Vec<CarBox>, Dropped) {
    let mut dropped = Dropped::default();
    let mut by_frame: std::collections::BTreeMap<u64, Vec<&CarBox>> = Default::default();
    for b in boxes {
        by_frame.entry(b.frame).or_default().push(b);
    }
    let hides = |near: &BBox, far: &BBox| {
        let overlap = near.x2.min(far.x2) - near.x1.max(far.x1);
        near.y2 > far.y2 + 1.0 && near.y1 < far.y2 && overlap >= HIDING_OVERLAP * far.width_px()
    };
    let mut kept = Vec::with_capacity(boxes.len());
    for frame in by_frame.values() {
        for b in frame {
            if b.bbox.width_px() < MIN_CAR_ASPECT * b.bbox.height_px() {
                dropped.narrow += 1;
            } else if frame.iter().any(|o| hides(&o.bbox, &b.bbox)) {
                dropped.hidden += 1;
            } else {
                kept.push(**b);
            }
        }
    }
    (kept, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrow_boxes_and_boxes_behind_nearer_ones_are_dropped() {
        let at = |frame, x1, y1, x2, y2| CarBox {
            frame,
            bbox: BBox::new(x1, y1, x2, y2),
        };
        let boxes = [
            at(0, 100.0, 300.0, 200.0, 380.0), // a car, alone in its part of the frame
            at(0, 500.0, 250.0, 560.0, 320.0), // a van: 60 wide, 70 tall
            at(0, 700.0, 300.0, 760.0, 350.0), // a far car...
            at(0, 720.0, 320.0, 840.0, 420.0), // ...behind this nearer one
            at(1, 700.0, 300.0, 760.0, 350.0), // the far car again, alone in frame 1
        ];
        let (kept, dropped) = screen(&boxes);
        assert_eq!(dropped, Dropped { narrow: 1, hidden: 1 });
        assert_eq!(kept.len(), 3);
        assert!(kept.contains(&boxes[0]) && kept.contains(&boxes[3]) && kept.contains(&boxes[4]));
    }
}
