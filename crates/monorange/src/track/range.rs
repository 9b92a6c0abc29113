//! Distance over time for one track: a Kalman filter on distance and its rate, fed by
//! the per-frame estimates with their `sigma_m`, and the box's scale change, which
//! gives the time to collision without knowing the object's size.
//!
//! An object's image height h is inversely proportional to its distance d, so 1/h
//! is proportional to d and, at a constant closing speed, a straight line in time
//! that reaches zero at the moment of collision. A least-squares line through 1/h
//! over the last two seconds gives the time to collision, and `ḋ / d = (d(1/h)/dt) / (1/h)`,
//! whatever the object's real size: a size prior that is 10 % off puts the distance
//! 10 % off, but not the TTC.

use std::collections::VecDeque;

/// Unpredictable acceleration of the gap, m/s² (braking hard is about 8).
const ACCEL_NOISE_MPS2: f64 = 3.0;
/// Relative one-sigma error assumed when an estimate carries no `sigma_m`.
const DEFAULT_RELATIVE_SIGMA: f64 = 0.1;
/// Frame-to-frame jitter of a detector's box height, pixels. An estimator's
/// `sigma_m` is mostly the object's unknown real size, which is the same in every
/// frame and which filtering cannot remove; what varies from frame to frame is the
/// box, so the filter weighs measurements by the jitter, and the reported
/// uncertainty adds the estimator's share back.
const BOX_JITTER_PX: f64 = 2.0;
/// Measurements further than this many sigmas from the prediction are outliers...
const GATE_SIGMAS: f64 = 4.0;
/// ... unless this many come in a row: then the filter, not the measurements, is wrong,
/// and it restarts from the latest one.
const MAX_REJECTED_IN_A_ROW: u32 = 3;
/// The scale-change window, seconds (1/h is a straight line at constant speed, so a
/// long window costs no bias, only lag when the speed changes), and what it needs to
/// be trusted.
const SCALE_WINDOW_S: f64 = 2.0;
const SCALE_MIN_SPAN_S: f64 = 0.5;
const SCALE_MIN_SAMPLES: usize = 6;
/// Most samples kept in the window (a 120 FPS camera over two seconds).
const SCALE_MAX_SAMPLES: usize = 256;
/// Below this closing speed the gap is not closing: no TTC.
pub const MIN_CLOSING_SPEED_MPS: f64 = 0.1;
/// ... nor below this many sigmas of the closing speed's own uncertainty.
const TTC_SIGMAS: f64 = 3.0;

/// What a track knows about its distance now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeEstimate {
    /// Filtered distance, metres.
    pub distance_m: f64,
    /// Its one-sigma spread, metres.
    pub sigma_m: f64,
    /// Positive while the gap shrinks.
    pub closing_speed_mps: f64,
    /// Seconds until the gap is zero at the current closing speed; only while closing.
    pub ttc_s: Option<f64>,
}

/// One-sigma frame-to-frame error of a size-based distance: the box jitter as a share
/// of the box height, plus 1 %.
fn jitter_sigma_m(distance_m: f64, box_height_px: f64) -> f64 {
    distance_m * ((BOX_JITTER_PX / box_height_px.max(1.0)).powi(2) + 0.01f64.powi(2)).sqrt()
}

/// A Kalman filter over a track's distance and closing speed.
#[derive(Debug, Clone)]
pub struct RangeFilter {
    /// Distance and its rate (negative while closing).
    d: f64,
    v: f64,
    p: [[f64; 2]; 2],
    last_ts_s: f64,
    /// The estimator's relative uncertainty, from its latest `sigma_m`.
    relative_sigma: f64,
    rejected_in_a_row: u32,
    /// (time s, 1 / box height in px) over the window.
    scale: VecDeque<(f64, f64)>,
}

impl RangeFilter {
    /// A filter started from a first measurement.
    pub fn new(ts_s: f64, distance_m: f64, sigma_m: Option<f64>, box_height_px: f64) -> Self {
        let relative_sigma = sigma_m.map_or(DEFAULT_RELATIVE_SIGMA, |s| s / distance_m.max(1e-3));
        let s = jitter_sigma_m(distance_m, box_height_px);
        let mut scale = VecDeque::new();
        scale.push_back((ts_s, 1.0 / box_height_px.max(1.0)));
        RangeFilter {
            d: distance_m,
            v: 0.0,
            // Closing speeds up to about 15 m/s are plausible at birth.
            p: [[s * s, 0.0], [0.0, 15.0 * 15.0]],
            last_ts_s: ts_s,
            relative_sigma,
            rejected_in_a_row: 0,
            scale,
        }
    }

