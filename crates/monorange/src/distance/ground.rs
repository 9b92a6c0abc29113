//! Ground-plane geometry (the related-work method of both seed papers): a road user
//! stands on the road, so the image row of its box's bottom edge, the camera's
//! height above the road and its pitch fix the distance:
//! `distance = mount_height / tan(angle below the horizon of the bottom edge)`.
//! It needs a calibrated mount height and a flat road, and fails for boxes cut off
//! at the bottom of the frame (their bottom edge is not on the road).

use super::{Distance, DistanceEstimator};
use crate::camera::{Camera, GroundPoint};
use crate::frame::{Detection, DistanceMethod};
use crate::geometry::{BBox, BorderContact};

/// Rays closer to the horizon than this, radians, meet the road too far to tell.
const MIN_ANGLE_BELOW_HORIZON_RAD: f64 = 0.005;

/// How uncertain a road contact is: its image row, and the angle between the road
/// and the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactNoise {
    /// The bottom edge's spread, pixels (box jitter plus the contact point's blur).
    pub bottom_edge_sd_px: f64,
    /// The spread of the road's angle to the camera, radians.
    pub pitch_sd_rad: f64,
}

/// The ground estimator on its own: road slope and pitch changes from braking
/// (about 0.5 degrees) on a calibrated camera.
pub const GROUND_ESTIMATOR_NOISE: ContactNoise = ContactNoise {
    bottom_edge_sd_px: 2.0,
    pitch_sd_rad: 0.009,
};

/// The ground cue the learned estimator fuses with its trees: also the error of a
/// horizon found from traffic, 0.86 degrees in all. Held out by recording day, 0.009
/// let a tilted day's contact outweigh the trees and 0.025 gave away most of the
/// near gain.
pub const FUSED_CUE_NOISE: ContactNoise = ContactNoise {
    bottom_edge_sd_px: 2.5,
    pitch_sd_rad: 0.015,
};

/// Where the middle of the box's bottom edge meets the road: `None` without a
/// mount height, for a box cut at the bottom of the frame (its bottom edge is not on
/// the road) and near or above the horizon.
pub fn road_contact(bbox: &BBox, camera: &Camera) -> Option<GroundPoint> {
    if BorderContact::detected(bbox, camera.width, camera.height).bottom {
        return None;
    }
    camera.ground_point(
        f64::from(bbox.center_x()),
        f64::from(bbox.y2),
        MIN_ANGLE_BELOW_HORIZON_RAD,
    )
}

/// One standard deviation of the distance to a road contact, metres:
/// `d(distance)/d(angle) = -h / sin²(angle)`, the angle's spread from `noise`.
pub fn contact_sd_m(contact: &GroundPoint, mount_height_m: f64, fy: f64, noise: ContactNoise) -> f64 {
    let angle_sd = (noise.bottom_edge_sd_px / fy).hypot(noise.pitch_sd_rad);
    mount_height_m / contact.angle_rad.sin().powi(2) * angle_sd
}

/// Distance from the road contact of the box's bottom edge.
#[derive(Debug, Clone, Copy, Default)]
pub struct GroundPlaneEstimator;

impl DistanceEstimator for GroundPlaneEstimator {
    fn name(&self) -> &str {
        "ground"
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        let contact = road_contact(&det.bbox, camera)?;
        let height_m = camera.mount_height_m?;
        Some(Distance {
            meters: contact.z_m,
            sigma_m: Some(contact_sd_m(&contact, height_m, camera.fy, GROUND_ESTIMATOR_NOISE)),
            method: DistanceMethod::Ground,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
