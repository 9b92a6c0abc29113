//! Triangle similarity (the second seed paper's equation 1):
//! distance = real size x focal length (px) / size in the image (px).

use super::{ClassSizes, Distance, DistanceEstimator};
use crate::camera::Camera;
use crate::frame::{Detection, DistanceMethod};
use crate::geometry::BorderContact;

/// Which box dimension to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SizeCue {
    /// Height, which does not change with the object's yaw; width only when the box
    /// is cut off at the top or bottom of the frame and not at the sides.
    Auto,
    /// The box's height.
    Height,
    /// The box's width.
    Width,
}

/// Detector boxes wobble by a pixel or two from frame to frame.
const BOX_JITTER_PX: f64 = 2.0;
/// Boxes within this many pixels of an edge count as cut off. Measured on KITTI, the
/// wider margin of `BorderContact::detected` switches to the width too often.
const BORDER_MARGIN_PX: f32 = 2.0;
/// Smaller boxes carry too little information.
const MIN_SIZE_PX: f64 = 4.0;

/// Triangle similarity: a class's real size times the focal length over the box's size in pixels.
#[derive(Debug, Clone)]
pub struct PinholeEstimator {
    cue: SizeCue,
    sizes: ClassSizes,
}

impl PinholeEstimator {
    /// Measures with `cue` and the class sizes `sizes`.
    pub fn new(cue: SizeCue, sizes: ClassSizes) -> Self {
        PinholeEstimator { cue, sizes }
    }

    /// `real_m * focal_px / size_px`, with the uncertainty from the spread of real
    /// sizes and the box jitter combined in quadrature.
    fn similar_triangles(real_m: f64, real_sd_m: f64, focal_px: f64, size_px: f64) -> Option<(f64, f64)> {
        if size_px < MIN_SIZE_PX {
            return None;
        }
        let d = real_m * focal_px / size_px;
        let rel = ((real_sd_m / real_m).powi(2) + (BOX_JITTER_PX / size_px).powi(2)).sqrt();
        Some((d, d * rel))
    }
}

impl DistanceEstimator for PinholeEstimator {
    fn name(&self) -> &str {
        match self.cue {
            SizeCue::Auto => "pinhole",
            SizeCue::Height => "pinhole-height",
            SizeCue::Width => "pinhole-width",
        }
    }

    fn estimate(&self, det: &Detection, camera: &Camera) -> Option<Distance> {
        let size = self.sizes.get(&det.class_name)?;
        let by_height = || {
            Self::similar_triangles(size.height_m, size.height_sd_m, camera.fy, det.bbox.height_px() as f64)
                .map(|(d, s)| (d, s, DistanceMethod::PinholeHeight))
        };
        let by_width = || {
            Self::similar_triangles(size.width_m, size.width_sd_m, camera.fx, det.bbox.width_px() as f64)
                .map(|(d, s)| (d, s, DistanceMethod::PinholeWidth))
        };
        let (meters, sigma_m, method) = match self.cue {
            SizeCue::Height => by_height()?,
            SizeCue::Width => by_width()?,
            SizeCue::Auto => {
                let contact = BorderContact::of(&det.bbox, camera.width, camera.height, BORDER_MARGIN_PX);
                if contact.vertical() && !contact.horizontal() {
                    by_width()?
                } else {
                    by_height()?
                }
            }
        };
        Some(Distance {
            meters,
            sigma_m: Some(sigma_m),
            method,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::BBox;
    use proptest::prelude::*;
    use std::sync::Arc;

    fn car(bbox: BBox) -> Detection {
        Detection::car(bbox)
    }

    fn kitti_camera() -> Camera {
        Camera {
            fx: 721.5377,
            fy: 721.5377,
            cx: 609.5593,
            cy: 172.854,
            width: 1242,
            height: 375,
            mount_height_m: Some(1.65),
            pitch_deg: Some(0.0),
            mount_height_sd_m: None,
            pitch_sd_deg: None,
        }
    }

    #[test]
    fn height_cue_matches_the_formula() {
        // KITTI frame 000003's car: box height 102.99 px, true depth 13.22 m.
        let est = PinholeEstimator::new(SizeCue::Auto, ClassSizes::default());
        let d = est
            .estimate(&car(BBox::new(614.24, 181.78, 727.31, 284.77)), &kitti_camera())
            .unwrap();
        let expected = 1.53 * 721.5377 / (284.77 - 181.78);
        assert!((d.meters - expected).abs() < 1e-3, "{d:?}");
        assert!((d.meters - 13.22).abs() / 13.22 < 0.2);
        assert_eq!(d.method, DistanceMethod::PinholeHeight);
        assert!(d.sigma_m.unwrap() > 0.0);
    }

    #[test]
    fn box_cut_at_the_bottom_uses_width() {
        let est = PinholeEstimator::new(SizeCue::Auto, ClassSizes::default());
        let d = est
            .estimate(&car(BBox::new(500.0, 250.0, 800.0, 375.0)), &kitti_camera())
            .unwrap();
        assert_eq!(d.method, DistanceMethod::PinholeWidth);
        assert!((d.meters - 1.62 * 721.5377 / 300.0).abs() < 1e-3);
    }

    #[test]
    fn unknown_class_has_no_distance() {
        let est = PinholeEstimator::new(SizeCue::Auto, ClassSizes::default());
        let mut det = car(BBox::new(10.0, 10.0, 50.0, 50.0));
        det.class_name = Arc::from("dog");
        assert!(est.estimate(&det, &kitti_camera()).is_none());
    }

    proptest! {
        #[test]
        fn distance_falls_as_the_box_grows(h in 5f32..150.0, grow in 1f32..100.0) {
            let est = PinholeEstimator::new(SizeCue::Height, ClassSizes::default());
            let cam = kitti_camera();
            let small = est.estimate(&car(BBox::new(600.0, 100.0, 650.0, 100.0 + h)), &cam).unwrap();
            let large = est.estimate(&car(BBox::new(600.0, 100.0, 650.0, 100.0 + h + grow)), &cam).unwrap();
            prop_assert!(large.meters < small.meters);
        }
    }
}
