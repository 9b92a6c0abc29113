//! Reading a drive for the mount line: the usable car boxes of sampled frames.

use crate::detect::Detector;
use crate::error::{Error, Result};
use crate::frame::{Detection, Frame, SourceKind};
use crate::mount::{car_boxes, CarBox, FrameSampler};
use crate::source::FrameSource;

/// The usable car boxes of a source, and its frame size.
#[derive(Debug, Clone, Default)]
pub struct Traffic {
    /// The usable car boxes, with their frames.
    pub boxes: Vec<CarBox>,
    /// Frames read from the source.
    pub frames_read: u64,
    /// Frames the detector ran on (the sampled ones of a video).
    pub frames_detected: u64,
    /// The frames' size, pixels.
    pub width: u32,
    /// The frames' height, pixels.
    pub height: u32,
}

/// Detects cars (the detector's `car` class, score at least `min_score`) on every
/// photo, or on [`crate::mount::SAMPLES_PER_S`] frames per second of a video, and keeps the usable
/// boxes. A frame of another size than the first is an error: one camera at a time.
pub fn collect_traffic(detector: &mut dyn Detector, source: &mut dyn FrameSource, min_score: f32) -> Result<Traffic> {
    collect_traffic_with(detector, source, min_score, &mut |_, _| Ok(()))
}

/// [`collect_traffic`], showing each frame the detector ran on and its detections
/// to `observe` as well (the lanes' estimate reads the same frames).
pub fn collect_traffic_with(
    detector: &mut dyn Detector,
    source: &mut dyn FrameSource,
    min_score: f32,
    observe: &mut dyn FnMut(&Frame, &[Detection]) -> Result<()>,
) -> Result<Traffic> {
    let mut t = Traffic::default();
    let mut sampler = FrameSampler::default();
    while let Some(frame) = source.next_frame()? {
        t.frames_read += 1;
        if t.width == 0 {
            (t.width, t.height) = (frame.width(), frame.height());
        } else if (frame.width(), frame.height()) != (t.width, t.height) {
            return Err(Error::Video {
                path: frame.source.clone().into(),
                reason: format!(
                    "frame {} is {}x{}, the first was {}x{}: calibrate one camera at a time",
                    frame.index,
                    frame.width(),
                    frame.height(),
                    t.width,
                    t.height
                ),
            });
        }
        if matches!(frame.kind, SourceKind::Video { .. }) && !sampler.take(frame.ts_ms) {
            continue;
        }
        t.frames_detected += 1;
        let detections = detector.detect(&frame)?;
        observe(&frame, &detections)?;
        t.boxes
            .extend(car_boxes(&detections, frame.index, (t.width, t.height), min_score));
    }
    Ok(t)
}
