//! A constant-velocity Kalman filter on a box: state `[cx, cy, w, h]` and their rates
//! per second. Noise scales with the box height (a near car's box wobbles by more
//! pixels than a far one's), as in SORT and ByteTrack, and with the real time step,
//! so missed frames and uneven frame rates are handled.

use nalgebra::{SMatrix, SVector};

use crate::geometry::BBox;

type State = SVector<f64, 8>;
type Cov = SMatrix<f64, 8, 8>;
type Obs = SVector<f64, 4>;

/// Process noise: how fast the box may move unpredictably, fraction of its height
/// per √s (position) and per s·√s (velocity).
const POSITION_NOISE: f64 = 0.05;
const VELOCITY_NOISE: f64 = 0.5;
/// Measurement noise of a detector box edge, fraction of the height.
const MEASUREMENT_NOISE: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct BoxFilter {
    x: State,
    p: Cov,
}

fn observe(b: &BBox) -> Obs {
    Obs::new(
        b.center_x() as f64,
        (b.y1 + b.y2) as f64 / 2.0,
        b.width_px() as f64,
        b.height_px() as f64,
    )
}

impl BoxFilter {
    pub fn new(b: &BBox) -> Self {
        let z = observe(b);
        let mut x = State::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(&z);
        let h = z[3].max(1.0);
        let mut p = Cov::zeros();
        for i in 0..4 {
            p[(i, i)] = (2.0 * MEASUREMENT_NOISE * h).powi(2);
            // Unknown velocity at birth: up to about a box height per second.
            p[(i + 4, i + 4)] = h.powi(2);
        }
        BoxFilter { x, p }
    }

    /// Moves the state `dt_s` seconds ahead.
    pub fn predict(&mut self, dt_s: f64) {
        let dt = dt_s.max(0.0);
        let mut f = Cov::identity();
        for i in 0..4 {
            f[(i, i + 4)] = dt;
        }
        let h = self.x[3].max(1.0);
        let mut q = Cov::zeros();
        for i in 0..4 {
            q[(i, i)] = (POSITION_NOISE * h).powi(2) * dt;
            q[(i + 4, i + 4)] = (VELOCITY_NOISE * h).powi(2) * dt;
        }
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + q;
        // A box cannot shrink below a pixel.
        self.x[2] = self.x[2].max(1.0);
        self.x[3] = self.x[3].max(1.0);
    }

    /// Folds in a measured box.
    pub fn update(&mut self, b: &BBox) {
        let z = observe(b);
        let hm = SMatrix::<f64, 4, 8>::identity();
        let r = SMatrix::<f64, 4, 4>::from_diagonal_element((MEASUREMENT_NOISE * z[3].max(1.0)).powi(2));
        let s = hm * self.p * hm.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            return;
        };
        let k = self.p * hm.transpose() * s_inv;
        self.x += k * (z - hm * self.x);
        self.p = (Cov::identity() - k * hm) * self.p;
    }

    /// The filtered box.
    pub fn bbox(&self) -> BBox {
        let (cx, cy, w, h) = (self.x[0], self.x[1], self.x[2].max(1.0), self.x[3].max(1.0));
        BBox::new(
            (cx - w / 2.0) as f32,
            (cy - h / 2.0) as f32,
            (cx + w / 2.0) as f32,
            (cy + h / 2.0) as f32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_box_moving_at_constant_speed_and_predicts_through_a_gap() {
        // 20 px/s to the right at 25 FPS.
        let at = |t: f64| BBox::new((100.0 + 20.0 * t) as f32, 100.0, (160.0 + 20.0 * t) as f32, 140.0);
        let mut f = BoxFilter::new(&at(0.0));
        for k in 1..=50 {
            f.predict(0.04);
            f.update(&at(k as f64 * 0.04));
        }
        // A second without measurements.
        for _ in 0..25 {
            f.predict(0.04);
        }
        let b = f.bbox();
        let truth = at(3.0);
        assert!((b.x1 - truth.x1).abs() < 2.0, "{b:?} vs {truth:?}");
        assert!((b.height_px() - 40.0).abs() < 1.0);
    }
}
