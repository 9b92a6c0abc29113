//! Where an object stands beside the camera's axis: the ray through its box's
//! bottom centre, taken at the measured depth. (Placing the centre from the near
//! face's outer corner and a class footprint instead, half a length nearer and half a
//! width inwards, was worse on KITTI's labelled boxes: median |dx| 0.43 m against
//! 0.31 m, because traffic is often not square to the camera.)
//!
//! A vehicle cut off by the image's side is the exception: its box's centre is not
//! its centre. The box's inner edge is then the vehicle's far inner corner, half a
//! length beyond its centre and half a width inwards (on KITTI's cut-off vehicles
//! within 30 m, at their true depth: median |dx| 0.11 m against 0.88 m).

use crate::camera::Camera;
use crate::footprint::Footprint;
use crate::frame::{Bearing, Detection};
use crate::geometry::BorderContact;

/// How far a box's centre column wanders between a detector's frames, pixels.
const BOX_CENTRE_SD_PX: f64 = 2.0;

/// The sideways direction of a detection seen by `camera`.
pub fn bearing(camera: &Camera, detection: &Detection) -> Bearing {
    let b = &detection.bbox;
    let slope = |u: f32| camera.normalized(f64::from(u), f64::from(b.y2)).x;
    let sd = BOX_CENTRE_SD_PX / camera.fx;
    let cut = BorderContact::detected(b, camera.width, camera.height);
    let far_corner = |inner: f64, inwards: f64, f: Footprint| Bearing {
        right_per_m: inner,
        right_per_m_sd: sd,
        offset_m: inner * f.length_m / 2.0 + inwards * f.width_m / 2.0,
    };
    match (cut.left, cut.right, Footprint::of(&detection.class_name)) {
        // Cut on the left: the inner edge is its right side's far corner, left of the axis.
        (true, false, Some(f)) if slope(b.x2) < 0.0 => far_corner(slope(b.x2), -1.0, f),
        (false, true, Some(f)) if slope(b.x1) > 0.0 => far_corner(slope(b.x1), 1.0, f),
        _ => Bearing {
            right_per_m: slope(b.center_x()),
            right_per_m_sd: sd,
            offset_m: 0.0,
        },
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
            offset_m: 0.0,
        };
        assert_eq!(straight.position(&distance).x_m, 0.0);
    }

    #[test]
    fn a_car_cut_off_by_the_left_edge_is_placed_from_its_inner_far_corner() {
        let camera = Camera::centred(1280, 720, 1000.0);
        // A car 3.9 m long, 1.62 m wide, its centre 4 m left at 6 m: the right side's
        // far corner (3.19 m left, 7.95 m ahead) is the box's right edge.
        let corner_u = camera.project([-4.0 + 0.81, 1.5, 6.0 + 1.95]).unwrap()[0];
        let detection = Detection {
            bbox: BBox::new(0.0, 300.0, corner_u as f32, 600.0),
            score: 0.9,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        let distance = Distance {
            meters: 6.0,
            sigma_m: None,
            method: crate::frame::DistanceMethod::Learned,
        };
        let p = bearing(&camera, &detection).position(&distance);
        assert!((p.x_m + 4.0).abs() < 0.01, "{p:?}");
        // The visible box's centre would have put it most of a metre inwards.
        let centre_x = camera.normalized(corner_u / 2.0, 600.0).x * 6.0;
        assert!(centre_x > -3.3, "{centre_x}");
    }
}