    fn predict_to(&mut self, ts_s: f64) {
        let dt = (ts_s - self.last_ts_s).max(0.0);
        self.last_ts_s = ts_s;
        if dt == 0.0 {
            return;
        }
        self.d += self.v * dt;
        let [[p00, p01], [p10, p11]] = self.p;
        let q = ACCEL_NOISE_MPS2 * ACCEL_NOISE_MPS2;
        self.p = [
            [
                p00 + dt * (p01 + p10) + dt * dt * p11 + q * dt.powi(4) / 4.0,
                p01 + dt * p11 + q * dt.powi(3) / 2.0,
            ],
            [p10 + dt * p11 + q * dt.powi(3) / 2.0, p11 + q * dt * dt],
        ];
    }

    /// Folds in one frame: a distance estimate (if the estimator gave one) and the box height.
    pub fn update(&mut self, ts_s: f64, distance_m: Option<(f64, Option<f64>)>, box_height_px: f64) {
        self.predict_to(ts_s);
        if let Some((z, sigma)) = distance_m {
            if let Some(s) = sigma {
                self.relative_sigma = s / z.max(1e-3);
            }
            let r = jitter_sigma_m(z, box_height_px).powi(2);
            let s = self.p[0][0] + r;
            let innovation = z - self.d;
            if innovation * innovation > GATE_SIGMAS * GATE_SIGMAS * s {
                self.rejected_in_a_row += 1;
                if self.rejected_in_a_row >= MAX_REJECTED_IN_A_ROW {
                    self.d = z;
                    self.v = 0.0;
                    self.p = [[r, 0.0], [0.0, 15.0 * 15.0]];
                    self.rejected_in_a_row = 0;
                }
            } else {
                self.rejected_in_a_row = 0;
                let (k0, k1) = (self.p[0][0] / s, self.p[1][0] / s);
                self.d += k0 * innovation;
                self.v += k1 * innovation;
                let [[p00, p01], [p10, p11]] = self.p;
                self.p = [[(1.0 - k0) * p00, (1.0 - k0) * p01], [p10 - k1 * p00, p11 - k1 * p01]];
            }
        }
        self.scale.push_back((ts_s, 1.0 / box_height_px.max(1.0)));
        while self.scale.len() > SCALE_MAX_SAMPLES || self.scale.front().is_some_and(|(t, _)| ts_s - t > SCALE_WINDOW_S)
        {
            self.scale.pop_front();
        }
    }

    /// The relative rate of change of the distance, `ḋ / d` per second, now, from the
    /// line through 1/h, with its variance; `None` until the window is long enough.
    pub fn scale_rate_per_s(&self) -> Option<(f64, f64)> {
        let n = self.scale.len();
        let (t0, t1) = (self.scale.front()?.0, self.scale.back()?.0);
        if n < SCALE_MIN_SAMPLES || t1 - t0 < SCALE_MIN_SPAN_S {
            return None;
        }
        // Weighted least squares: the noise of 1/h is the box jitter over h², so each
        // sample weighs h⁴ = 1/u⁴ (near, large boxes count for more).
        let w = |u: f64| u.powi(-4);
        let sw: f64 = self.scale.iter().map(|s| w(s.1)).sum();
        let mean_t = self.scale.iter().map(|s| w(s.1) * s.0).sum::<f64>() / sw;
        let mean_y = self.scale.iter().map(|s| w(s.1) * s.1).sum::<f64>() / sw;
        let sxy: f64 = self
            .scale
            .iter()
            .map(|&(t, y)| w(y) * (t - mean_t) * (y - mean_y))
            .sum();
        let sxx: f64 = self.scale.iter().map(|&(t, y)| w(y) * (t - mean_t).powi(2)).sum();
        if sxx <= 0.0 {
            return None;
        }
        let slope = sxy / sxx;
        // Residual variance of unit weight, so that var(slope) = s² / Sxx.
        let residual: f64 = self
            .scale
            .iter()
            .map(|&(t, y)| w(y) * (y - mean_y - slope * (t - mean_t)).powi(2))
            .sum::<f64>()
            / (n - 2) as f64;
        // The line's value now: 1/h at the latest time.
        let now = self.scale.back()?.0;
        let u_now = mean_y + slope * (now - mean_t);
        if u_now <= 0.0 {
            return None;
        }
        Some((slope / u_now, residual / sxx / (u_now * u_now)))
    }

