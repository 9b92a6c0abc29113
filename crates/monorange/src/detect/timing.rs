//! The detector's three steps timed apart, one frame at a time: what `bench` reports
//! per runtime and precision.

use std::time::Instant;

use serde::Serialize;

use super::YoloDetector;
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::latency::{LatencyHistogram, LatencySummary};

/// Latency of each step over the timed iterations.
#[derive(Debug, Clone, Serialize)]
pub struct DetectorTiming {
    /// Letterbox and normalisation.
    pub preprocess: LatencySummary,
    /// The runtime's inference.
    pub inference: LatencySummary,
    /// Decode and NMS.
    pub postprocess: LatencySummary,
    /// All three.
    pub total: LatencySummary,
    /// From the mean total.
    pub frames_per_s: f64,
}

/// Runs `warmup` untimed iterations (caches, thread pools, lazy compilation), then
/// `iterations` timed ones, on the same frame.
pub fn time_detector<B: Backend>(
    detector: &mut YoloDetector<B>,
    frame: &Frame,
    warmup: usize,
    iterations: usize,
) -> Result<DetectorTiming> {
    if iterations == 0 {
        return Err(Error::setting("iterations", "time at least one iteration"));
    }
    let (mut pre, mut inf, mut post, mut total) = (
        LatencyHistogram::default(),
        LatencyHistogram::default(),
        LatencyHistogram::default(),
        LatencyHistogram::default(),
    );
    for i in 0..warmup + iterations {
        let t0 = Instant::now();
        let transform = detector.preprocess(frame)?;
        let t1 = Instant::now();
        detector.infer()?;
        let t2 = Instant::now();
        detector.postprocess(&transform)?;
        let t3 = Instant::now();
        if i >= warmup {
            pre.record(t1 - t0);
            inf.record(t2 - t1);
            post.record(t3 - t2);
            total.record(t3 - t0);
        }
    }
    let total = total.summary();
    Ok(DetectorTiming {
        preprocess: pre.summary(),
        inference: inf.summary(),
        postprocess: post.summary(),
        frames_per_s: 1000.0 / total.mean_ms.max(1e-9),
        total,
    })
}
