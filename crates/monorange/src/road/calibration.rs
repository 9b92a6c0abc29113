//! The camera's mount from the lanes over a drive: each frame's [`RoadView`] is
//! kept, and the estimate is the median of the views so far, its spread from their
//! scatter and, for the height, from the lane-width prior it is scaled by.

use std::collections::VecDeque;

use super::vanishing::{RoadView, ViewFinder};
use crate::camera::Camera;
use crate::frame::{CameraEstimate, EstimateSource, Frame, SourceKind};
use crate::geometry::BBox;
use crate::stats::median;

/// A lane's width where nothing else is known, metres: national standards are
/// about 2.7-3.75 m, motorways 3.5-3.75.
pub const LANE_WIDTH_PRIOR_M: f64 = 3.5;
/// Its spread, metres: a lane of the prior's road type within about 10 %.
pub const LANE_WIDTH_PRIOR_SD_M: f64 = 0.35;
/// Views kept: a minute at the rate below. The oldest go first, so a camera that
/// was moved is followed within a minute.
const MAX_VIEWS: usize = 600;
/// At most this many frames a second are read once an estimate stands (each view
/// costs about a millisecond); before, every frame is.
const VIEWS_PER_S: f64 = 10.0;
/// A video's estimate needs this many views (a fifth of a second at 25 frames/s)...
const MIN_VIEWS: usize = 5;
/// ... and this many with our lane's width for the height.
const MIN_WIDTH_VIEWS: usize = 3;
/// Views within this of each other are one piece of evidence for the spread,
/// seconds: consecutive frames see the same paint.
const INDEPENDENT_S: f64 = 0.2;
/// The least pitch spread an estimate is given, degrees: what the fit resolves.
const MIN_PITCH_SD_DEG: f64 = 0.05;
/// A photo's single view is used when its lines fit within this, pixels RMS ...
const PHOTO_MAX_RMS_PX: f64 = 2.0;
/// ... and is trusted with this much spread, degrees.
const PHOTO_PITCH_SD_DEG: f64 = 0.3;
/// Camera heights outside this are a wrong pair of lines, metres.
const HEIGHT_RANGE_M: std::ops::Range<f64> = 0.5..4.0;

/// The lanes' estimate of one source's camera.
#[derive(Debug)]
pub struct LaneCalibration {
    finder: ViewFinder,
    views: VecDeque<(f64, RoadView)>,
    last_view_s: Option<f64>,
    lane_width_m: f64,
    estimate: Option<CameraEstimate>,
}

impl Default for LaneCalibration {
    fn default() -> Self {
        LaneCalibration::new(LANE_WIDTH_PRIOR_M)
    }
}

impl LaneCalibration {
    /// No views yet; lanes are taken to be `lane_width_m` wide.
    pub fn new(lane_width_m: f64) -> LaneCalibration {
        LaneCalibration {
            finder: ViewFinder::default(),
            views: VecDeque::new(),
            last_view_s: None,
            lane_width_m,
            estimate: None,
        }
    }

    /// A new source: a new camera, perhaps.
    pub fn reset(&mut self) {
        self.views.clear();
        self.last_view_s = None;
        self.estimate = None;
    }

    /// The latest estimate.
    pub fn estimate(&self) -> Option<&CameraEstimate> {
        self.estimate.as_ref()
    }

    /// Reads `frame`'s paint through `camera`'s intrinsics, `occluders` hiding the
    /// road, and updates the estimate. A photo is read on its own.
    pub fn observe(&mut self, frame: &Frame, camera: &Camera, occluders: &[BBox]) {
        let ts_s = frame.ts_ms / 1000.0;
        let photo = frame.kind == SourceKind::Image;
        if photo {
            self.reset();
        }
        let due = self.estimate.is_none() || self.last_view_s.is_none_or(|t| ts_s - t >= 1.0 / VIEWS_PER_S);
        if !due {
            return;
        }
        self.last_view_s = Some(ts_s);
        let horizon = self
            .estimate
            .map(|e| camera.cy - camera.fy * e.pitch_deg.to_radians().tan());
        let Some(view) = self.finder.view(&frame.image, camera, occluders, horizon) else {
            return;
        };
        // A photo has one view to go by: only a clean one.
        if photo && (view.lines < 3 || view.rms_px > PHOTO_MAX_RMS_PX) {
            return;
        }
        if self.views.len() == MAX_VIEWS {
            self.views.pop_front();
        }
        self.views.push_back((ts_s, view));
        if let Some(e) = self.fit(photo) {
            if self.estimate.is_none_or(|old| moved(&old, &e)) {
                self.estimate = Some(e);
            }
        }
    }

