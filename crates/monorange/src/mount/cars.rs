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
