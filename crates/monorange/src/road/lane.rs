//! Our lane: a band of the road centred on the camera's axis.

use crate::camera::Camera;
use crate::geometry::BBox;

/// A typical lane, metres: what "in our path" means when nothing else is said.
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.5;

/// Whether a box at `distance_m` is within a lane of `lane_width_m` centred on the
/// camera's axis: in our path. The box's centre is taken at that depth.
pub fn in_lane(camera: &Camera, bbox: &BBox, distance_m: f64, lane_width_m: f64) -> bool {
    let x_m = camera.normalized(f64::from(bbox.center_x()), camera.cy).x * distance_m;
    x_m.abs() <= lane_width_m / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_straight_ahead_is_in_our_lane_and_one_two_metres_right_is_not() {
        let camera = Camera::centred(1280, 720, 1000.0);
        let ahead = BBox::new(600.0, 300.0, 680.0, 380.0);
        assert!(in_lane(&camera, &ahead, 20.0, 3.5));
        // Centre 100 px right at 20 m: 2 m right of the axis, outside a 3.5 m lane.
        let right = BBox::new(700.0, 300.0, 780.0, 380.0);
        assert!(!in_lane(&camera, &right, 20.0, 3.5));
        assert!(in_lane(&camera, &right, 20.0, 4.2));
    }
}