    /// The estimate at the last update. The closing speed combines the filtered rate
    /// of the distance with the scale change (`distance x ḋ/d`), each weighted by the
    /// inverse of its variance: far away the box is small and its scale noisy, near it
    /// is large and the scale change is the better cue. The TTC comes from the scale
    /// change alone once it can be trusted (no size prior, no filter lag), else from
    /// distance over closing speed; either way only while the gap closes by clearly
    /// more than its uncertainty.
    pub fn estimate(&self) -> RangeEstimate {
        let (kf, kf_var) = (-self.v, self.p[1][1].max(1e-9));
        let scale = self.scale_rate_per_s();
        let (closing, var) = match scale {
            Some((rate, rate_var)) => {
                // rate = ḋ / d, negative while closing.
                let (sc, sc_var) = (-self.d * rate, (self.d * self.d * rate_var).max(1e-9));
                let w = kf_var / (kf_var + sc_var);
                (w * sc + (1.0 - w) * kf, kf_var * sc_var / (kf_var + sc_var))
            }
            None => (kf, kf_var),
        };
        let ttc_s = match scale {
            Some((rate, rate_var)) => {
                (-rate > TTC_SIGMAS * rate_var.sqrt() && closing > MIN_CLOSING_SPEED_MPS).then(|| -1.0 / rate)
            }
            None => (closing > MIN_CLOSING_SPEED_MPS.max(TTC_SIGMAS * var.sqrt())).then(|| self.d / closing),
        };
        RangeEstimate {
            distance_m: self.d,
            sigma_m: (self.p[0][0].max(0.0) + (self.relative_sigma * self.d).powi(2)).sqrt(),
            closing_speed_mps: closing,
            ttc_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact measurements of a car closing at 8 m/s from 45 m: the filter's distance,
    /// closing speed and TTC converge on the truth.
    #[test]
    fn converges_on_a_clean_approach() {
        let at = |t: f64| 45.0 - 8.0 * t;
        let h = |d: f64| 1000.0 * 1.5 / d;
        let mut f = RangeFilter::new(0.0, at(0.0), Some(4.0), h(at(0.0)));
        for k in 1..=50 {
            let t = k as f64 * 0.04;
            f.update(t, Some((at(t), Some(4.0))), h(at(t)));
        }
        let e = f.estimate();
        let truth = at(2.0);
        assert!((e.distance_m - truth).abs() < 0.2, "{e:?}");
        assert!((e.closing_speed_mps - 8.0).abs() < 0.2, "{e:?}");
        assert!((e.ttc_s.unwrap_or_default() - truth / 8.0).abs() < 0.05, "{e:?}");
        let (rate, _) = f.scale_rate_per_s().unwrap_or_default();
        assert!((rate + 8.0 / truth).abs() < 1e-6, "exact for constant speed: {rate}");
    }

    /// A filter that has run off (here: told of a fast approach that then stops) is
    /// not left rejecting every later measurement: after a few it restarts.
    #[test]
    fn recovers_when_every_measurement_disagrees() {
        let mut f = RangeFilter::new(0.0, 30.0, Some(3.0), 50.0);
        for k in 1..=25 {
            let t = k as f64 * 0.04;
            f.update(t, Some((30.0 - 10.0 * t, Some(3.0))), 50.0 * 30.0 / (30.0 - 10.0 * t));
        }
        // The car suddenly reads 40 m (another car took the track, or a bad box).
        for k in 26..=30 {
            f.update(k as f64 * 0.04, Some((40.0, Some(4.0))), 37.5);
        }
        let e = f.estimate();
        assert!((e.distance_m - 40.0).abs() < 2.0, "{e:?}");
        assert!(e.distance_m > 0.0);
    }
}
