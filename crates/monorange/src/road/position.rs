//! Where an object stands beside the camera's axis: the ray through its box's
//! bottom centre, taken at the measured depth. (Placing the centre from the near
//! face's outer corner and a class footprint instead, half a length nearer and half a
//! width inwards, was worse on KITTI's labelled boxes: median |dx| 0.43 m against
//! 0.31 m, because traffic is often not square to the camera.)

use crate::camera::Camera;
use crate::frame::{Bearing, Detection};

/// How far a box's centre column wanders between a detector's frames, pixels.
const BOX_CENTRE_SD_PX: f64 = 2.0;

/// The sideways direction of a detection seen by `camera`.
pub fn bearing(camera: &Camera, detection: &Detection) -> Bearing {
    let b = &detection.bbox;
    Bearing {
        right_per_m: camera.normalized(f64::from(b.center_x()), f64::from(b.y2)).x,
        right_per_m_sd: BOX_CENTRE_SD_PX / camera.fx,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Distance;
    use crate::geometry::BBox;
    use std::sync::Arc;

    #[test]
    fn a_car_two_metres_right_at_twenty_metres_is_placed_there_with_a_spread() {
        let camera = Camera::centred(1280, 720, 1000.0);
        // A 1.8 m wide car whose centre is 2 m right of the axis at 20 m.
        let [u, v] = camera.project([2.0, 1.5, 20.0]).unwrap();
        let half_px = (0.9 * 1000.0 / 20.0) as f32;
        let detection = Detection {
            bbox: BBox::new(u as f32 - half_px, v as f32 - 70.0, u as f32 + half_px, v as f32),
            score: 0.9,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        let distance = Distance {
            meters: 20.0,
            sigma_m: Some(1.0),
            method: crate::frame::DistanceMethod::Learned,
        };
        let p = bearing(&camera, &detection).position(&distance);
        assert!((p.x_m - 2.0).abs() < 1e-3 && p.z_m == 20.0, "{p:?}");
        // 5 % in depth is 5 % sideways, with 2 px at 20 m (4 cm) beside it.
        let sd = p.x_sd_m.unwrap();
        assert!((sd - 0.1f64.hypot(0.04)).abs() < 1e-3, "{sd}");
        let straight = Bearing {
            right_per_m: 0.0,
            right_per_m_sd: 0.002,
        };
        assert_eq!(straight.position(&distance).x_m, 0.0);
    }
}
