//! Which camera each frame gets: calibrated intrinsics rescaled to the frame, or a
//! field of view around the frame's centre.

use super::{Camera, DEFAULT_HFOV_DEG};
use crate::error::Result;

/// How the camera for each frame is chosen.
#[derive(Debug, Clone)]
pub enum CameraChoice {
    /// Calibrated intrinsics, rescaled to each frame's size.
    Calibrated(Camera),
    /// Only a horizontal field of view is known; the principal point is the centre.
    FieldOfView {
        /// Horizontal field of view, degrees.
        hfov_deg: f64,
    },
}

impl CameraChoice {
    /// The camera for a frame of this size.
    pub fn for_frame(&self, width: u32, height: u32) -> Result<Camera> {
        match self {
            CameraChoice::Calibrated(c) => Ok(c.for_image_size(width, height)),
            CameraChoice::FieldOfView { hfov_deg } => Camera::from_hfov(width, height, *hfov_deg),
        }
    }
}

impl Default for CameraChoice {
    fn default() -> Self {
        CameraChoice::FieldOfView {
            hfov_deg: DEFAULT_HFOV_DEG,
        }
    }
}
