//! Pinhole camera: intrinsics in pixels, the image size they belong to, and optional
//! mounting geometry (height above the road, pitch) for ground-plane methods.
//!
//! Camera frame: x right, y down, z forward (OpenCV convention).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::geometry::BBox;

/// The steepest camera pitch that still looks at the road ahead, degrees.
pub const MAX_PITCH_DEG: f64 = 45.0;

/// A typical lane, metres: what "in our path" means when nothing else is said.
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.5;

/// Horizontal field of view assumed when nothing is known about the camera: a
/// 28 mm-equivalent lens (36 mm film width), typical of phone main cameras and dashcams.
pub const DEFAULT_HFOV_DEG: f64 = 65.5;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Image width the intrinsics belong to, pixels.
    pub width: u32,
    /// Image height the intrinsics belong to, pixels.
    pub height: u32,
    /// Camera height above the road, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount_height_m: Option<f64>,
    /// Downward tilt of the optical axis, degrees (positive = looking down).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_deg: Option<f64>,
}

/// The horizontal fields of view a pinhole model takes, degrees: the one rule for a
/// camera file, `--hfov`, a settings file and a server request alike.
pub const HFOV_RANGE_DEG: std::ops::Range<f64> = 1.0..179.0;

/// A field of view inside [`HFOV_RANGE_DEG`], or why not.
pub fn check_hfov_deg(hfov_deg: f64) -> Result<f64> {
    if HFOV_RANGE_DEG.contains(&hfov_deg) {
        Ok(hfov_deg)
    } else {
        Err(Error::InvalidCamera(format!(
            "horizontal field of view {hfov_deg} degrees is outside {}..{}",
            HFOV_RANGE_DEG.start, HFOV_RANGE_DEG.end
        )))
    }
}

impl Camera {
    /// A camera whose principal point is the image centre and whose focal length
    /// follows from the horizontal field of view (square pixels).
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Result<Camera> {
        check_hfov_deg(hfov_deg)?;
        if width == 0 || height == 0 {
            return Err(Error::InvalidCamera(format!("image size {width}x{height} is empty")));
        }
        let fx = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Ok(Self::centred(width, height, fx))
    }

    /// Square pixels of focal length `focal_px`, the principal point at the centre.
    pub fn centred(width: u32, height: u32, focal_px: f64) -> Camera {
        Camera {
            fx: focal_px,
            fy: focal_px,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            width,
            height,
            mount_height_m: None,
            pitch_deg: None,
        }
    }

