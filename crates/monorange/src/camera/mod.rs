//! Pinhole camera: intrinsics in pixels, the image size they belong to, and optional
//! mounting geometry (height above the road, pitch) for ground-plane methods; and
//! the projection every stage measures with (pixels to rays, points to pixels, a
//! pixel to the road).
//!
//! Camera frame: x right, y down, z forward (OpenCV convention). Road frame: x right,
//! z forward along the level road, the camera `mount_height_m` above it.

mod choice;
mod file;

pub use choice::CameraChoice;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The steepest camera pitch that still looks at the road ahead, degrees.
pub const MAX_PITCH_DEG: f64 = 45.0;

/// Horizontal field of view assumed when nothing is known about the camera: a
/// 28 mm-equivalent lens (36 mm film width), typical of phone main cameras and dashcams.
pub const DEFAULT_HFOV_DEG: f64 = 65.5;

/// A pinhole camera with square or non-square pixels and no lens distortion.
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
    /// One standard deviation of `mount_height_m`, metres, where it was measured
    /// (`calibrate --video`, `--self-calibrate`): the road contact of a camera known
    /// this well counts for more than that of a guessed one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount_height_sd_m: Option<f64>,
    /// One standard deviation of `pitch_deg`, degrees, where it was measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_sd_deg: Option<f64>,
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
            mount_height_sd_m: None,
            pitch_sd_deg: None,
        }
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
        for (name, sd) in [
            ("mount_height_sd_m", self.mount_height_sd_m),
            ("pitch_sd_deg", self.pitch_sd_deg),
        ] {
            if let Some(sd) = sd {
                if !(sd.is_finite() && sd >= 0.0) {
                    return Err(format!("{name} must be zero or more, got {sd}"));
                }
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

    /// The ray through pixel `(u, v)` as normalized image coordinates: the point
    /// `(x, y, 1)` of the camera frame that projects there.
    pub fn normalized(&self, u: f64, v: f64) -> Normalized {
        Normalized {
            x: (u - self.cx) / self.fx,
            y: (v - self.cy) / self.fy,
        }
    }

    /// The pixel `[u, v]` a point of the camera frame (metres) projects to; `None`
    /// for a point on or behind the camera's plane.
    pub fn project(&self, point_m: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = point_m;
        (z > 1e-9).then(|| [self.cx + self.fx * x / z, self.cy + self.fy * y / z])
    }

    /// The point of the camera frame at depth `depth_m` (along z) on the ray
    /// through pixel `(u, v)`.
    pub fn unproject(&self, u: f64, v: f64, depth_m: f64) -> [f64; 3] {
        let n = self.normalized(u, v);
        [n.x * depth_m, n.y * depth_m, depth_m]
    }

    /// The camera's downward tilt, radians (0 when not known).
    pub fn pitch_rad(&self) -> f64 {
        self.pitch_deg.unwrap_or(0.0).to_radians()
    }

    /// Angle of the ray through image row `v` below the level horizon, radians: the
    /// ray's own angle below the optical axis plus the camera's pitch.
    pub fn angle_below_horizon(&self, v: f64) -> f64 {
        self.normalized(self.cx, v).y.atan() + self.pitch_rad()
    }

    /// Image row of the level horizon, pixels (where [`Camera::angle_below_horizon`] is 0).
    pub fn horizon_row_px(&self) -> f64 {
        self.cy - self.fy * self.pitch_rad().tan()
    }

    /// The pixel `[u, v]` a point of the flat road projects to (road frame: `x_m`
    /// right, `z_m` ahead along the level road); `None` without a mount height or
    /// for a point behind the camera.
    pub fn road_pixel(&self, x_m: f64, z_m: f64) -> Option<[f64; 2]> {
        let height_m = self.mount_height_m?;
        let (sin, cos) = self.pitch_rad().sin_cos();
        // The level frame turned down by the pitch, about the camera's x axis.
        self.project([x_m, height_m * cos - z_m * sin, height_m * sin + z_m * cos])
    }

    /// Where the ray through pixel `(u, v)` meets a flat road, in the road frame;
    /// `None` without a mount height, or for a ray less than `min_angle_rad` below
    /// the horizon (near it the distance is unbounded).
    pub fn ground_point(&self, u: f64, v: f64, min_angle_rad: f64) -> Option<GroundPoint> {
        let height_m = self.mount_height_m?;
        let angle_rad = self.angle_below_horizon(v);
        if angle_rad <= min_angle_rad {
            return None;
        }
        let n = self.normalized(u, v);
        let (sin, cos) = self.pitch_rad().sin_cos();
        // The ray (n.x, n.y, 1) turned level: its drop per unit of camera depth.
        let drop = n.y * cos + sin;
        let t = height_m / drop;
        Some(GroundPoint {
            x_m: n.x * t,
            z_m: height_m / angle_rad.tan(),
            angle_rad,
        })
    }
}

/// A ray as normalized image coordinates: the camera-frame point `(x, y, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalized {
    /// Right of the optical axis per metre of depth.
    pub x: f64,
    /// Below the optical axis per metre of depth.
    pub y: f64,
}

/// A point of the road seen through a pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundPoint {
    /// Right of the camera, metres.
    pub x_m: f64,
    /// Ahead of the camera along the level road, metres.
    pub z_m: f64,
    /// The ray's angle below the horizon, radians.
    pub angle_rad: f64,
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

    fn kitti() -> Camera {
        let mut c = Camera::centred(1242, 375, 721.5377);
        c.cy = 172.854;
        c.mount_height_m = Some(1.65);
        c
    }

    proptest::proptest! {
        #[test]
        fn unproject_then_project_is_the_identity(
            u in 0.0f64..1242.0, v in 0.0f64..375.0, depth_m in 0.5f64..200.0,
        ) {
            let c = kitti();
            let p = c.unproject(u, v, depth_m);
            proptest::prop_assert!((p[2] - depth_m).abs() < 1e-12);
            let [pu, pv] = c.project(p).unwrap();
            proptest::prop_assert!((pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9);
        }

        #[test]
        fn a_road_point_projects_back_to_its_pixel(
            u in 0.0f64..1242.0, v in 230.0f64..375.0, pitch_deg in -3.0f64..3.0,
        ) {
            let mut c = kitti();
            c.pitch_deg = Some(pitch_deg);
            let g = c.ground_point(u, v, 0.005).unwrap();
            // The road point in the camera frame: turn the level frame by the pitch.
            let [pu, pv] = c.road_pixel(g.x_m, g.z_m).unwrap();
            proptest::prop_assert!((pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6, "{pu} {pv}");
        }
    }

    #[test]
    fn the_horizon_has_no_road_point_and_a_point_behind_no_pixel() {
        let mut c = kitti();
        c.pitch_deg = Some(1.0);
        let horizon = c.horizon_row_px();
        assert!(c.angle_below_horizon(horizon).abs() < 1e-12);
        assert!(c.ground_point(600.0, horizon - 5.0, 0.005).is_none());
        // KITTI frame 000003's car: bottom row 284.77, 1.65 * fy / (row - cy) ahead when level.
        c.pitch_deg = None;
        let g = c.ground_point(670.0, 284.77, 0.005).unwrap();
        assert!((g.z_m - 1.65 * 721.5377 / (284.77 - 172.854)).abs() < 1e-3);
        assert!(c.project([0.0, 0.0, -1.0]).is_none());
        c.mount_height_m = None;
        assert!(c.ground_point(670.0, 284.77, 0.005).is_none());
    }
}
