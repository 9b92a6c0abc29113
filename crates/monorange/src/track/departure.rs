//! Lane departure: our car's side at one of our lane's boundaries (solid or dashed)
//! while we drift towards it, and only above a speed when our speed is known (in a
//! town's slow traffic lines are crossed on purpose). The drift is how fast the
//! boundaries slide sideways past the camera, smoothed over a few frames; a lane
//! change re-labels the boundaries, and the jump that makes starts the drift afresh.

use crate::frame::{BoundarySide, RoadReading};

use crate::frame::DepartureSide;

/// When a departure is called.
#[derive(Debug, Clone, Copy)]
pub struct DepartureConfig {
    /// From the camera (the car's middle) to the car's side, metres.
    pub half_width_m: f64,
    /// The side this near the line (or over it) counts, metres.
    pub margin_m: f64,
    /// Drifting towards the line at least this fast, metres per second.
    pub min_drift_mps: f64,
    /// No departures below this speed, when our speed is known, metres per second.
    pub min_speed_mps: f64,
}

impl Default for DepartureConfig {
    fn default() -> Self {
        DepartureConfig {
            half_width_m: 0.9,
            margin_m: 0.2,
            min_drift_mps: 0.15,
            // 55 km/h, where aftermarket systems start to warn.
            min_speed_mps: 55.0 / 3.6,
        }
    }
}

/// A line that moves more than this between two frames is another line, metres.
const JUMP_M: f64 = 0.8;
/// Time constant of the drift's smoothing, seconds.
const DRIFT_TAU_S: f64 = 0.3;

/// The departure watch over a drive.
#[derive(Debug, Clone, Default)]
pub struct DepartureWatch {
    config: DepartureConfig,
    /// The last frame's time and our lane's boundaries at the camera (x, metres right).
    last: Option<(f64, Option<f64>, Option<f64>)>,
    /// Smoothed drift, metres per second to the right.
    drift_mps: Option<f64>,
}

impl DepartureWatch {
    /// A watch with nothing seen yet.
    pub fn new(config: DepartureConfig) -> DepartureWatch {
        DepartureWatch {
            config,
            ..Default::default()
        }
    }

    /// Our drift to the right, metres per second, as smoothed so far.
    #[cfg(test)]
    pub fn drift_mps(&self) -> Option<f64> {
        self.drift_mps
    }

    /// What it calls a departure.
    pub fn config(&self) -> DepartureConfig {
        self.config
    }

    /// The side we are leaving the lane by at `ts_s`, if any.
    pub fn update(&mut self, ts_s: f64, road: Option<&RoadReading>, ego_mps: Option<f64>) -> Option<DepartureSide> {
        // Metres across the lane from a camera whose height is still a guess are not
        // a departure: wait for the estimate.
        let road = road.filter(|r| r.scale_ready);
        let at_camera = |side| road.and_then(|r| r.boundary(side)).map(|b| b.x_at(0.0));
        let (left, right) = (at_camera(BoundarySide::EgoLeft), at_camera(BoundarySide::EgoRight));
        if let Some((t0, l0, r0)) = self.last {
            let dt = ts_s - t0;
            let moved: Vec<f64> = [(l0, left), (r0, right)]
                .into_iter()
                .filter_map(|(a, b)| Some(b? - a?))
                .collect();
            if moved.iter().any(|m| m.abs() > JUMP_M) || dt <= 0.0 {
                self.drift_mps = None;
            } else if !moved.is_empty() {
                // The lines slide left as we drift right.
                let drift = -moved.iter().sum::<f64>() / moved.len() as f64 / dt;
                let a = 1.0 - (-dt / DRIFT_TAU_S).exp();
                self.drift_mps = Some(self.drift_mps.map_or(drift, |d| d + a * (drift - d)));
            }
        }
        self.last = Some((ts_s, left, right));
        if left.is_none() && right.is_none() {
            self.drift_mps = None;
        }
        let c = self.config;
        if ego_mps.is_some_and(|v| v < c.min_speed_mps) {
            return None;
        }
        let drift = self.drift_mps?;
        let near = |gap: Option<f64>| gap.is_some_and(|g| g - c.half_width_m < c.margin_m);
        if drift > c.min_drift_mps && near(right) {
            Some(DepartureSide::Right)
        } else if drift < -c.min_drift_mps && near(left.map(|x| -x)) {
            Some(DepartureSide::Left)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{LaneBoundary, LineKind, PathSource};

    const FPS: f64 = 25.0;

    /// Our lane, 3.6 m wide, with the camera `offset_m` right of its centre.
    fn lane(offset_m: f64, kinds: [LineKind; 2]) -> RoadReading {
        let line = |side, x: f64, kind| LaneBoundary {
            side,
            coeffs: [x, 0.0, 0.0],
            z_range_m: [5.0, 40.0],
            polyline_px: Vec::new(),
            kind,
            confidence: 0.9,
            predicted: false,
            inferred: false,
        };
        RoadReading {
            boundaries: vec![
                line(BoundarySide::EgoLeft, -1.8 - offset_m, kinds[0]),
                line(BoundarySide::EgoRight, 1.8 - offset_m, kinds[1]),
            ],
            missing: None,
            lane_width_m: Some(3.6),
            ego_offset_m: Some(offset_m),
            path: PathSource::Lanes,
            ego_speed: None,
            scale_ready: true,
        }
    }

    /// Drives `frames` frames with the offset of each; the first departure's time and side.
    fn drive(frames: usize, offset: impl Fn(f64) -> f64, ego_mps: Option<f64>) -> Option<(f64, DepartureSide)> {
        let mut watch = DepartureWatch::default();
        (0..frames).find_map(|k| {
            let t = k as f64 / FPS;
            let road = lane(offset(t), [LineKind::Dashed, LineKind::Solid]);
            watch.update(t, Some(&road), ego_mps).map(|s| (t, s))
        })
    }

    #[test]
    fn a_drift_out_is_called_when_the_side_reaches_the_line() {
        // 0.4 m/s to the right from the middle: the side (0.9 m) is 0.2 m from the
        // line (1.8 m) at an offset of 0.7 m, after 1.75 s.
        let (t, side) = drive(200, |t| 0.4 * t, Some(25.0)).expect("a departure");
        assert_eq!(side, DepartureSide::Right);
        assert!((1.6..2.0).contains(&t), "called at {t} s");
        let (_, side) = drive(200, |t| -0.4 * t, None).expect("a departure, speed unknown");
        assert_eq!(side, DepartureSide::Left);
    }

    #[test]
    fn weaving_inside_the_lane_slow_driving_and_a_lane_change_are_not_departures() {
        assert_eq!(drive(250, |t| 0.3 * (t * 2.0).sin(), Some(25.0)), None, "weaving");
        assert_eq!(
            drive(200, |t| 0.4 * t, Some(8.0)),
            None,
            "30 km/h: lines crossed on purpose"
        );
        // Held near the line without drifting: not a departure either.
        assert_eq!(drive(100, |_| 0.75, Some(25.0)), None);
        // Past the line the lane finder re-labels the lines (our new lane): the
        // drift starts again instead of reading the jump as a swerve.
        let mut watch = DepartureWatch::default();
        watch.update(0.0, Some(&lane(1.0, [LineKind::Dashed; 2])), None);
        watch.update(0.04, Some(&lane(-2.5, [LineKind::Dashed; 2])), None);
        assert_eq!(watch.drift_mps(), None);
    }
}
