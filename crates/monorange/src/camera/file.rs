//! Camera files: the camera TOML that `calibrate` writes, and KITTI calibration
//! files (their `P2:` row).

use std::path::Path;

use super::Camera;
use crate::error::{Error, Result};

impl Camera {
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
            mount_height_sd_m: None,
            pitch_sd_deg: None,
        })
    }

    /// The camera as TOML, in the format `from_file` reads.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn measured_spreads_round_trip_and_negative_ones_are_refused() {
        let mut c = Camera::from_hfov(1280, 720, 60.0).unwrap();
        c.mount_height_sd_m = Some(0.04);
        c.pitch_sd_deg = Some(0.3);
        let text = c.to_toml();
        assert!(
            text.contains("mount_height_sd_m = 0.04") && text.contains("pitch_sd_deg = 0.3"),
            "{text}"
        );
        assert_eq!(Camera::from_text(Path::new("cam.toml"), &text).unwrap(), c);
        let bad = text.replace("pitch_sd_deg = 0.3", "pitch_sd_deg = -0.3");
        let err = Camera::from_text(Path::new("cam.toml"), &bad).unwrap_err().to_string();
        assert!(
            err.contains("cam.toml") && err.contains("pitch_sd_deg must be zero or more"),
            "{err}"
        );
    }

    #[test]
    fn negative_focal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("cam.toml");
        std::fs::write(&p, "fx = -1.0\nfy = 1.0\ncx = 0\ncy = 0\nwidth = 10\nheight = 10\n").unwrap();
        assert!(Camera::from_file(&p).is_err());
    }
}
