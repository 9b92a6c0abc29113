//! Ground-plane geometry (the related-work method of both seed papers): a road user
//! stands on the road, so the image row of its box's bottom edge, the camera's
//! height above the road and its pitch fix the distance:
//! `distance = mount_height / tan(angle below the horizon of the bottom edge)`.
//! It needs a calibrated mount height and a flat road, and fails for boxes cut off
//! at the bottom of the frame (their bottom edge is not on the road).

use super::fusion::road_contact;
use super::{Distance, DistanceEstimator};
use crate::camera::Camera;
use crate::frame::{Detection, DistanceMethod};

/// Uncertainty of the bottom edge, pixels (box jitter plus the contact point's blur).
const BOTTOM_EDGE_SD_PX: f64 = 2.0;
/// Road slope and pitch changes from braking, radians (about 0.5 degrees).
const PITCH_SD_RAD: f64 = 0.009;

#[derive(Debug, Clone, Copy, Default)]
pub struct GroundPlaneEstimator;

impl DistanceEstimator for GroundPlaneEstimator {
    fn name(&self) -> &str {
        "ground"
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        let (meters, angle) = road_contact(&det.bbox, camera)?;
        let height_m = camera.mount_height_m?;
        // d(distance)/d(angle) = -h / sin²(angle)
        let d_angle = (BOTTOM_EDGE_SD_PX / camera.fy).hypot(PITCH_SD_RAD);
        let sigma_m = height_m / angle.sin().powi(2) * d_angle;
        Some(Distance {
            meters,
            sigma_m: Some(sigma_m),
            method: DistanceMethod::Ground,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use std::sync::Arc;

    #[test]
    fn kitti_car_from_its_bottom_edge() {
        // KITTI frame 000003's car: bottom edge at row 284.77, true depth 13.22 m.
        let cam = Camera::from_kitti_calib_str(
            "P2: 721.5377 0 609.5593 44.85728 0 721.5377 172.854 0.2163791 0 0 1 0.002745884\n",
        )
        .unwrap();
        let det = Detection {
            bbox: BBox::new(614.24, 181.78, 727.31, 284.77),
            score: 1.0,
            class_id: 2,
            class_name: Arc::from("car"),
        };
        let d = GroundPlaneEstimator.estimate(&det, &cam).unwrap();
        // Boxes are f32: agree to their precision.
        assert!((d.meters - 1.65 * 721.5377 / (284.77 - 172.854)).abs() < 1e-4);
        assert!((d.meters - 13.22).abs() / 13.22 < 0.2, "{d:?}");
        let mut no_height = cam.clone();
        no_height.mount_height_m = None;
        assert!(GroundPlaneEstimator.estimate(&det, &no_height).is_none());
    }
}