    /// Reads a camera TOML file, or a KITTI calibration file (its `P2:` row).
    pub fn from_file(path: &Path) -> Result<Camera> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::NotFound {
                    path: path.to_path_buf(),
                }
            } else {
                Error::io(path, e)
            }
        })?;
        Self::from_text(path, &text)
    }

    /// Parses the text of a camera file; `path` names it in errors.
    pub fn from_text(path: &Path, text: &str) -> Result<Camera> {
        // KITTI calibration files are `NAME: numbers` rows (P0..P3, R0_rect, Tr_...).
        let kitti_like = text.lines().any(|l| {
            l.split_once(':')
                .is_some_and(|(k, _)| k.trim().starts_with('P') || k.trim().starts_with("R0"))
        });
        let camera = if kitti_like {
            Self::from_kitti_calib_str(text).map_err(|reason| Error::Camera {
                path: path.to_path_buf(),
                reason,
            })?
        } else {
            toml::from_str::<Camera>(text).map_err(|e| Error::Camera {
                path: path.to_path_buf(),
                reason: format!("not a valid camera TOML: {}", e.message()),
            })?
        };
        camera.validate().map_err(|reason| Error::Camera {
            path: path.to_path_buf(),
            reason,
        })?;
        Ok(camera)
    }

    /// Parses the `P2:` projection row of a KITTI calibration file. The image size
    /// is not in the file; KITTI's colour images are 1242x375 (used here), and other
    /// sizes are rescaled per frame like any camera.
    pub fn from_kitti_calib_str(text: &str) -> std::result::Result<Camera, String> {
        let row = text
            .lines()
            .find_map(|l| l.trim_start().strip_prefix("P2:"))
            .ok_or("a KITTI calibration file needs its P2: row (the left colour camera's projection)")?;
        let p: Vec<f64> = row
            .split_whitespace()
            .map(|v| v.parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| format!("P2 row has a non-numeric value: {e}"))?;
        if p.len() != 12 {
            return Err(format!("P2 row has {} values, expected 12", p.len()));
        }
        Ok(Camera {
            fx: p[0],
            fy: p[5],
            cx: p[2],
            cy: p[6],
            width: 1242,
            height: 375,
            mount_height_m: Some(1.65),
            pitch_deg: Some(0.0),
        })
    }

    /// Checks that every value is one a real camera can have.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let finite_positive = |v: f64| v.is_finite() && v > 0.0;
        if !finite_positive(self.fx) || !finite_positive(self.fy) {
            return Err(format!(
                "focal lengths must be positive (fx = {}, fy = {})",
                self.fx, self.fy
            ));
        }
        if self.width == 0 || self.height == 0 {
            return Err(format!("image size {}x{} is empty", self.width, self.height));
        }
        if !self.cx.is_finite() || !self.cy.is_finite() {
            return Err("principal point is not finite".into());
        }
        if let Some(h) = self.mount_height_m {
            if !finite_positive(h) {
                return Err(format!("mount_height_m must be positive, got {h}"));
            }
        }
        if let Some(p) = self.pitch_deg {
            // Beyond this the camera sees more sky or road than traffic: the ground
            // geometry would put objects behind the camera.
            if !(p.is_finite() && p.abs() < MAX_PITCH_DEG) {
                return Err(format!(
                    "pitch_deg must be between -{MAX_PITCH_DEG} and {MAX_PITCH_DEG} degrees, got {p}"
                ));
            }
        }
        Ok(())
    }

    /// The same camera for an image of another size (a resized frame): each axis is
    /// scaled by its own ratio. A crop is not a resize; calibrate cropped footage itself.
    pub fn for_image_size(&self, width: u32, height: u32) -> Camera {
        if width == self.width && height == self.height {
            return self.clone();
        }
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Camera {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
            width,
            height,
            ..self.clone()
        }
    }

    /// Horizontal field of view, degrees.
    pub fn hfov_deg(&self) -> f64 {
        2.0 * ((self.width as f64 / 2.0) / self.fx).atan().to_degrees()
    }

    /// The camera as TOML, in the format `from_file` reads.
    /// Lateral offset of a box's centre from the camera axis, metres, at `distance_m`
    /// (positive to the right).
    pub fn lateral_offset_m(&self, bbox: &BBox, distance_m: f64) -> f64 {
        (bbox.center_x() as f64 - self.cx) / self.fx * distance_m
    }

    /// Whether a box at `distance_m` is within a lane of `lane_width_m` centred on
    /// the camera axis: in our path.
    pub fn in_lane(&self, bbox: &BBox, distance_m: f64, lane_width_m: f64) -> bool {
        self.lateral_offset_m(bbox, distance_m).abs() <= lane_width_m / 2.0
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// How the camera for each frame is chosen.
#[derive(Debug, Clone)]
pub enum CameraModel {
    /// Calibrated intrinsics, rescaled to each frame's size.
    Calibrated(Camera),
    /// Only a horizontal field of view is known; the principal point is the centre.
    FieldOfView { hfov_deg: f64 },
}

impl CameraModel {
    pub fn for_frame(&self, width: u32, height: u32) -> Result<Camera> {
        match self {
            CameraModel::Calibrated(c) => Ok(c.for_image_size(width, height)),
            CameraModel::FieldOfView { hfov_deg } => Camera::from_hfov(width, height, *hfov_deg),
        }
    }
}

impl Default for CameraModel {
    fn default() -> Self {
        CameraModel::FieldOfView {
            hfov_deg: DEFAULT_HFOV_DEG,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_field_of_view_rule_for_the_camera_and_the_settings() {
        for bad in [0.0, 0.5, 179.5, 180.0, f64::NAN, -10.0] {
            assert!(check_hfov_deg(bad).is_err(), "{bad}");
            let mut s = crate::Settings::default();
            s.camera.hfov_deg = bad;
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains("camera.hfov_deg") && e.contains("1 and 179"), "{e}");
        }
        for good in [1.0, 65.5, 178.9] {
            assert_eq!(check_hfov_deg(good).unwrap(), good);
            let mut s = crate::Settings::default();
            s.camera.hfov_deg = good;
            s.validate().unwrap();
            assert!(Camera::from_hfov(640, 480, good).is_ok());
        }
    }

    proptest::proptest! {
        #[test]
        fn fuzz_camera_files_never_panic_and_errors_name_the_file(text in crate::fuzz::text_like(&[
            "fx = 721.5377\nfy = 721.5377\ncx = 609.5593\ncy = 172.854\nwidth = 1242\nheight = 375\nmount_height_m = 1.65\npitch_deg = 0.5\n",
            "P0: 7.215377e+02 0.0 6.095593e+02 0.0 0.0 7.215377e+02 1.728540e+02 0.0 0.0 0.0 1.0 0.0\nP2: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03\nR0_rect: 1 0 0 0 1 0 0 0 1\n",
        ])) {
            match Camera::from_text(Path::new("fuzz-cam.toml"), &text) {
                Ok(c) => proptest::prop_assert!(c.validate().is_ok()),
                Err(e) => proptest::prop_assert!(e.to_string().contains("fuzz-cam.toml"), "{}", e),
            }
        }
    }

    const KITTI_CALIB: &str = "P0: 7.215377e+02 0.000000e+00 6.095593e+02 0.000000e+00 0.000000e+00 7.215377e+02 1.728540e+02 0.000000e+00 0.000000e+00 0.000000e+00 1.000000e+00 0.000000e+00\n\
P2: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03\n";

    #[test]
    fn kitti_p2_gives_intrinsics() {
        let c = Camera::from_kitti_calib_str(KITTI_CALIB).unwrap();
        assert!((c.fx - 721.5377).abs() < 1e-9);
        assert!((c.cx - 609.5593).abs() < 1e-9);
        assert!((c.cy - 172.854).abs() < 1e-9);
    }

    #[test]
    fn toml_round_trip_and_unknown_fields_refused() {
        let c = Camera::from_hfov(1280, 720, 60.0).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cam.toml");
        std::fs::write(&p, c.to_toml()).unwrap();
        assert_eq!(Camera::from_file(&p).unwrap(), c);
        std::fs::write(
            &p,
            "fx = 1.0\nfy = 1.0\ncx = 0\ncy = 0\nwidth = 10\nheight = 10\nfocal = 3\n",
        )
        .unwrap();
        let err = Camera::from_file(&p).unwrap_err().to_string();
        assert!(err.contains("focal"), "{err}");
    }

    #[test]
    fn hfov_round_trips() {
        let c = Camera::from_hfov(1920, 1080, 70.0).unwrap();
        assert!((c.hfov_deg() - 70.0).abs() < 1e-9);
    }

    #[test]
    fn rescaling_keeps_the_field_of_view() {
        let c = Camera::from_hfov(1920, 1080, 70.0).unwrap();
        let s = c.for_image_size(1280, 720);
        assert!((s.hfov_deg() - 70.0).abs() < 1e-9);
        assert!((s.cx - 640.0).abs() < 1e-9);
    }

    #[test]
    fn negative_focal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cam.toml");
        std::fs::write(&p, "fx = -1.0\nfy = 1.0\ncx = 0\ncy = 0\nwidth = 10\nheight = 10\n").unwrap();
        assert!(Camera::from_file(&p).is_err());
    }
}