    /// The estimate from the views kept, when they are enough.
    fn fit(&self, photo: bool) -> Option<CameraEstimate> {
        if self.views.len() < if photo { 1 } else { MIN_VIEWS } {
            return None;
        }
        let independent = independent_count(self.views.iter().map(|(t, _)| *t)) as f64;
        let pitch: Vec<f64> = self.views.iter().map(|(_, v)| v.pitch_deg).collect();
        let yaw: Vec<f64> = self.views.iter().map(|(_, v)| v.yaw_deg).collect();
        let spacings: Vec<f64> = self
            .views
            .iter()
            .filter_map(|(_, v)| v.ego_gap)
            .filter(|w| HEIGHT_RANGE_M.contains(&(self.lane_width_m / w)))
            .collect();
        let widths = lane_widths(&spacings);
        if widths.len() < if photo { 1 } else { MIN_WIDTH_VIEWS } {
            return None;
        }
        let (pitch_deg, pitch_spread) = median_spread(&pitch);
        let (yaw_deg, _) = median_spread(&yaw);
        let (width, width_spread) = median_spread(&widths);
        let root_n = independent.max(1.0).sqrt();
        let pitch_sd = match photo {
            true => PHOTO_PITCH_SD_DEG,
            false => (pitch_spread / root_n).max(MIN_PITCH_SD_DEG),
        };
        let height_m = self.lane_width_m / width;
        let relative =
            ((width_spread / width / root_n).powi(2) + (LANE_WIDTH_PRIOR_SD_M / LANE_WIDTH_PRIOR_M).powi(2)).sqrt();
        let mut e = CameraEstimate::estimated(
            EstimateSource::Lanes,
            (height_m, height_m * relative),
            (pitch_deg, pitch_sd),
            Some(yaw_deg),
        );
        if photo {
            e.scale_ready = false;
        }
        Some(e)
    }
}

/// Whether `new` differs from `old` enough to replace it: each change of the
/// camera rebuilds the bird's-eye grid (a few milliseconds), and a change far
/// inside the estimate's own spread measures nothing better.
fn moved(old: &CameraEstimate, new: &CameraEstimate) -> bool {
    let sd = |v: Option<f64>| v.unwrap_or(0.0);
    (new.height_m / old.height_m - 1.0).abs() > 0.005
        || (new.pitch_deg - old.pitch_deg).abs() > 0.02
        || new.yaw_deg.zip(old.yaw_deg).is_some_and(|(a, b)| (a - b).abs() > 0.05)
        || (sd(new.height_sigma_m) / sd(old.height_sigma_m).max(1e-9) - 1.0).abs() > 0.1
        || (sd(new.pitch_sigma_deg) / sd(old.pitch_sigma_deg).max(1e-9) - 1.0).abs() > 0.1
        || new.scale_ready != old.scale_ready
}

/// Spacings within this share of a multiple of the lane's width are that multiple.
const MULTIPLE_SHARE: f64 = 0.1;

