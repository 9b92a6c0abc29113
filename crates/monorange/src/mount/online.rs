//! Camera height and horizon refined online from the traffic a run sees
//! (`monorange run --self-calibrate`): the cars of sampled frames are kept and the
//! line of [`crate::mount`] is fitted again as they accumulate, and the distance stage
//! measures with the latest estimate from then on. Before the first estimate the
//! camera's own mount height (if any) is used.

use std::collections::VecDeque;

use super::{
    car_boxes, estimate_mount_resampled, CarBox, FrameSampler, MountEstimate, CAR_BOX_HEIGHT_M, MIN_BOXES,
    MIN_CAR_SCORE,
};
use crate::camera::Camera;
use crate::frame::Detection;

/// Car boxes kept: about seven minutes of one car per sampled frame. The oldest go
/// first, so a camera that was moved is followed within minutes.
pub const MAX_BOXES: usize = 2000;

/// Resamples for the online uncertainty: enough for its size, cheap enough to run
/// between frames.
const ONLINE_BOOTSTRAP_ROUNDS: usize = 20;

/// Refit when the new boxes since the last fit are this share of the ones from
/// before it (once the buffer is full: 400 new to the 1,600 left of the old).
const REFIT_GROWTH: f64 = 0.25;

/// The online estimate and what it came from.
#[derive(Debug, Default)]
pub struct SelfCalibration {
    boxes: VecDeque<CarBox>,
    new_since_fit: usize,
    sampler: FrameSampler,
    estimate: Option<MountEstimate>,
}

impl SelfCalibration {
    /// No boxes yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new input: a new camera, perhaps; start again.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The latest estimate, if the traffic so far allowed one.
    pub fn estimate(&self) -> Option<&MountEstimate> {
        self.estimate.as_ref()
    }

    /// Takes the cars of a frame (at most [`SAMPLES_PER_S`](super::SAMPLES_PER_S) frames a second count:
    /// consecutive frames show the same cars) and refits when enough new ones came.
    /// Returns whether the estimate changed.
    pub fn observe(&mut self, frame_index: u64, ts_ms: f64, detections: &[Detection], camera: &Camera) -> bool {
        if !self.sampler.take(ts_ms) {
            return false;
        }
        for b in car_boxes(detections, frame_index, (camera.width, camera.height), MIN_CAR_SCORE) {
            if self.boxes.len() == MAX_BOXES {
                self.boxes.pop_front();
            }
            self.boxes.push_back(b);
            self.new_since_fit += 1;
        }
        // The boxes from before the last fit that are still kept (never more than
        // the buffer holds).
        let had = self.boxes.len().saturating_sub(self.new_since_fit);
        let due =
            self.boxes.len() >= MIN_BOXES && self.new_since_fit as f64 >= REFIT_GROWTH * had.max(MIN_BOXES) as f64;
        if !due {
            return false;
        }
        self.new_since_fit = 0;
        let boxes: Vec<CarBox> = self.boxes.iter().copied().collect();
        match estimate_mount_resampled(&boxes, camera, CAR_BOX_HEIGHT_M, ONLINE_BOOTSTRAP_ROUNDS) {
            Ok(e) => {
                self.estimate = Some(e);
                true
            }
            // Too few or too alike so far: keep what we had and wait for more.
            Err(_) => false,
        }
    }

    /// The camera with the estimated mount height and pitch, once there is an estimate.
    pub fn apply(&self, camera: &mut Camera) {
        if let Some(e) = &self.estimate {
            e.apply(camera);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;

    fn car(bbox: BBox) -> Detection {
        Detection::car(bbox)
    }

    /// Cars 1.45 m tall at 8 to 60 m seen by a camera 1.4 m up and level.
    fn traffic(camera: &Camera, n: usize) -> Vec<Detection> {
        (0..n)
            .map(|i| {
                let z = 8.0 + (i as f64 * 7.3) % 52.0;
                let bottom = camera.cy + camera.fy * 1.4 / z;
                let h = camera.fy * CAR_BOX_HEIGHT_M / z;
                let w = h * 1.1;
                // The two cars of a frame in lanes either side: neither hides the other.
                let x = camera.cx - w / 2.0 + if i % 2 == 0 { -320.0 } else { 320.0 } + ((i % 5) as f64 - 2.0) * 10.0;
                car(BBox::new(x as f32, (bottom - h) as f32, (x + w) as f32, bottom as f32))
            })
            .collect()
    }

    #[test]
    fn the_estimate_arrives_once_enough_cars_were_seen_and_sets_the_camera() {
        let camera = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let cars = traffic(&camera, 200);
        let mut cal = SelfCalibration::new();
        let mut changed_at = None;
        // Two cars a frame at 30 frames/s: 5 frames a second are sampled.
        for (i, pair) in cars.chunks(2).enumerate() {
            for repeat in 0..6 {
                let frame = (i * 6 + repeat) as u64;
                if cal.observe(frame, frame as f64 * 1000.0 / 30.0, pair, &camera) && changed_at.is_none() {
                    changed_at = Some(i);
                }
            }
        }
        // 30 boxes need 15 sampled frames.
        assert_eq!(changed_at, Some(14));
        let e = cal.estimate().unwrap();
        assert!((e.mount_height_m - 1.4).abs() < 0.05, "{e:?}");
        assert!(e.pitch_deg.abs() < 0.2, "{e:?}");
        let mut cam = camera.clone();
        cal.apply(&mut cam);
        assert_eq!(cam.mount_height_m, Some(e.mount_height_m));
        cal.reset();
        assert!(cal.estimate().is_none());
    }

    #[test]
    fn no_estimate_from_too_few_or_unusable_cars() {
        let camera = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let mut cal = SelfCalibration::new();
        let cut = car(BBox::new(0.0, 400.0, 300.0, 719.0));
        for frame in 0..300u64 {
            cal.observe(frame, frame as f64 * 200.0, std::slice::from_ref(&cut), &camera);
        }
        assert!(cal.estimate().is_none());
        let mut cam = camera.clone();
        cal.apply(&mut cam);
        assert_eq!(cam.mount_height_m, None);
    }
}