/// The lane widths among our lane's gaps: the width that explains most gaps as
/// one, two or three lanes (a line of ours missed makes a gap of two), and each
/// gap so explained divided by its count of lanes. A gap that explains the others
/// but is seldom itself seen (a seam inside the lane) is not the width.
fn lane_widths(spacings: &[f64]) -> Vec<f64> {
    let lanes = |gap: f64, width: f64| {
        (1..=3)
            .map(|k| k as f64)
            .find(|k| (gap / (k * width) - 1.0).abs() <= MULTIPLE_SHARE)
    };
    let best = spacings
        .iter()
        .copied()
        .filter(|&w| {
            let single = spacings.iter().filter(|&&g| lanes(g, w) == Some(1.0)).count();
            3 * single >= spacings.len()
        })
        .max_by_key(|&w| spacings.iter().filter(|&&g| lanes(g, w).is_some()).count());
    let Some(width) = best else { return Vec::new() };
    spacings
        .iter()
        .filter_map(|&g| lanes(g, width).map(|k| g / k))
        .collect()
}

/// The median and a robust standard deviation (1.4826 median absolute deviations).
fn median_spread(values: &[f64]) -> (f64, f64) {
    let m = median(&mut values.to_vec());
    let mad = median(&mut values.iter().map(|v| (v - m).abs()).collect::<Vec<_>>());
    (m, 1.4826 * mad)
}

/// How many of the times are [`INDEPENDENT_S`] or more after the last one counted.
fn independent_count(times: impl Iterator<Item = f64>) -> usize {
    let mut last: Option<f64> = None;
    let mut n = 0;
    for t in times {
        if last.is_none_or(|l| t - l >= INDEPENDENT_S) {
            n += 1;
            last = Some(t);
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::synthetic::Road;

    /// A second of frames at 25 per second and 25 m/s along `road`, read with the
    /// intrinsics alone; the estimate at the end.
    fn drive(mut road: Road) -> Option<CameraEstimate> {
        let mut camera = road.camera.clone();
        camera.mount_height_m = None;
        camera.pitch_deg = None;
        let mut cal = LaneCalibration::default();
        for k in 0..25u64 {
            road.travelled_m = k as f64;
            road.seed = k + 3;
            let frame = Frame {
                image: road.render().into(),
                source: "synthetic".into(),
                index: k,
                ts_ms: k as f64 * 40.0,
                kind: SourceKind::Video { fps: 25.0 },
            };
            let occluders: Vec<BBox> = road.car_boxes().into_iter().map(|(b, _, _)| b).collect();
            cal.observe(&frame, &camera, &occluders);
        }
        cal.estimate().copied()
    }

    #[test]
    fn height_pitch_and_yaw_from_the_lanes_alone_within_a_second_on_straight_and_curved_roads() {
        for (radius_m, height_m, pitch_deg, yaw_deg) in [
            (None, 1.3, 1.0, 0.0),
            (None, 1.5, 2.5, 2.0),
            (Some(300.0), 1.3, 1.0, -1.5),
            (Some(-300.0), 1.2, -1.5, 1.0),
            (Some(150.0), 1.4, 0.5, 0.0),
        ] {
            let mut road = Road::straight();
            road.radius_m = radius_m;
            road.camera.mount_height_m = Some(height_m);
            road.camera.pitch_deg = Some(pitch_deg);
            road.heading_rad = f64::to_radians(yaw_deg);
            let e = drive(road).unwrap_or_else(|| panic!("no estimate on {radius_m:?}"));
            eprintln!("{radius_m:?} {height_m} m {pitch_deg} deg {yaw_deg} deg: {e:?}");
            // The road's lanes are 3.6 m, the prior 3.5: 2.8 % of the height is the prior's.
            assert!((e.height_m / height_m - 1.0).abs() < 0.05, "{radius_m:?}: {e:?}");
            assert!((e.pitch_deg - pitch_deg).abs() < 0.3, "{radius_m:?}: {e:?}");
            assert!((e.yaw_deg.unwrap() - yaw_deg).abs() < 0.3, "{radius_m:?}: {e:?}");
            assert_eq!(e.source, EstimateSource::Lanes);
            assert!(e.scale_ready, "{e:?}");
        }
    }

    #[test]
    fn an_empty_road_gives_no_estimate() {
        let mut road = Road::straight();
        road.lines.clear();
        assert_eq!(drive(road), None);
    }
}
